"""The Gymnasium environment: the API checker, the ECMS reproduction, scoring
against the DP, determinism, and bad actions."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import emsbench

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from ecms_policy import EcmsPolicy, run_episode  # noqa: E402


def wall():
    """A 50 % climb from rest: a car that cannot move on it cannot follow it."""
    t = np.arange(0.0, 4.0)
    return emsbench.Cycle.from_arrays(t, np.array([0.0, 1.0, 2.0, 2.0]), grade=np.full(4, 0.5), name="wall")


@pytest.mark.parametrize("env_id", ["emsbench/HybridEms-v0", "emsbench/HybridEmsContinuous-v0"])
def test_check_env_passes(env_id):
    import warnings

    env = gymnasium.make(env_id, cycle="udds", vehicle="toyota-prius-like")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    # Finite observation bounds: nothing about infinite bounds to warn of.
    messages = [str(w.message) for w in caught]
    assert not [m for m in messages if "inf" in m.lower() or "bound" in m.lower()], messages
    low, high = env.observation_space.low, env.observation_space.high
    assert np.isfinite(low).all() and np.isfinite(high).all()


@pytest.mark.parametrize("vehicle,s", [("v60-phev-like", 2.9), ("toyota-prius-like", 2.65), ("bmw-330e-like", 2.7)])
def test_python_ecms_through_the_env_reproduces_rust_ecms_const(vehicle, s):
    env = gymnasium.make("emsbench/HybridEmsContinuous-v0", cycle="wltc3b", vehicle=vehicle)
    total, info = run_episode(env, EcmsPolicy(env, s))
    rust = emsbench.simulate("wltc3b", vehicle, "ecms-const", s=s)
    got = info["episode_fuel_corrected_g"]
    assert abs(got - rust.fuel_corrected_g) <= 1e-9 * rust.fuel_corrected_g
    assert abs(info["soc_final"] - rust.soc_final) <= 1e-12
    episode = env.unwrapped.result()
    # The same candidate at every step.
    assert np.array_equal(episode.trajectory["candidate"][:-1], rust.trajectory["candidate"][:-1])
    # The return is minus the corrected fuel, as the benchmark scores.
    assert abs(total + got) <= 1e-9 * got


def test_the_episode_is_scored_against_the_dp():
    env = gymnasium.make("emsbench/HybridEms-v0", cycle="udds", vehicle="toyota-prius-like")
    env.action_space.seed(3)
    obs, _ = env.reset(seed=3)
    terminated, total = False, 0.0
    while not terminated:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert not truncated and env.observation_space.contains(obs)
        total += reward
    dp = emsbench.dp("udds", "toyota-prius-like")
    assert info["dp_fuel_corrected_g"] == dp.fuel_corrected_g
    assert info["episode_fuel_corrected_g"] >= dp.fuel_corrected_g  # DP ≤ every policy
    assert info["gap_pct"] == pytest.approx(
        100 * (info["episode_fuel_corrected_g"] - dp.fuel_corrected_g) / dp.fuel_corrected_g
    )
    assert total == pytest.approx(-info["episode_fuel_corrected_g"], rel=1e-12)
    ref = env.unwrapped.reference()
    assert ref.fuel_corrected_g == dp.fuel_corrected_g
    assert np.array_equal(ref.path, dp.path)


def test_following_the_dp_path_through_the_env_scores_a_zero_gap():
    env = gymnasium.make("emsbench/HybridEmsContinuous-v0", cycle="hwfet", vehicle="bmw-330e-like")
    core = env.unwrapped
    path = core.reference().path
    obs, _ = env.reset(seed=0)
    p_dis, p_chg = core.power_scale_w
    for i in path:
        c = core.candidates()
        p = c["battery_w"][i]
        action = np.array([float(c["engine_on"][i]), p / p_dis if p >= 0 else p / p_chg], dtype=np.float32)
        obs, reward, terminated, _, info = env.step(action)
    assert terminated
    # The action addresses the candidate up to float32 rounding and ties of
    # equal battery power (broken by less fuel): at most the DP's fuel.
    assert info["gap_pct"] <= 1e-9


def test_deterministic_under_a_seed():
    def episode(seed):
        env = gymnasium.make("emsbench/HybridEms-v0", cycles=["udds", "hwfet", "nedc"], vehicle="toyota-prius-like")
        env.action_space.seed(seed)
        obs, info = env.reset(seed=seed)
        trace = [info["cycle"], obs.tobytes()]
        terminated = False
        while not terminated:
            obs, reward, terminated, _, _ = env.step(env.action_space.sample())
            trace.append((obs.tobytes(), reward))
        return trace

    a, b = episode(7), episode(7)
    assert a == b
    seen = {episode(s)[0] for s in range(6)}
    assert len(seen) > 1  # the seed draws the cycle


def test_home_made_cycles_and_odd_grids():
    t = np.arange(0.0, 301.0)
    cruise = emsbench.Cycle.from_arrays(t, np.minimum(t / 10.0, 1.0) * 27.0, name="cruise")
    hill = emsbench.Cycle.from_arrays(t, np.full_like(t, 15.0), grade=0.05 * np.sin(t / 30.0), name="hill")
    for cycle in (cruise, hill):
        for levels in (2, 7):
            env = gymnasium.make("emsbench/HybridEms-v0", cycle=cycle, vehicle="bmw-i3-rex-like", levels=levels, soc_step=0.004)
            assert env.action_space.n == 2 * levels
            obs, _ = env.reset(seed=0)
            terminated = False
            while not terminated:
                obs, _, terminated, _, info = env.step(2 * levels - 1)
            assert info["gap_pct"] >= -0.5  # the coarse grid's tolerance
            assert obs[5] == 1.0 and obs[6] == 0.0


def test_bad_actions_raise():
    env = gymnasium.make("emsbench/HybridEms-v0", cycle="udds", vehicle="toyota-prius-like").unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    for bad in (-1, 22, 10**12):
        with pytest.raises(ValueError, match="out of range"):
            env.step(bad)
    box = gymnasium.make("emsbench/HybridEmsContinuous-v0", cycle="udds").unwrapped
    box.reset(seed=0)
    for bad in ([0.5, 1.5], [-0.1, 0.0], [float("nan"), 0.0]):
        with pytest.raises(ValueError, match="out of range"):
            box.step(np.array(bad, dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        box.step(np.zeros(3, dtype=np.float32))
    short = gymnasium.make("emsbench/HybridEms-v0", cycle=emsbench.Cycle.from_arrays([0, 1, 2], [0, 1, 0])).unwrapped
    short.reset(seed=0)
    short.step(0)
    short.step(0)
    with pytest.raises(RuntimeError, match="ended"):
        short.step(0)


def test_bad_construction_raises():
    with pytest.raises(ValueError, match="unknown cycle"):
        gymnasium.make("emsbench/HybridEms-v0", cycle="no-such-cycle")
    with pytest.raises(ValueError, match="unknown vehicle"):
        gymnasium.make("emsbench/HybridEms-v0", vehicle="no-such-car")
    with pytest.raises(ValueError, match="levels"):
        gymnasium.make("emsbench/HybridEms-v0", levels=1)
    with pytest.raises(ValueError, match="action_type"):
        gymnasium.make("emsbench/HybridEms-v0", action_type="mixed")
    with pytest.raises(ValueError, match="cycles is empty"):
        gymnasium.make("emsbench/HybridEms-v0", cycles=[])
    # A 50 % climb from rest: no trace the car could achieve (a trace it can
    # only fall behind is driven as achieved, with a warning).
    with pytest.raises(ValueError, match="cannot follow"):
        gymnasium.make("emsbench/HybridEms-v0", cycle=wall(), vehicle="toyota-prius-like")


def test_ending_early_never_pays():
    # Always engine off: the Prius empties its battery and cannot recover.
    env = gymnasium.make("emsbench/HybridEms-v0", cycle="wltc3b", vehicle="toyota-prius-like")
    env.reset(seed=0)
    terminated, total, info = False, 0.0, {}
    while not terminated:
        _, reward, terminated, _, info = env.step(0)
        total += reward
    assert "failed" in info and info["failed_at_step"] < 1800
    assert info["episode_fuel_corrected_g"] > info["dp_fuel_corrected_g"]
    assert info["gap_pct"] > 0
    assert total == pytest.approx(-info["episode_fuel_corrected_g"], rel=1e-12)


def test_a_grid_the_reference_cannot_afford_is_refused_at_construction():
    with pytest.raises(MemoryError, match="soc_step"):
        gymnasium.make("emsbench/HybridEms-v0", cycle="udds", soc_step=1e-7)


def test_every_cycle_of_the_list_is_checked_at_construction():
    with pytest.raises(ValueError, match="cannot follow"):
        gymnasium.make("emsbench/HybridEms-v0", cycles=["udds", wall()], vehicle="toyota-prius-like")
    # 6 m/s² for ten seconds: the Prius falls behind, and says so.
    t = np.arange(0.0, 20.0)
    rocket = emsbench.Cycle.from_arrays(t, np.minimum(t * 6, 60), name="rocket")
    with pytest.warns(UserWarning, match="trace missed on `rocket`"):
        gymnasium.make("emsbench/HybridEms-v0", cycles=["udds", rocket], vehicle="toyota-prius-like")
