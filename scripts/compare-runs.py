#!/usr/bin/env python3
"""Compares two `emsbench run` result directories: every trajectory CSV byte for
byte, and summary.csv cell for cell without its wall-time column (runtime_s).
Exits 1 and names the first difference; prints the counts on success.

    scripts/compare-runs.py results/A results/B
"""
import csv
import sys
from pathlib import Path


def summary(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    drop = rows[0].index("runtime_s")
    return [[c for i, c in enumerate(r) if i != drop] for r in rows]


def main(a, b):
    a, b = Path(a), Path(b)
    ta = sorted(p.name for p in (a / "trajectories").glob("*.csv"))
    tb = sorted(p.name for p in (b / "trajectories").glob("*.csv"))
    if ta != tb:
        sys.exit(f"different trajectory files: {sorted(set(ta) ^ set(tb))}")
    for name in ta:
        if (a / "trajectories" / name).read_bytes() != (b / "trajectories" / name).read_bytes():
            sys.exit(f"trajectories/{name} differs")
    sa, sb = summary(a / "summary.csv"), summary(b / "summary.csv")
    if sa != sb:
        for i, (x, y) in enumerate(zip(sa, sb)):
            if x != y:
                sys.exit(f"summary.csv row {i} differs:\n  {x}\n  {y}")
        sys.exit("summary.csv has a different number of rows")
    print(f"identical: {len(ta)} trajectories byte for byte, summary.csv {len(sa) - 1} rows (runtime_s aside)")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
