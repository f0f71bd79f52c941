#!/usr/bin/env python3
"""The DP against FASTSim's controller on the `fastsim` import (issue 30).

Imports both bundled FASTSim files with `vehicle import --kind fastsim`, then
runs `emsbench run --strategies dp,fastsim-rgwdb` on the parity table's cycles:
the Prius (no engine thermal model) once, the Sonata cold (the file's start
temperature) and hot (363 K), each with the DP over SoC × engine temperature
(the default) and the one-state DP (`--no-temperature-state`). Prints one
markdown row per case from the runs' summary.json: the DP's and the
controller's corrected fuel, the DP's proven lower bound, the gap and whether
the controller stays at or above the DP and its bound. Every figure is the
run's own.

    dp_gap.py EMSBENCH_BIN OUT_DIR
"""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CYCLES = "udds,hwfet,us06,wltc3b,artemis-urban,nedc"
CARS = ["2016_TOYOTA_Prius_Two", "2021_Hyundai_Sonata_Hybrid_Blue_thrml"]
HOT_K = "363"


def main():
    exe, out = sys.argv[1], Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    print("| car | start | DP | cycle | DP corr. g | DP lower g | fastsim-rgwdb corr. g | gap | "
          "rgwdb ≥ DP | rgwdb ≥ bound | DP status | rgwdb SoC end | note |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for car in CARS:
        toml = out / f"{car}.toml"
        subprocess.run(
            [exe, "vehicle", "import", "--fastsim", str(ROOT / f"vehicles/fastsim/{car}.yaml"),
             "--kind", "fastsim", "-o", str(toml)],
            check=True, capture_output=True,
        )
        thermal = "[engine.thermal]" in toml.read_text()
        cases = [("cold", "—", [])]
        if thermal:
            cases = [
                ("cold", "SoC × T", []),
                ("cold", "SoC only", ["--no-temperature-state"]),
                ("hot", "SoC × T", ["--engine-temp-start", HOT_K]),
                ("hot", "SoC only", ["--engine-temp-start", HOT_K, "--no-temperature-state"]),
            ]
        for start, dp, extra in cases:
            d = out / f"{car}-{start}-{'n' if extra[-1:] != ['--no-temperature-state'] else '1'}"
            if not (d / "summary.json").exists():
                p = subprocess.run(
                    [exe, "run", "--vehicle", str(toml), "--cycles", CYCLES, "--strategies",
                     "dp,fastsim-rgwdb", "--no-experiments", "--trajectories", "none",
                     "--out", str(d)] + extra,
                    capture_output=True, text=True,
                )
                (out / f"{d.name}.log").write_text(p.stdout + p.stderr)
            rows = json.loads((d / "summary.json").read_text())
            for cyc in CYCLES.split(","):
                by = {r["strategy"]: r for r in rows if r["cycle"] == cyc}
                dpr, fr = by.get("dp"), by.get("fastsim-rgwdb")
                if dpr is None or fr is None or dpr["status"] != "ok" or fr["status"] != "ok":
                    st = {k: (v["status"], (v.get("message") or "")[:60]) for k, v in by.items()}
                    print(f"| {car} | {start} | {dp} | {cyc} | | | | | | | | | {st} |")
                    continue
                dg, fg = dpr["fuel_corrected_g"], fr["fuel_corrected_g"]
                lower = fr.get("dp_lower_g")
                gap = fr.get("gap_pct")
                note = (dpr.get("message") or "").split(";")[0][:70]
                print(f"| {car} | {start} | {dp} | {cyc} | {dg:.1f} "
                      f"| {'—' if lower is None else f'{lower:.1f}'} | {fg:.1f} "
                      f"| {'—' if gap is None else f'{gap:+.2f} %'} | {'yes' if fg >= dg else 'NO'} "
                      f"| {'yes' if lower is not None and fg >= lower else 'NO'} | {dpr['status']} "
                      f"| {fr['soc_final']:.4f} | {note} |", flush=True)


if __name__ == "__main__":
    main()
