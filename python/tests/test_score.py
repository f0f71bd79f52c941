"""emsbench.score: a Python policy scored through the Rust score machinery;
the same ECMS through the external process and as a Python callable gives the
same card, bit for bit; a policy on the environment's observation is scored
as it acts in the environment; failures fail their case only."""

from __future__ import annotations

import importlib.util
import json

import gymnasium
import numpy as np
import pytest

import emsbench

from conftest import ROOT, run_cli

spec = importlib.util.spec_from_file_location("ecms_controller", ROOT / "examples" / "ecms_controller.py")
ecms_controller = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ecms_controller)

# A small held-out set: two generated cycles on a charge-sustaining hybrid
# (the engine runs, so the controller's choices show in the fuel).
TEST_SET = dict(seed=11, generated=2, minutes=5.0, standard=False, vehicle="toyota-prius-like")
CLI_TEST_SET = ["--seed", "11", "--generated", "2", "--minutes", "5", "--generated-only", "--vehicle", "toyota-prius-like"]

# What depends on the wall clock or names the controller, not on its choices.
TIMING = ("runtime_s",)


def figures(card: dict) -> dict:
    c = json.loads(json.dumps(card))
    for key in ("controller", "command"):
        c.pop(key)
    c["overall"].pop("steps_per_s")
    for cycle in c["cycles"]:
        for key in TIMING:
            cycle.pop(key)
    return c


def test_python_callable_and_external_process_give_the_same_card(cli, tmp_path):
    cmd = f"python3 {ROOT / 'examples' / 'ecms_controller.py'} --s 2.6"
    run_cli(cli, "score", "--controller-cmd", cmd, *CLI_TEST_SET, "--out", str(tmp_path / "process"))
    process = json.loads((tmp_path / "process" / "score.json").read_text())
    card = emsbench.score(ecms_controller.EcmsController(2.6), **TEST_SET, out=tmp_path / "python")
    assert process["overall"]["ok"] == process["overall"]["cycles"] == 2
    assert sum(c["fuel_g"] for c in card["cycles"]) > 10  # the engine ran: the choices matter
    assert card["controller"] == "python" and card["command"] is None
    # Every figure of the card equal (floats compared exactly).
    assert figures(card) == figures(process)
    # The card written is the card returned, with score.json's structure.
    written = json.loads((tmp_path / "python" / "score.json").read_text())
    assert written == json.loads(json.dumps(card))
    assert set(card) == set(process) and set(card["overall"]) == set(process["overall"])
    assert (tmp_path / "python" / "report.md").read_text().startswith("# Score card: python")
    # And the external process through Python is the CLI's card.
    again = emsbench.score(controller_cmd=cmd, **TEST_SET)
    assert figures(again) == figures(process)
    # The Rust ecms-const with the same factor chooses alike.
    rust = emsbench.score(strategy="ecms-const", s=2.6, **TEST_SET)
    for a, b in zip(rust["cycles"], card["cycles"]):
        assert a["fuel_g"] == b["fuel_g"] and a["soc_final"] == b["soc_final"]


def threshold_policy(obs: np.ndarray) -> int:
    """Engine on (charging a little) below 55 % SoC, electric above: a
    Discrete action of the default 11 levels."""
    return 14 if obs[3] < 0.55 else 4


class RandomPolicy:
    """Every Discrete action of the default 11 levels, drawn from a seed: the
    score's candidate scan and the environment's power-order search meet
    every level and both engine states."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> int:
        return int(self.rng.integers(22))


@pytest.mark.parametrize("make_policy", [lambda: threshold_policy, lambda: RandomPolicy(4)], ids=["threshold", "random"])
def test_a_policy_on_the_env_observation_is_scored_as_it_acts_in_the_env(tmp_path, make_policy):
    car = "toyota-prius-like"
    card = emsbench.score(make_policy(), observation="env", action_type="discrete", seed=3,
                          generated=1, minutes=4.0, standard=False, vehicle=car, out=tmp_path)
    (row,) = card["cycles"]
    assert row["status"] == "ok", row
    (csv,) = (tmp_path / "cycles").glob("*.csv")
    env = gymnasium.make("emsbench/HybridEms-v0", cycle=emsbench.Cycle.from_csv(csv), vehicle=car)
    obs, _ = env.reset(seed=0)
    policy = make_policy()
    terminated = False
    while not terminated:
        obs, _, terminated, _, info = env.step(policy(obs))
    assert info["episode_fuel_g"] == row["fuel_g"]
    assert info["soc_final"] == row["soc_final"]
    assert info["episode_fuel_corrected_g"] == row["fuel_corrected_g"]


def test_a_continuous_env_policy_runs():
    card = emsbench.score(lambda obs: np.array([1.0 if obs[3] < 0.5 else 0.0, 0.0], dtype=np.float32),
                          observation="env", action_type="continuous", generated=1, minutes=3.0,
                          standard=False, vehicle="toyota-prius-like")
    assert card["overall"]["ok"] == 1


class FailsOnce:
    """ECMS that raises on the first cycle it sees, at step 7."""

    def __init__(self):
        self.inner = ecms_controller.EcmsController(2.6)
        self.cycles = 0

    def reset(self, start):
        self.cycles += 1
        self.inner.reset(start)

    def __call__(self, step):
        if self.cycles == 1 and step["k"] == 7:
            raise ValueError("a bug in the controller")
        return self.inner(step)


def test_a_policy_that_raises_fails_its_case_and_the_others_go_on():
    card = emsbench.score(FailsOnce(), **TEST_SET)
    o = card["overall"]
    assert o["cycles"] == 2 and o["ok"] == 1 and len(o["failed"]) == 1 and not o["complete"]
    (bad,) = [c for c in card["cycles"] if c["status"] != "ok"]
    assert "the policy raised at step 7" in bad["reason"] and "ValueError: a bug in the controller" in bad["reason"]


@pytest.mark.parametrize(
    "answer,match",
    [
        (lambda step: "seven", "give a candidate index"),
        (lambda step: True, "give a candidate index"),
        (lambda step: 10**6, "not one of the step's"),
        (lambda step: {"candidate": step["candidates"][0]["index"], "x": 1}, "is not"),
        (lambda step: {"candidate": step["candidates"][0]["index"], "s": float("nan")}, "is not"),
    ],
)
def test_garbage_answers_fail_the_case_with_the_reason(answer, match):
    card = emsbench.score(answer, seed=1, generated=1, minutes=2.0, standard=False, soc_init=0.25)
    (row,) = card["cycles"]
    assert row["status"] == "error"
    assert row["reason"] is not None
    import re

    assert re.search(match, row["reason"]), row["reason"]


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="exactly one controller"):
        emsbench.score(threshold_policy, strategy="ecms-blended")
    with pytest.raises(ValueError, match="exactly one controller"):
        emsbench.score()
    with pytest.raises(TypeError, match="callable"):
        emsbench.score(42)
    with pytest.raises(ValueError, match="observation"):
        emsbench.score(threshold_policy, observation="pixels")
    with pytest.raises(ValueError, match="action_type"):
        emsbench.score(threshold_policy, observation="env", action_type="mixed")
    with pytest.raises(ValueError, match="unknown cycle"):
        emsbench.score(threshold_policy, train=["udds", "no-such-cycle"])
    with pytest.raises(ValueError, match="soc_init"):
        emsbench.score(threshold_policy, soc_init=1.5)
