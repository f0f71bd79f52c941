#!/usr/bin/env python3
"""Checks that no library module uses a module of a higher layer.

Every `crate::NAME` path in src/NAME.rs or src/NAME/**.rs is a use of top-level
module NAME; a use of a module whose layer is above the user's is an error
(the same layer is fine). Exits 1 listing the offending lines.

    scripts/check-layers.py
"""
import re
import sys
from pathlib import Path

# Lowest first. A module may use its own layer and every layer below it.
LAYERS = [
    ["error", "limits"],
    ["cycle", "vehicle", "powertrain", "io"],
    ["plot"],
    ["model"],
    ["sim"],
    ["strategy"],
    ["solver", "analysis"],
    ["convex"],
    ["run"],
    ["report"],
    ["results", "bench", "suite"],
    ["study"],
]
LEVEL = {m: i for i, layer in enumerate(LAYERS) for m in layer}


def module_of(path, src):
    rel = path.relative_to(src)
    return rel.parts[0].removesuffix(".rs")


def main():
    src = Path(__file__).resolve().parent.parent / "src"
    bad = []
    for path in sorted(src.rglob("*.rs")):
        user = module_of(path, src)
        if user in ("lib", "main", "cli"):
            continue
        if user not in LEVEL:
            bad.append(f"{path}: module `{user}` has no layer in scripts/check-layers.py")
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if line.lstrip().startswith("//"):
                continue
            for used in re.findall(r"crate::([a-z_]+)", line):
                if used in LEVEL and LEVEL[used] > LEVEL[user]:
                    bad.append(f"{path.relative_to(src.parent)}:{n}: `{user}` uses higher `{used}`: {line.strip()}")
    if bad:
        print("\n".join(bad))
        sys.exit(1)
    print(f"layers ok: {sum(1 for _ in src.rglob('*.rs'))} files, no module uses a higher layer")


if __name__ == "__main__":
    main()
