"""A random policy on the Discrete environment, scored against the DP optimum:
the floor any learned policy should clear.

    python3 python/examples/random_policy.py [--cycle udds] [--vehicle toyota-prius-like] [--episodes 5]
"""

from __future__ import annotations

import argparse

import gymnasium

import emsbench  # noqa: F401  (registers the environments)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycle", default="udds")
    ap.add_argument("--vehicle", default="toyota-prius-like")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    env = gymnasium.make("emsbench/HybridEms-v0", cycle=a.cycle, vehicle=a.vehicle)
    env.action_space.seed(a.seed)
    for episode in range(a.episodes):
        env.reset(seed=a.seed + episode)
        terminated, total, info = False, 0.0, {}
        while not terminated:
            _, reward, terminated, _, info = env.step(env.action_space.sample())
            total += reward
        print(
            f"episode {episode}: {info['episode_fuel_corrected_g']:.1f} g corrected, "
            f"SoC {info['soc_final']:.3f}, DP {info['dp_fuel_corrected_g']:.1f} g, "
            f"gap {info['gap_pct']:+.1f} %"
        )


if __name__ == "__main__":
    main()
