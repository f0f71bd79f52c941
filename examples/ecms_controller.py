#!/usr/bin/env python3
"""An ECMS controller with a constant equivalence factor, as an external
process for `emsbench score --controller-cmd` (docs/score-protocol.md).

    emsbench score --controller-cmd 'python3 examples/ecms_controller.py --s 2.6'

Each step it picks, among the step's feasible candidates, the one with the
least equivalent fuel

    fuel_g + [starts] * P_pen(v) * dt / Q_lhv + s * P_chem * dt / Q_lhv

with the perceived start penalty P_pen falling linearly from 40 kW at rest to
5 kW at 100 km/h, and the engine kept on for at least 4 s once started: the
Rust strategy `ecms-const` with the default [ecms] settings, computed in the
same order of floating-point operations, so the two choose the same candidate
at every step (tests/score.rs checks it bit for bit). Standard library only.
"""
import argparse
import json
import math
import sys


def total_key(x):
    """Orders floats as Rust's f64::total_cmp does for non-NaN values
    (-0.0 before +0.0)."""
    return (x, math.copysign(1.0, x))


def start_penalty_w(speed_mps, a):
    x = min(max(speed_mps * 3.6 / a.penalty_speed_kmh, 0.0), 1.0)
    return 1e3 * (a.penalty_low_kw + x * (a.penalty_high_kw - a.penalty_low_kw))


def decide(step, s, lhv, a):
    dt = step["dt_s"]
    per_joule = s * dt / lhv
    penalty_g = start_penalty_w(step["speed_mps"], a) * dt / lhv
    engine_required = step["engine_on"] and step["engine_on_for_s"] < a.min_on_time_s

    def pick(only_engine_on):
        best = None
        for c in step["candidates"]:
            if only_engine_on and not c["engine_on"]:
                continue
            # The terms in the Rust order, zeros included (x + 0.0 is x,
            # but -0.0 + 0.0 is +0.0: the same bits as the Rust sum).
            cost = c["fuel_g"] + (penalty_g if c["starts"] else 0.0) + 0.0
            cost = cost + per_joule * c["chemical_w"]
            key = (total_key(cost), total_key(c["chemical_w"]))
            if best is None or key < best[0]:
                best = (key, c["index"])
        return None if best is None else best[1]

    if engine_required:
        i = pick(True)
        if i is not None:
            return i
    return pick(False)


class EcmsController:
    """The controller as a Python policy: ``reset(start)`` with the start
    message, then ``controller(step)`` per step message, answering as the
    process does. ``emsbench.score(EcmsController(2.6), ...)`` scores it
    in-process, with the same messages (docs/score-protocol.md)."""

    def __init__(self, s=None, penalty_low_kw=40.0, penalty_high_kw=5.0,
                 penalty_speed_kmh=100.0, min_on_time_s=4.0):
        self.a = argparse.Namespace(penalty_low_kw=penalty_low_kw, penalty_high_kw=penalty_high_kw,
                                    penalty_speed_kmh=penalty_speed_kmh, min_on_time_s=min_on_time_s)
        self.s_given = s
        self.s, self.lhv = s, None

    def reset(self, start):
        self.lhv = start["vehicle"]["lhv_j_per_g"]
        self.s = start["trip"]["s_sustain"] if self.s_given is None else self.s_given

    def __call__(self, step):
        return {"candidate": decide(step, self.s, self.lhv, self.a), "s": self.s}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--s", type=float, default=None,
                   help="the equivalence factor (default: the vehicle's s_sustain, from the start line)")
    p.add_argument("--penalty-low-kw", type=float, default=40.0)
    p.add_argument("--penalty-high-kw", type=float, default=5.0)
    p.add_argument("--penalty-speed-kmh", type=float, default=100.0)
    p.add_argument("--min-on-time-s", type=float, default=4.0)
    a = p.parse_args()
    controller = EcmsController(a.s, a.penalty_low_kw, a.penalty_high_kw, a.penalty_speed_kmh, a.min_on_time_s)
    for line in sys.stdin:
        msg = json.loads(line)
        if msg["type"] == "start":
            controller.reset(msg)
        elif msg["type"] == "step":
            sys.stdout.write(json.dumps(controller(msg)) + "\n")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
