"""The Python API against the command line, bit for bit, and its errors."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

import emsbench
from conftest import assert_trajectory_equals_csv, run_cli
from emsbench.gym import HybridEmsEnv

# Timings differ between two runs; every other figure must not.
TIMINGS = {"backward_s", "forward_s", "runtime_s", "evaluations_per_s", "peak_memory_mb", "solve_s", "bound_s"}


def without_timings(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in TIMINGS}


@pytest.mark.parametrize(
    "cycle,vehicle",
    [("udds", "toyota-prius-like"), ("nedc", "v60-phev-like"), ("hwfet", "bmw-i3-rex-like"), ("hilly", "bmw-330e-like")],
)
def test_dp_equals_the_cli_bit_for_bit(cli, tmp_path, hilly_csv, cycle, vehicle):
    spec = str(hilly_csv) if cycle == "hilly" else cycle
    c = emsbench.Cycle.from_csv(hilly_csv) if cycle == "hilly" else emsbench.Cycle.builtin(cycle)
    run_cli(cli, "dp", "--cycle", spec, "--vehicle", vehicle, "--json", str(tmp_path / "dp.json"), "--csv", str(tmp_path / "dp.csv"))
    expected = json.loads((tmp_path / "dp.json").read_text())
    sol = emsbench.dp(c, vehicle)
    assert sol.status == "optimal"
    assert without_timings(sol.report) == without_timings(expected)
    assert sol.fuel_g == sol.metrics["fuel_g"]
    assert_trajectory_equals_csv(sol.trajectory, tmp_path / "dp.csv")
    assert len(sol.path) == c.steps
    assert sol.s.count() > 0.9 * c.steps  # the co-state is defined along most of the path


@pytest.mark.parametrize(
    "cycle,vehicle,strategy,extra",
    [
        ("wltc3b", "v60-phev-like", "rule-cdcs", []),
        ("trip2", "v60-phev-like", "ecms-blended", []),
        ("wltc3b", "toyota-prius-like", "aecms", []),
        ("udds", "hyundai-sonata-fastsim", "ecms-const", ["--s", "2.7"]),
        ("hilly", "bmw-i3-rex-like", "ecms-cdcs", []),
        ("udds", "toyota-prius-like", "pmp", []),
    ],
)
def test_simulate_equals_the_cli_bit_for_bit(cli, tmp_path, hilly_csv, cycle, vehicle, strategy, extra):
    spec = str(hilly_csv) if cycle == "hilly" else cycle
    run_cli(cli, "simulate", "--cycle", spec, "--vehicle", vehicle, "--strategy", strategy, *extra,
            "--json", str(tmp_path / "m.json"), "--csv", str(tmp_path / "t.csv"))
    expected = json.loads((tmp_path / "m.json").read_text())
    s = float(extra[1]) if extra else None
    run = emsbench.simulate(emsbench.Cycle.from_csv(hilly_csv) if cycle == "hilly" else cycle, vehicle, strategy, s=s)
    assert without_timings(run.metrics) == without_timings(expected)
    assert_trajectory_equals_csv(run.trajectory, tmp_path / "t.csv")


def test_pmp_equals_the_cli(cli, tmp_path):
    run_cli(cli, "pmp", "--cycle", "hwfet", "--vehicle", "toyota-prius-like", "--json", str(tmp_path / "p.json"))
    expected = json.loads((tmp_path / "p.json").read_text())
    sol = emsbench.pmp("hwfet", "toyota-prius-like")
    got = without_timings(sol.report)
    got.pop("shooting"), expected.pop("shooting")
    assert got == without_timings(expected)
    assert sol.status == "optimal"


def test_export_problem_equals_the_cli(cli, tmp_path):
    run_cli(cli, "export", "--cycle", "udds", "--vehicle", "bmw-330e-like", "-o", str(tmp_path / "p.json"))
    text = emsbench.export_problem("udds", "bmw-330e-like", path=tmp_path / "q.json")
    assert text == (tmp_path / "p.json").read_text() == (tmp_path / "q.json").read_text()


def test_dp_is_below_every_strategy_on_home_made_cycles(hilly_csv):
    t = np.arange(0.0, 601.0)
    steady = emsbench.Cycle.from_arrays(t, np.minimum(t / 20.0, 1.0) * 25.0, name="steady90")
    hilly = emsbench.Cycle.from_csv(hilly_csv)
    repeated = emsbench.Cycle.builtin("udds*2")
    for cycle in (steady, hilly, repeated):
        dp = emsbench.dp(cycle, "toyota-prius-like")
        assert dp.lower_bound_g is not None and dp.lower_bound_g <= dp.fuel_g
        for strategy in ("rule-cdcs", "ecms-cdcs", "aecms"):
            run = emsbench.simulate(cycle, "toyota-prius-like", strategy)
            assert dp.lower_bound_g <= run.fuel_corrected_g, (cycle, strategy)


def test_a_certified_dp_equals_the_cli_and_refuses_a_bad_tolerance(cli, tmp_path):
    # The 330e on the motorway: its uniform grid's bracket is wide, refinement closes it.
    args = ("artemis-motorway150", "bmw-330e-like")
    run_cli(cli, "dp", "--cycle", args[0], "--vehicle", args[1], "--tolerance", "0.3", "--tolerance-g", "2",
            "--json", str(tmp_path / "c.json"))
    expected = json.loads((tmp_path / "c.json").read_text())
    sol = emsbench.dp(*args, tolerance=0.3, tolerance_g=2.0)
    assert without_timings(sol.report) == without_timings(expected)
    assert sol.certified and sol.refinements > 0
    assert sol.bracket_g == pytest.approx(sol.fuel_g - sol.lower_bound_g)
    assert sol.bracket_g <= 2.0
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="tolerance"):
            emsbench.dp("udds", tolerance=bad)
    with pytest.raises(ValueError, match="tolerance_g"):
        emsbench.dp("udds", tolerance_g=1.0)


def test_a_weighted_dp_trades_fuel_for_battery_loss(cli, tmp_path):
    plain = emsbench.dp("udds*2", "toyota-prius-like")
    weighted = emsbench.dp("udds*2", "toyota-prius-like", loss_weight=1.0)
    assert weighted.metrics["battery_loss_kj"] < plain.metrics["battery_loss_kj"]
    assert weighted.fuel_corrected_g >= plain.fuel_corrected_g * (1 - 0.005)
    run_cli(cli, "dp", "--cycle", "udds*2", "--vehicle", "toyota-prius-like", "--loss-weight", "1", "--json", str(tmp_path / "w.json"))
    assert without_timings(weighted.report) == without_timings(json.loads((tmp_path / "w.json").read_text()))
    with pytest.raises(ValueError, match="loss weight"):
        emsbench.dp("udds", loss_weight=-1.0)


def test_cost_to_go_array():
    sol = emsbench.dp("udds", "v60-phev-like", soc_step=0.005, cost_to_go=True)
    j = sol.cost_to_go
    assert j.shape == (emsbench.Cycle.builtin("udds").steps + 1, 2, len(sol.soc_grid))
    assert j.dtype == np.float32
    assert not np.isnan(j).any()
    # J_0 at the start SoC (engine off) is the solver's estimate of the optimum.
    v = emsbench.Vehicle.builtin("v60-phev-like")
    j0 = np.interp(v.battery["soc_init"], sol.soc_grid, j[0, 0])
    assert abs(j0 - sol.report["cost_to_go_g"]) < 1e-3 * max(1.0, abs(j0))
    # The terminal cost is 0 on and above the target, +inf below it.
    target = v.battery["soc_final"]
    assert (j[-1, 0][sol.soc_grid >= target + 1e-9] == 0).all()
    assert np.isinf(j[-1, 0][sol.soc_grid < target - 1e-9]).all()
    # Without the option nothing is kept.
    assert emsbench.dp("udds", soc_step=0.005).cost_to_go is None


def test_from_arrays_is_the_csv_cycle(hilly_csv):
    c = emsbench.Cycle.from_csv(hilly_csv)
    d = emsbench.Cycle.from_arrays(c.time_s, c.speed_mps, c.grade, name="hilly")
    assert without_timings(emsbench.simulate(c, None, "rule-cdcs").metrics) == without_timings(
        emsbench.simulate(d, None, "rule-cdcs").metrics
    )
    a = emsbench.dp(c, "toyota-prius-like")
    b = emsbench.dp(d, "toyota-prius-like")
    assert a.fuel_g == b.fuel_g and a.soc_final == b.soc_final
    # Lists work too.
    e = emsbench.Cycle.from_arrays([0, 1, 2, 3], [0.0, 1.0, 2.0, 0.0])
    assert e.steps == 3 and len(e) == 4


def test_an_edited_vehicle_file(cli, tmp_path):
    text = run_cli(cli, "vehicle", "--vehicle", "toyota-prius-like").stdout
    heavier = text.replace("\nmass_kg = ", "\nmass_kg = 200 + ", 1)
    assert heavier != text
    # TOML has no arithmetic: the edit is a parse error naming the line.
    (tmp_path / "bad.toml").write_text(heavier)
    with pytest.raises(ValueError, match=r"bad\.toml:\d+:\d+: `chassis\.mass_kg`"):
        emsbench.Vehicle.from_toml(tmp_path / "bad.toml")
    mass = next(line for line in text.splitlines() if line.startswith("mass_kg"))
    value = float(mass.split("=")[1].split("#")[0])
    (tmp_path / "heavy.toml").write_text(text.replace(mass, f"mass_kg = {value + 400}", 1))
    heavy = emsbench.Vehicle.from_toml(tmp_path / "heavy.toml")
    assert emsbench.dp("udds", heavy).fuel_g > emsbench.dp("udds", "toyota-prius-like").fuel_g


@pytest.mark.parametrize(
    "call,error,match",
    [
        (lambda: emsbench.Cycle.from_arrays([0, 1, 2], [0, 1]), ValueError, "time_s has 3 samples, speed_mps 2"),
        (lambda: emsbench.Cycle.from_arrays([0, 1, 2], [0, float("nan"), 1]), ValueError, "speed"),
        (lambda: emsbench.Cycle.from_arrays([0, 2, 1], [0, 1, 1]), ValueError, "time"),
        (lambda: emsbench.Cycle.from_arrays([[0, 1]], [[0, 1]]), ValueError, "one-dimensional"),
        (lambda: emsbench.Cycle.from_arrays(["a", "b"], [0, 1]), ValueError, "time_s"),
        (lambda: emsbench.Cycle.from_arrays([0, 1], [0, 1], [0.0, 0.9]), ValueError, "grade"),
        (lambda: emsbench.Vehicle.builtin("no-such-car"), ValueError, "unknown vehicle `no-such-car`"),
        (lambda: emsbench.dp("udds", "no-such-car"), ValueError, "library"),
        (lambda: emsbench.Cycle.builtin("no-such-cycle"), ValueError, "unknown cycle"),
        (lambda: emsbench.Cycle.from_csv("/no/such/file.csv"), FileNotFoundError, "file.csv"),
        (lambda: emsbench.Vehicle.from_toml("/no/such/car.toml"), FileNotFoundError, "car.toml"),
        (lambda: emsbench.dp("udds", soc_step=-0.001), ValueError, "SoC step"),
        (lambda: emsbench.dp("udds", soc_step=1e-8), MemoryError, "would need"),
        (lambda: emsbench.dp("udds", max_memory_gb=-1), ValueError, "max_memory_gb must be a positive"),
        (lambda: emsbench.simulate("udds", None, "no-such-strategy"), ValueError, "rule-cdcs"),
        (lambda: emsbench.simulate("udds", None, "ecms-const"), ValueError, "factor"),
        (lambda: emsbench.simulate("udds", None, "aecms", s=2.0), ValueError, "ecms-const"),
        (lambda: emsbench.simulate("udds", None, "aecms", {"ecms": {"no_such_field": 1}}), ValueError, "no_such_field"),
        (lambda: emsbench.simulate("udds", None, "aecms", {"ecms": {"min_on_time_s": -1.0}}), ValueError, "min_on_time_s"),
        (lambda: emsbench.simulate("udds", None, "rule-cdcs", trip_km=float("nan")), ValueError, "trip_km"),
        (lambda: emsbench.dp(42), TypeError, "Cycle"),
    ],
)
def test_bad_input_raises_never_aborts(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_a_car_falls_behind_a_trace_it_cannot_follow(cli, tmp_path):
    # The Prius cannot give US06's hardest accelerations: as every command, the
    # package drives the trace the car achieves (the same for every solver and
    # strategy), warns, and every result carries the deficit.
    run_cli(cli, "simulate", "--cycle", "us06", "--vehicle", "toyota-prius-fastsim", "--strategy", "aecms",
            "--json", str(tmp_path / "m.json"), "--csv", str(tmp_path / "t.csv"))
    expected = json.loads((tmp_path / "m.json").read_text())
    with pytest.warns(UserWarning, match="trace missed on `us06`"):
        run = emsbench.simulate("us06", "toyota-prius-fastsim", "aecms")
    assert run.metrics["trace_miss"]["distance_deficit_km"] > 0.0
    assert without_timings(run.metrics) == without_timings(expected)
    assert_trajectory_equals_csv(run.trajectory, tmp_path / "t.csv")
    with pytest.warns(UserWarning, match="trace missed"):
        dp = emsbench.dp("us06", "toyota-prius-fastsim")
    assert dp.metrics["trace_miss"] == run.metrics["trace_miss"]
    assert dp.metrics["distance_km"] == run.metrics["distance_km"]
    assert dp.fuel_corrected_g <= run.metrics["fuel_corrected_g"]
    with pytest.warns(UserWarning, match="trace missed"):
        env = HybridEmsEnv("us06", "toyota-prius-fastsim")
    env.close()


def test_a_car_that_cannot_move_raises():
    # A 50 % climb from rest: no trace the car could achieve.
    t = np.arange(0.0, 4.0)
    v = np.array([0.0, 1.0, 2.0, 2.0])
    wall = emsbench.Cycle.from_arrays(t, v, grade=np.full(4, 0.5), name="wall")
    with pytest.raises(ValueError, match="cannot follow the cycle at step 0"):
        emsbench.dp(wall, "toyota-prius-fastsim")
    with pytest.raises(ValueError, match="cannot follow the cycle at step 0"):
        emsbench.simulate(wall, "toyota-prius-fastsim")


def test_settings_dict_and_file(tmp_path):
    s = emsbench.default_settings()
    s["ecms"]["min_on_time_s"] = 0.0
    a = emsbench.simulate("wltc3b", "toyota-prius-like", "aecms", s)
    (tmp_path / "s.toml").write_text("[ecms]\nmin_on_time_s = 0.0\n")
    b = emsbench.simulate("wltc3b", "toyota-prius-like", "aecms", tmp_path / "s.toml")
    c = emsbench.simulate("wltc3b", "toyota-prius-like", "aecms")
    assert a.fuel_corrected_g == b.fuel_corrected_g != c.fuel_corrected_g


def test_solves_release_the_gil():
    ticks = 0
    done = threading.Event()

    def solve():
        emsbench.dp("trip1", "v60-phev-like")
        done.set()

    worker = threading.Thread(target=solve)
    worker.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0)
    worker.join()
    # Python ran alongside the solve (about a second): with the GIL held it
    # could not have counted at all until the solve returned.
    assert ticks > 1000


def test_cycles_listing():
    rows = emsbench.cycles()
    names = [r["name"] for r in rows]
    assert "wltc3b" in names and "trip8" in names
    wltc = next(r for r in rows if r["name"] == "wltc3b")
    assert wltc["steps"] == 1800 and abs(wltc["distance_km"] - 23.27) < 0.05


def test_run_writes_the_report(tmp_path):
    rows = emsbench.run(tmp_path / "r", vehicles=["toyota-prius-like"], cycles=["udds", "hwfet"],
                        strategies=["dp", "rule-cdcs", "ecms-cdcs"], experiments=False)
    assert len(rows) == 6
    assert (tmp_path / "r" / "report.md").is_file()
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert [r["fuel_corrected_g"] for r in summary] == [r["fuel_corrected_g"] for r in rows]
    dp = {r["cycle"]: r["fuel_corrected_g"] for r in rows if r["strategy"] == "dp"}
    assert dp["udds"] == emsbench.dp("udds", "toyota-prius-like").fuel_corrected_g
    # An occupied directory is refused (a run never overwrites another).
    with pytest.raises(Exception, match="already"):
        emsbench.run(tmp_path / "r", vehicles=["toyota-prius-like", "v60-phev-like"], cycles=["udds"], experiments=False)


def test_thermal_dp_has_a_temperature_axis():
    # The thermal Sonata: the engine temperature is a DP state.
    cold = emsbench.dp("udds", "hyundai-sonata-fastsim", soc_step=0.005, cost_to_go=True, temp_step=10.0)
    t = cold.temperature_grid
    assert t is not None and len(t) >= 2 and (np.diff(t) > 0).all()
    j = cold.cost_to_go
    assert j.shape == (emsbench.Cycle.builtin("udds").steps + 1, 2, len(t), len(cold.soc_grid))
    assert j.dtype == np.float32 and not np.isnan(j).any()
    assert cold.report["temperature_points"] == len(t)
    hot = emsbench.dp("udds", "hyundai-sonata-fastsim", soc_step=0.005, temp_step=10.0, engine_temp_start=363.0)
    assert hot.fuel_g < cold.fuel_g
    one = emsbench.dp("udds", "hyundai-sonata-fastsim", soc_step=0.005, temperature_state=False)
    assert one.temperature_grid is None and one.report["temperature_points"] is None
    with pytest.raises(ValueError, match="engine_temp_start"):
        emsbench.dp("udds", "toyota-prius-like", engine_temp_start=363.0)
    with pytest.raises(ValueError, match="temp_step"):
        emsbench.dp("udds", "hyundai-sonata-fastsim", temp_step=-1.0)
