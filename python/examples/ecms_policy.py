"""A constant-s ECMS written in Python, run through the Gymnasium environment
and scored against the DP optimum of the same cycle and vehicle.

Per step it reads the step's candidate table (``env.unwrapped.candidates()``)
and picks the candidate minimising the equivalent fuel

    fuel + start fuel + [engine starts] * start penalty + s * P_chem * dt / Q_lhv

with emsbench's own start penalty (falling with speed) and minimum engine
on-time, ties broken by less chemical power, then by index: the rule of the
Rust ``ecms-const``. It sends its choice as a continuous action (engine state,
battery power fraction), which the environment maps back to that candidate.

    python3 python/examples/ecms_policy.py [--cycle wltc3b] [--vehicle toyota-prius-like] [--s 2.7]

(from the repository's root, with the package installed: `pip install ./python`)
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np

import emsbench


class EcmsPolicy:
    """Constant-s ECMS on the environment's candidate table."""

    def __init__(self, env: gymnasium.Env, s: float, settings: dict | None = None):
        self.env = env.unwrapped
        self.s = float(s)
        ecms = (settings or emsbench.default_settings())["ecms"]
        self.low_kw = ecms["start_penalty_low_kw"]
        self.high_kw = ecms["start_penalty_high_kw"]
        self.speed_kmh = ecms["start_penalty_speed_kmh"]
        self.min_on_s = ecms["min_on_time_s"]
        self.lhv = self.env.vehicle.lhv_j_per_g
        self.p_dis, self.p_chg = self.env.power_scale_w

    def choose(self, c: dict) -> int:
        """The index of the candidate ECMS applies at this step (``c``: the
        step's candidates)."""
        dt, speed = c["dt_s"], c["speed_mps"]
        x = min(max(speed * 3.6 / self.speed_kmh, 0.0), 1.0)
        penalty_g = 1e3 * (self.low_kw + x * (self.high_kw - self.low_kw)) * dt / self.lhv
        per_joule = self.s * dt / self.lhv
        starts = c["engine_on"] & (not c["engine_was_on"])
        feasible = c["feasible"]
        chem = np.where(feasible, c["chemical_w"], 0.0)
        cost = c["fuel_g"] + np.where(starts, penalty_g, 0.0) + per_joule * chem
        required = c["engine_was_on"] and c["engine_on_for_s"] < self.min_on_s
        for only_on in [True, False] if required else [False]:
            ok = feasible & c["engine_on"] if only_on else feasible
            idx = np.flatnonzero(ok)
            if idx.size:
                order = np.lexsort((chem[idx], cost[idx]))
                return int(idx[order[0]])
        raise RuntimeError("no feasible candidate")

    def action(self, obs: np.ndarray) -> np.ndarray:
        """The continuous action that addresses the chosen candidate."""
        c = self.env.candidates()
        i = self.choose(c)
        p = float(c["battery_w"][i])
        fraction = p / self.p_dis if p >= 0.0 else p / self.p_chg
        return np.array([1.0 if c["engine_on"][i] else 0.0, fraction], dtype=np.float32)


def run_episode(env: gymnasium.Env, policy: EcmsPolicy, seed: int = 0):
    obs, _ = env.reset(seed=seed)
    total, terminated, info = 0.0, False, {}
    while not terminated:
        obs, reward, terminated, _, info = env.step(policy.action(obs))
        total += reward
    return total, info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default="wltc3b")
    ap.add_argument("--vehicle", default="toyota-prius-like")
    ap.add_argument("--s", type=float, default=2.7, help="the equivalence factor")
    a = ap.parse_args()
    env = gymnasium.make("emsbench/HybridEmsContinuous-v0", cycle=a.cycle, vehicle=a.vehicle)
    total, info = run_episode(env, EcmsPolicy(env, a.s))
    rust = emsbench.simulate(a.cycle, a.vehicle, "ecms-const", s=a.s)
    print(f"cycle {a.cycle}, vehicle {a.vehicle}, s = {a.s}")
    print(f"python ECMS     {info['episode_fuel_corrected_g']:.3f} g corrected (return {total:.3f})")
    print(f"rust ecms-const {rust.fuel_corrected_g:.3f} g corrected")
    print(f"DP optimum      {info['dp_fuel_corrected_g']:.3f} g corrected")
    print(f"gap to DP       {info['gap_pct']:+.2f} %")


if __name__ == "__main__":
    main()
