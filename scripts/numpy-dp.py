"""A numpy DP on an exported problem, timed against `emsbench dp` with each kernel.

A peer for the DP's speed (issue 32), not a second reference: the same problem
(`emsbench export`, docs/problem-format.md), the same SoC grid, engine state,
battery step and linear interpolation of the cost-to-go, vectorised over grid
points × candidates per stage, the cost-to-go history kept in float32 as
emsbench keeps it. It leaves out emsbench's boundary line of the final
constraint (a cell with an infeasible end is infeasible here, which can cost a
little fuel where the target binds) and the certificate (the lower bound).

For each kernel this CPU runs (EMSBENCH_SIMD forced), `emsbench dp --problem
FILE --json` is run with the same grid; printed per kernel: emsbench's
backward + forward time, the process's wall time, and numpy's solve time over
each (the wall-time ratio). Load on the machine is printed with every figure.

    python scripts/numpy-dp.py [--problem FILE | --cycle trip2] [--emsbench target/release/emsbench]
        [--kernels portable,avx2,avx512,neon] [--repeats 3]

Needs numpy (`pip install numpy`).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np


def load(path: Path) -> dict:
    d = json.loads(path.read_text())
    if d.get("format") != "emsbench.problem.v1":
        raise ValueError(f"{path}: not an emsbench.problem.v1 file (format {d.get('format')!r})")
    return d


def solve(d: dict, soc_step: float) -> tuple[float, float, int]:
    """Backward recursion and forward pass; (fuel [g], seconds, evaluations)."""
    started = time.perf_counter()
    soc, bat = d["soc"], d["battery"]
    lo, hi = soc["min"], soc["max"]
    m = int(np.floor((hi - lo) / soc_step * (1 + 1e-12))) + 1
    grid = lo + np.arange(m) * soc_step
    bp = np.asarray(bat["soc_breakpoints"])
    tables = {k: np.asarray(bat[k]) for k in ("voc_v", "r_discharge_ohm", "r_charge_ohm")}

    def voc_r(s):
        return (np.interp(s, bp, tables["voc_v"]), np.interp(s, bp, tables["r_discharge_ohm"]),
                np.interp(s, bp, tables["r_charge_ohm"]))

    voc, r_dis, r_chg = voc_r(grid)
    i_dis, i_chg = bat["current_max_discharge_a"], bat["current_max_charge_a"]
    start_fuel = d["engine_start_fuel_g"]
    steps = [(np.asarray(s["fuel_g"]), np.asarray(s["power_w"]), np.asarray(s["engine_on"], bool),
              s["dt_s"] / (3600.0 * bat["capacity_ah"])) for s in d["steps"]]
    n = len(steps)
    inv = 1.0 / soc_step

    def step_to(s, v, rd, rc, fuel, p, kappa):
        """Next SoC and feasibility of every (point, candidate) pair."""
        r = np.where(p < 0.0, rc[:, None], rd[:, None])
        disc = (v * v)[:, None] - 4.0 * r * p
        i = 2.0 * p / (v[:, None] + np.sqrt(np.maximum(disc, 0.0)))
        s1 = s[:, None] - i * kappa
        ok = (disc >= 0) & (i <= i_dis) & (-i <= i_chg) & (s1 >= lo) & (s1 <= hi)
        return s1, ok

    def interp(jn, s1, on):
        """J_{k+1}(s1, state on) with +inf never mixed with a finite value."""
        x = (s1 - lo) * inv
        idx = np.clip(x.astype(np.int64), 0, m - 2)
        w = np.clip(x - idx, 0.0, 1.0)
        state = np.broadcast_to(on, s1.shape).astype(np.int64)
        a, b = jn[state, idx], jn[state, idx + 1]
        fin = np.isfinite(a) & np.isfinite(b)
        with np.errstate(invalid="ignore"):
            v = np.where(fin, a + w * (b - a), np.where((w == 0) & np.isfinite(a), a, np.inf))
        return v

    history = np.empty((n + 1, 2, m), np.float32)
    jn = np.where(grid >= soc["final_min"], 0.0, np.inf)
    jn = np.stack([jn, jn])
    history[n] = jn
    evaluations = 0
    for k in range(n - 1, -1, -1):
        fuel, p, on, kappa = steps[k]
        s1, ok = step_to(grid, voc, r_dis, r_chg, fuel, p, kappa)
        cost = np.where(ok, fuel[None, :] + interp(jn, s1, on[None, :]), np.inf)
        j_on = cost.min(axis=1)
        j_off = (cost + start_fuel * on[None, :]).min(axis=1)
        jn = np.stack([j_off, j_on])
        history[k] = jn
        evaluations += 2 * m * len(fuel)

    # Forward: re-optimise at the true state every step, exact battery step.
    s, engine, total = soc["init"], False, 0.0
    for k in range(n):
        fuel, p, on, kappa = steps[k]
        v, rd, rc = (np.atleast_1d(x) for x in voc_r(np.array([s])))
        s1, ok = step_to(np.array([s]), v, rd, rc, fuel, p, kappa)
        start = start_fuel * (on & (not engine))
        cost = np.where(ok[0], fuel + start + interp(history[k + 1].astype(np.float64), s1, on[None, :])[0],
                        np.inf)
        c = int(np.argmin(cost))
        if not np.isfinite(cost[c]):
            raise RuntimeError(f"numpy DP: no feasible candidate at step {k}")
        total += fuel[c] + start[c]
        s, engine = float(s1[0, c]), bool(on[c])
    return total, time.perf_counter() - started, evaluations


def load_avg() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", type=Path, help="an exported problem (default: export --cycle's)")
    ap.add_argument("--cycle", default="trip2")
    ap.add_argument("--emsbench", default="target/release/emsbench")
    ap.add_argument("--kernels", default="portable,avx2,avx512,neon",
                    help="kernels to time; those this CPU lacks are skipped (emsbench refuses them)")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="numpy-dp-"))
    problem = a.problem
    if problem is None:
        problem = tmp / f"{a.cycle}.json"
        subprocess.run([a.emsbench, "export", "--cycle", a.cycle, "-o", str(problem)], check=True,
                       stdout=subprocess.DEVNULL)
    d = load(problem)
    step = d["soc"]["step"]

    numpy_s = []
    for _ in range(a.repeats):
        fuel, seconds, evaluations = solve(d, step)
        numpy_s.append(seconds)
        print(f"numpy: {fuel:.3f} g in {seconds:.2f} s ({evaluations / seconds:.3e} evaluations/s; {load_avg()})",
              flush=True)
    npy = statistics.median(numpy_s)

    for kernel in a.kernels.split(","):
        env = dict(os.environ, EMSBENCH_SIMD=kernel)
        solver, walls, out = [], [], tmp / f"dp-{kernel}.json"
        for _ in range(a.repeats):
            started = time.perf_counter()
            r = subprocess.run([a.emsbench, "dp", "--problem", str(problem), "--json", str(out)], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            wall = time.perf_counter() - started
            if r.returncode != 0:
                print(f"{kernel}: skipped ({r.stderr.strip().splitlines()[-1]})")
                break
            j = json.loads(out.read_text())
            if j["simd"] != kernel:
                raise RuntimeError(f"asked for {kernel}, emsbench ran {j['simd']}")
            solver.append(j["backward_s"] + j["forward_s"])
            walls.append(wall)
            print(f"{kernel}: {j['fuel_g']:.3f} g, backward + forward {solver[-1]:.3f} s, process {wall:.2f} s "
                  f"({load_avg()})", flush=True)
        if solver:
            sv, wl = statistics.median(solver), statistics.median(walls)
            print(f"{kernel}: numpy {npy:.2f} s / emsbench solve {sv:.3f} s = {npy / sv:.1f}×; "
                  f"/ emsbench process {wl:.2f} s = {npy / wl:.1f}× (medians of {len(solver)})")


if __name__ == "__main__":
    main()
