"""The vector environment's throughput (a benchmark, not a test: it measures,
it does not judge): steps per second of ``emsbench.gym.HybridEmsVectorEnv``
at N = 1, 16, 256 sub-environments (N steps per call), against the single
environment (``HybridEmsEnv``, unwrapped, one call per step), on the Discrete
action with random actions drawn beforehand. The DP reference of each
episode's end is solved before the timing. The figures depend on the machine
and its load; the script prints the CPU count and load average beside them.

    python scripts/bench-vector.py [--cycle wltc3b] [--vehicle v60-phev-like] [--steps 400000] [--n 1,16,256]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from emsbench.gym import HybridEmsEnv, HybridEmsVectorEnv


def single_rate(env: HybridEmsEnv, actions: list[int]) -> float:
    env.reset(seed=0)
    step = env.step
    started = time.perf_counter()
    for a in actions:
        if step(a)[2]:
            env.reset()
    return len(actions) / (time.perf_counter() - started)


def vector_rate(vec: HybridEmsVectorEnv, actions: np.ndarray) -> float:
    vec.reset(seed=0)
    step = vec.step
    started = time.perf_counter()
    for a in actions:
        step(a)
    return actions.size / (time.perf_counter() - started)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default="wltc3b")
    ap.add_argument("--vehicle", default="v60-phev-like")
    ap.add_argument("--steps", type=int, default=400_000, help="sub-environment steps per measurement")
    ap.add_argument("--n", default="1,16,256")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; {a.cycle}, {a.vehicle}, Discrete, "
          f"median of {a.repeats} × {a.steps:,} steps")
    rng = np.random.default_rng(0)
    env = HybridEmsEnv(a.cycle, a.vehicle)
    env.reference()
    actions = [int(x) for x in rng.integers(env.action_space.n, size=a.steps)]
    base = statistics.median(single_rate(env, actions) for _ in range(a.repeats))
    print(f"single env (HybridEmsEnv.step)      {base:>12,.0f} steps/s")
    for n in (int(x) for x in a.n.split(",")):
        vec = HybridEmsVectorEnv(n, a.cycle, a.vehicle)
        vec.reference(0)
        calls = max(1, a.steps // n)
        table = rng.integers(env.action_space.n, size=(calls, n)).astype(np.int64)
        rate = statistics.median(vector_rate(vec, table) for _ in range(a.repeats))
        print(f"vector env, N = {n:>4} ({calls:>7,} calls) {rate:>12,.0f} steps/s  ({rate / base:.1f} × the single env)")


if __name__ == "__main__":
    main()
