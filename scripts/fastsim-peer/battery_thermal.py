#!/usr/bin/env python3
"""What the Sonata's battery thermal model (`res.thrml`, RESLumpedThermal:
200 kJ/K, its efficiency read against C-rate and temperature) is worth in
FASTSim 3.1.0 itself: each Sonata run of the parity table again with the
battery's heat capacitance at 1e15 J/K, so that its temperature stays at the
start (295.15 K), as in emsbench's import, which reads the efficiency at the
start temperature. Prints FASTSim's fuel energy and final SoC both ways (each
from FASTSim's own balanced start SoC) and the differences: the share of the
parity table's SoC miss that the battery's warming explains.

    battery_thermal.py EMSBENCH_BIN   (with fastsim==3.1.0: scripts/fastsim-peer/run.sh makes the venv)
"""
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

import fastsim as fsim

ROOT = Path(__file__).resolve().parents[2]
SONATA = ROOT / "vehicles/fastsim/2021_Hyundai_Sonata_Hybrid_Blue_thrml.yaml"
CYCLES = ["udds", "hwfet", "wltc3b", "artemis-urban", "nedc"]
HOT_K = 363.0
FROZEN_J_PER_K = 1e15


def cycle_samples(exe, name):
    """emsbench's samples of a cycle: (time_s, speed_mps)."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "t.csv"
        subprocess.run([exe, "simulate", "--cycle", name, "--csv", str(out)], check=True, capture_output=True)
        rows = list(csv.DictReader(out.open()))
    return [float(r["time_s"]) for r in rows], [float(r["speed_mps"]) for r in rows]


def run(t, v, name, temp_k, frozen):
    """FASTSim's fuel energy [MJ], start and end SoC, and end battery temperature [K]."""
    d = fsim.Vehicle.from_file(str(SONATA)).to_dict()
    hev = d["pt_type"]["HEV"]
    if temp_k is not None:
        hev["fc"]["thrml"]["FuelConverterThermal"]["state"]["temperature_kelvin"] = temp_k
    if frozen:
        hev["res"]["thrml"]["RESLumpedThermal"]["heat_capacitance_joules_per_kelvin"] = FROZEN_J_PER_K
    cyc = fsim.Cycle.from_dict({"time_seconds": t, "speed_meters_per_second": v, "name": name})
    sd = fsim.SimDrive(fsim.Vehicle.from_dict(d), cyc)
    sd.run()
    h = sd.to_dict()["veh"]["pt_type"]["HEV"]
    soc = h["res"]["history"]["soc"]
    return (
        h["fc"]["state"]["energy_fuel_joules"] / 1e6,
        soc[0],
        soc[-1],
        h["res"]["thrml"]["RESLumpedThermal"]["state"]["temperature_kelvin"],
    )


def main():
    exe = sys.argv[1]
    print("| cycle | start | FASTSim MJ | SoC start→end | battery T_end K | frozen battery: MJ | SoC start→end | Δ fuel | Δ SoC end |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in CYCLES:
        t, v = cycle_samples(exe, name)
        for start, temp_k in (("cold", None), ("hot", HOT_K)):
            f, s0, s1, tb = run(t, v, name, temp_k, False)
            g, r0, r1, _ = run(t, v, name, temp_k, True)
            print(
                f"| {name} | {start} | {f:.3f} | {s0:.4f}→{s1:.4f} | {tb:.2f} | {g:.3f} | {r0:.4f}→{r1:.4f} "
                f"| {100 * (g / f - 1):+.2f} % | {r1 - s1:+.4f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
