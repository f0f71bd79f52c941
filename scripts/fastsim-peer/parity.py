#!/usr/bin/env python3
"""The parity table of issue 30 through the command line: FASTSim 3.1.0's runs
(target/fastsim-peer/fastsim-runs.csv, written by run_fastsim.py) against
`emsbench simulate --strategy fastsim-rgwdb` on the `fastsim` import of the
same file, from FASTSim's start SoC and engine temperature (cold: the file's;
hot: 363 K).

Prints one markdown row per FASTSim run: FASTSim's fuel energy and final SoC,
emsbench's, the differences, whether they are within 1 % fuel and 0.005 SoC,
and both simulators' distances (FASTSim's achieved distance and emsbench's
achieved trace, where either fell behind the cycle). Nothing is computed here
beyond the differences: every number is read from the two simulators' output.

    parity.py EMSBENCH_BIN RUNS_DIR [WORK_DIR]
"""
import csv
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FUEL_REL_TOL = 0.01
SOC_TOL = 0.005
HOT_K = 363.0


def imported(exe, car, work):
    """The `fastsim` import of a bundled file, and its fuel heating value [J/g]."""
    out = work / f"{car}.toml"
    if not out.exists():
        subprocess.run(
            [exe, "vehicle", "import", "--fastsim", str(ROOT / f"vehicles/fastsim/{car}.yaml"),
             "--kind", "fastsim", "-o", str(out)],
            check=True, capture_output=True,
        )
    m = re.search(r"^fuel_lhv_mj_per_kg\s*=\s*([0-9.eE+-]+)", out.read_text(), re.M)
    if m is None:
        sys.exit(f"{out}: no fuel_lhv_mj_per_kg")
    return out, float(m.group(1)) * 1e3


def main():
    exe, runs_dir = sys.argv[1], Path(sys.argv[2])
    work = Path(sys.argv[3]) if len(sys.argv) > 3 else Path(tempfile.mkdtemp())
    work.mkdir(parents=True, exist_ok=True)
    for name, title in (
        ("fastsim-runs.csv", "FASTSim's default (`trace_miss_opts = Error`)"),
        ("fastsim-runs-allow.csv", "the runs FASTSim refuses by default, with `trace_miss_opts = Allow`"),
    ):
        f = runs_dir / name
        if f.exists():
            print(f"\n{title}:\n")
            table(exe, list(csv.DictReader(f.open())), work)


def table(exe, rows, work):
    """The markdown rows of one CSV of FASTSim runs."""
    print("| car | cycle | start | FASTSim MJ | fastsim-rgwdb MJ | Δ fuel | FASTSim SoC start→end "
          "| fastsim-rgwdb SoC end | Δ SoC | within 1 % / 0.005 | FASTSim km (cycle km) "
          "| emsbench deficit km |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        car, cyc, start = r["vehicle"], r["cycle"], r["start"]
        if r["completed"] != "1":
            print(f"| {car} | {cyc} | {start} | FASTSim stops: {r['message'][:80]} "
                  "| | | | | | | | |")
            continue
        toml, lhv_j_per_g = imported(exe, car, work)
        js = work / f"{car}-{cyc}-{start}.json"
        cmd = [exe, "simulate", "--vehicle", str(toml), "--cycle", cyc,
               "--strategy", "fastsim-rgwdb", "--soc-init", r["soc_start"], "--json", str(js)]
        if start == "hot":
            cmd += ["--engine-temp-start", str(HOT_K)]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            # The error line, not the notes before it.
            err = next((l for l in p.stderr.splitlines() if l.startswith("error:")), p.stderr.strip())
            print(f"| {car} | {cyc} | {start} | emsbench fails: {err[:300]} "
                  "| | | | | | | | |")
            continue
        m = json.loads(js.read_text())
        fuel_fs, soc0, soc_fs = (float(r["fuel_energy_j"]), float(r["soc_start"]),
                                 float(r["soc_end"]))
        fuel = m["fuel_g"] * lhv_j_per_g
        d_fuel = fuel / fuel_fs - 1.0
        d_soc = m["soc_final"] - soc_fs
        ok = abs(d_fuel) <= FUEL_REL_TOL and abs(d_soc) <= SOC_TOL
        deficit = m.get("trace_miss", {}).get("distance_deficit_km", 0.0)
        print(f"| {car} | {cyc} | {start} | {fuel_fs / 1e6:.3f} | {fuel / 1e6:.3f} "
              f"| {100 * d_fuel:+.2f} % | {soc0:.4f}→{soc_fs:.4f} | {m['soc_final']:.4f} "
              f"| {d_soc:+.4f} | {'yes' if ok else 'NO'} "
              f"| {float(r['distance_m']) / 1e3:.3f} ({float(r['distance_cycle_m']) / 1e3:.3f}) "
              f"| {deficit:.3f} |", flush=True)


if __name__ == "__main__":
    main()
