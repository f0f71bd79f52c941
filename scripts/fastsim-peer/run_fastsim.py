#!/usr/bin/env python3
"""FASTSim 3.1.0 as the peer of the imported cars (issue 30).

Runs FASTSim itself (`pip install fastsim==3.1.0`; scripts/fastsim-peer/run.sh
makes the venv) on both bundled files (vehicles/fastsim/) over the cycles the
parity table asks for, cold (the file's engine start temperature) and hot
(363 K, the Sonata only: the Prius file has no engine thermal model), with
FASTSim's own controller and SoC balancing (`SimDrive.run()`), and writes one
row per run: fuel energy, start and end SoC, distance, and whether FASTSim
completed the cycle. Where FASTSim refuses a cycle under its default
`trace_miss_opts = Error`, it is run again with `Allow` (it falls behind the
trace, as emsbench does): those rows go to fastsim-runs-allow.csv, apart from
the parity rows. A second CSV per Sonata run holds FASTSim's per-step
engine history (fuel power, shaft power, achieved speed, temperature,
efficiency coefficient) for the replay of emsbench's thermal model.

The cycles are emsbench's own samples (time_s, speed_mps), written by
`emsbench simulate --csv` (so both simulators drive the same trace).

    run_fastsim.py EMSBENCH_BIN OUT_DIR
"""
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

import fastsim as fsim

ROOT = Path(__file__).resolve().parents[2]
CARS = {
    "2016_TOYOTA_Prius_Two": ROOT / "vehicles/fastsim/2016_TOYOTA_Prius_Two.yaml",
    "2021_Hyundai_Sonata_Hybrid_Blue_thrml": ROOT
    / "vehicles/fastsim/2021_Hyundai_Sonata_Hybrid_Blue_thrml.yaml",
}
CYCLES = ["udds", "hwfet", "us06", "wltc3b", "artemis-urban", "nedc"]
HOT_K = 363.0


def cycle_samples(exe, name):
    """emsbench's samples of a cycle: (time_s, speed_mps)."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "t.csv"
        subprocess.run(
            [exe, "simulate", "--cycle", name, "--csv", str(out)],
            check=True,
            capture_output=True,
        )
        rows = list(csv.DictReader(out.open()))
    return [float(r["time_s"]) for r in rows], [float(r["speed_mps"]) for r in rows]


def vehicle(path, temp_k):
    """The FASTSim vehicle, its engine (if it has a thermal model) started at temp_k."""
    d = fsim.Vehicle.from_file(str(path)).to_dict()
    fc = d["pt_type"]["HEV"]["fc"]
    thrml = fc.get("thrml")
    if isinstance(thrml, dict) and "FuelConverterThermal" in thrml:
        # Keep the engine's thermal history (FASTSim saves none by default).
        thrml["FuelConverterThermal"]["save_interval"] = 1
    if isinstance(thrml, dict) and "FuelConverterThermal" in thrml and temp_k is not None:
        st = thrml["FuelConverterThermal"]["state"]
        st["temperature_kelvin"] = temp_k
    return fsim.Vehicle.from_dict(d)


def has_thermal(path):
    d = fsim.Vehicle.from_file(str(path)).to_dict()
    t = d["pt_type"]["HEV"]["fc"].get("thrml")
    return isinstance(t, dict) and "FuelConverterThermal" in t


def write_steps(path, d):
    """A run's per-step powertrain history (FASTSim's `SimDrive.to_dict()`)."""
    hev = d["veh"]["pt_type"]["HEV"]
    fc_h = hev["fc"]["history"]
    res_h = hev["res"]["history"]
    em_h = hev["em"]["history"]
    vs = d["veh"]["history"]
    thrml = hev["fc"].get("thrml")
    coeff = (
        thrml["FuelConverterThermal"]["history"]["eff_coeff"]
        if isinstance(thrml, dict) and "FuelConverterThermal" in thrml
        else None
    )
    with path.open("w") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "time_s", "soc", "tractive_w", "fc_prop_w", "fc_on", "em_mech_w",
                "em_elec_w", "res_elec_w", "res_chem_w", "aux_w", "fuel_w", "eff_coeff",
                "fc_aux_w", "speed_ach_mps",
            ]
        )
        for k in range(len(res_h["soc"])):
            w.writerow(
                [
                    vs["time_seconds"][k],
                    res_h["soc"][k],
                    vs["pwr_tractive_watts"][k],
                    fc_h["pwr_prop_watts"][k],
                    int(fc_h["fc_on"][k]),
                    em_h["pwr_mech_prop_out_watts"][k],
                    em_h["pwr_elec_prop_in_watts"][k],
                    res_h["pwr_out_electrical_watts"][k],
                    res_h["pwr_out_chemical_watts"][k],
                    vs["pwr_aux_watts"][k],
                    fc_h["pwr_fuel_watts"][k],
                    coeff[k] if coeff else 1.0,
                    fc_h["pwr_aux_watts"][k],
                    vs["speed_ach_meters_per_second"][k],
                ]
            )


def allow_run(path, temp_k, cyc_name, t, v, row, out_dir):
    """A run FASTSim refused under its default `trace_miss_opts = Error`, again
    with `Allow` (the car falls behind the trace, as emsbench's trace miss):
    fuel, SoC and the achieved distance, for fastsim-runs-allow.csv."""
    veh = vehicle(path, temp_k)
    cyc = fsim.Cycle.from_dict({"time_seconds": t, "speed_meters_per_second": v, "name": cyc_name})
    sd = fsim.SimDrive(veh, cyc)
    d = sd.to_dict()
    d["sim_params"]["trace_miss_opts"] = "Allow"
    sd = fsim.SimDrive.from_dict(d)
    out = {k: row[k] for k in ("vehicle", "cycle", "start")}
    try:
        sd.run()
    except Exception as e:
        out.update(completed=0, message=str(e).splitlines()[0][:200])
        return out
    d = sd.to_dict()
    hev = d["veh"]["pt_type"]["HEV"]
    res_h = hev["res"]["history"]
    vs = d["veh"]["history"]
    out.update(
        completed=1,
        message="trace_miss_opts Allow",
        fuel_energy_j=hev["fc"]["state"]["energy_fuel_joules"],
        soc_start=res_h["soc"][0],
        soc_end=res_h["soc"][-1],
        distance_m=vs["dist_meters"][-1],
        distance_cycle_m=sum(
            0.5 * (v[k] + v[k + 1]) * (t[k + 1] - t[k]) for k in range(len(t) - 1)
        ),
        temp_end_k="",
    )
    # Its per-step history: the peer test reads where FASTSim's own
    # controller fell behind the trace.
    write_steps(out_dir / f"steps-{row['vehicle']}-{cyc_name}-{row['start']}-allow.csv", d)
    print(out, flush=True)
    return out


def main():
    exe, out_dir = sys.argv[1], Path(sys.argv[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    allowed = []
    for cyc_name in CYCLES:
        t, v = cycle_samples(exe, cyc_name)
        for car, path in CARS.items():
            starts = [("cold", None), ("hot", HOT_K)] if has_thermal(path) else [("cold", None)]
            for start, temp_k in starts:
                veh = vehicle(path, temp_k)
                cyc = fsim.Cycle.from_dict(
                    {"time_seconds": t, "speed_meters_per_second": v, "name": cyc_name}
                )
                sd = fsim.SimDrive(veh, cyc)
                row = {"vehicle": car, "cycle": cyc_name, "start": start}
                try:
                    sd.run()
                except Exception as e:  # FASTSim refuses a trace it cannot follow
                    row.update(completed=0, message=str(e).splitlines()[0][:200])
                    rows.append(row)
                    allowed.append(allow_run(path, temp_k, cyc_name, t, v, row, out_dir))
                    continue
                d = sd.to_dict()
                hev = d["veh"]["pt_type"]["HEV"]
                fc_h = hev["fc"]["history"]
                res_h = hev["res"]["history"]
                vs = d["veh"]["history"]
                row.update(
                    completed=1,
                    message="",
                    fuel_energy_j=hev["fc"]["state"]["energy_fuel_joules"],
                    soc_start=res_h["soc"][0],
                    soc_end=res_h["soc"][-1],
                    distance_m=vs["dist_meters"][-1],
                    distance_cycle_m=sum(
                        0.5 * (v[k] + v[k + 1]) * (t[k + 1] - t[k]) for k in range(len(t) - 1)
                    ),
                    temp_end_k="",
                )
                # Every run's per-step powertrain history: the parity test
                # measures from it what FASTSim left undelivered.
                write_steps(out_dir / f"steps-{car}-{cyc_name}-{start}.csv", d)
                thrml = hev["fc"].get("thrml")
                if isinstance(thrml, dict) and "FuelConverterThermal" in thrml:
                    th = thrml["FuelConverterThermal"]["history"]
                    row["temp_end_k"] = th["temperature_kelvin"][-1]
                    with (out_dir / f"history-{car}-{cyc_name}-{start}.csv").open("w") as f:
                        w = csv.writer(f)
                        w.writerow(
                            ["time_s", "fuel_w", "shaft_w", "speed_ach_mps", "temp_k", "eff_coeff"]
                        )
                        for k in range(len(fc_h["pwr_fuel_watts"])):
                            w.writerow(
                                [
                                    vs["time_seconds"][k],
                                    fc_h["pwr_fuel_watts"][k],
                                    fc_h["pwr_prop_watts"][k] + fc_h["pwr_aux_watts"][k],
                                    vs["speed_ach_meters_per_second"][k],
                                    th["temperature_kelvin"][k],
                                    th["eff_coeff"][k],
                                ]
                            )
                rows.append(row)
                print(row, flush=True)
    cols = [
        "vehicle", "cycle", "start", "completed", "fuel_energy_j", "soc_start", "soc_end",
        "distance_m", "distance_cycle_m", "temp_end_k", "message",
    ]
    for name, table in (("fastsim-runs.csv", rows), ("fastsim-runs-allow.csv", allowed)):
        with (out_dir / name).open("w") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            w.writeheader()
            for r in table:
                w.writerow({c: r.get(c, "") for c in cols})


if __name__ == "__main__":
    main()
