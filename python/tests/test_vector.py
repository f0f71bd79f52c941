"""The vector environment: N sub-environments stepped in one call equal N
single environments stepped alike, bit for bit; next-step autoreset; bad
actions raise and step nothing."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import emsbench
from emsbench.gym import HybridEmsEnv, HybridEmsVectorEnv

CAR = "toyota-prius-like"
# A coarse reference grid: the DP at each episode's end is solved once per
# cycle; these tests check the stepping, not the DP.
SOC_STEP = 0.004


def lockstep(action_type: str, cycles, n: int, steps: int, actions) -> int:
    """Steps a vector and n single environments with the same actions;
    asserts equality at every step; returns the episodes finished."""
    vec = HybridEmsVectorEnv(n, vehicle=CAR, cycles=cycles, action_type=action_type, soc_step=SOC_STEP)
    singles = [HybridEmsEnv(vehicle=CAR, cycles=cycles, action_type=action_type, soc_step=SOC_STEP) for _ in range(n)]
    obs, info = vec.reset(seed=5)
    assert obs.shape == (n, 7) and obs.dtype == np.float32
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=5 + i)
        assert o.tobytes() == obs[i].tobytes()
        assert inf["steps"] == info["steps"][i]
    resetting = [False] * n
    finished = 0
    for t in range(steps):
        a = actions(t)
        obs, rew, term, trunc, info = vec.step(a)
        assert not trunc.any()
        for i, env in enumerate(singles):
            if resetting[i]:
                o, _ = env.reset()
                r, d, inf = 0.0, False, None
                assert not info["_fuel_g"][i]
            else:
                o, r, d, _, inf = env.step(a[i])
                assert info["_fuel_g"][i] and info["fuel_g"][i] == inf["fuel_g"]
                assert info["candidate"][i] == inf["candidate"]
            assert o.tobytes() == obs[i].tobytes(), (t, i)
            assert rew[i] == r and term[i] == d, (t, i)
            if d:
                finished += 1
                assert info["_episode_fuel_corrected_g"][i]
                assert info["episode_fuel_corrected_g"][i] == inf["episode_fuel_corrected_g"]
                assert info["dp_fuel_corrected_g"][i] == inf["dp_fuel_corrected_g"]
                assert info["gap_pct"][i] == inf["gap_pct"]
            resetting[i] = d
    return finished


def test_vector_equals_single_envs_discrete_with_autoreset_and_cycle_draws():
    rng = np.random.default_rng(0)
    n, steps = 4, 1400
    table = rng.integers(0, 22, size=(steps, n)).astype(np.int64)
    # hwfet (765 steps) and nedc (1180) end inside the run: autoreset and a
    # new cycle drawn from each sub-environment's own seed.
    finished = lockstep("discrete", ["hwfet", "nedc", "udds"], n, steps, lambda t: table[t])
    assert finished >= 2


def test_vector_equals_single_envs_continuous():
    rng = np.random.default_rng(1)
    n, steps = 3, 800
    table = np.stack([rng.uniform(0, 1, size=(steps, n)), rng.uniform(-1, 1, size=(steps, n))], axis=-1)
    finished = lockstep("continuous", ["hwfet"], n, steps, lambda t: table[t])
    assert finished == n


def test_many_envs_step_on_threads_as_on_one():
    # 64 sub-environments and more step on the thread pool: the same
    # figures as one by one.
    n = 80
    vec = HybridEmsVectorEnv(n, cycle="udds", vehicle=CAR, soc_step=SOC_STEP)
    one = HybridEmsVectorEnv(1, cycle="udds", vehicle=CAR, soc_step=SOC_STEP)
    rng = np.random.default_rng(2)
    acts = rng.integers(0, 22, size=(200, n)).astype(np.int64)
    vec.reset(seed=0)
    traces = []
    for i in (0, 37, 79):
        one.reset(seed=0)
        traces.append([one.step(acts[t, i : i + 1])[0][0].tobytes() for t in range(200)])
    got = [vec.step(acts[t])[0] for t in range(200)]
    for j, i in enumerate((0, 37, 79)):
        assert [g[i].tobytes() for g in got] == traces[j]


def test_autoreset_next_step():
    short = emsbench.Cycle.from_arrays([0, 1, 2, 3], [0, 1, 2, 0], name="short")
    vec = HybridEmsVectorEnv(2, cycle=short, soc_step=SOC_STEP)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    first, _ = vec.reset(seed=0)
    for _ in range(3):
        obs, rew, term, _, info = vec.step(np.array([0, 21]))
    assert term.all() and info["_episode_fuel_corrected_g"].all()
    # The next step resets: its actions ignored (even bad ones are checked
    # first), reward 0, the first observation.
    obs, rew, term, _, info = vec.step(np.array([3, 4]))
    assert not term.any() and (rew == 0).all() and not info["_fuel_g"].any()
    assert obs.tobytes() == first.tobytes()
    obs, rew, term, _, info = vec.step(np.array([3, 4]))
    assert info["_fuel_g"].all() and (rew <= 0).all()


def test_bad_actions_raise_and_step_nothing():
    vec = HybridEmsVectorEnv(3, cycle="udds", vehicle=CAR, soc_step=SOC_STEP)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.array([0, 0, 0]))
    first, _ = vec.reset(seed=0)
    for bad, match in (
        (np.array([0, 22, 0]), "sub-environment 1: action 22 is out of range"),
        (np.array([-1, 0, 0]), "sub-environment 0: action -1"),
        (np.array([0, 0]), "one per sub-environment"),
        (np.array([0.0, 1.0, 2.0]), "integers"),
        (np.zeros((3, 2), dtype=np.int64), "shape"),
    ):
        with pytest.raises(ValueError, match=match):
            vec.step(bad)
    # Nothing stepped: the first good step is the first step.
    single = HybridEmsEnv("udds", vehicle=CAR, soc_step=SOC_STEP)
    single.reset(seed=0)
    o, r, *_ = single.step(5)
    obs, rew, *_ = vec.step(np.array([5, 5, 5]))
    assert obs[2].tobytes() == o.tobytes() and rew[2] == r
    box = HybridEmsVectorEnv(2, cycle="udds", action_type="continuous", soc_step=SOC_STEP)
    box.reset(seed=0)
    for bad, match in (
        (np.array([[0.5, 1.5], [0.0, 0.0]]), "sub-environment 0: action"),
        (np.array([[0.5, 0.0], [np.nan, 0.0]]), "sub-environment 1: action"),
        (np.zeros(2), "shape"),
        (np.zeros((2, 3)), "shape"),
    ):
        with pytest.raises(ValueError, match=match):
            box.step(bad)
    with pytest.raises(ValueError, match="num_envs"):
        HybridEmsVectorEnv(0, cycle="udds")
    with pytest.raises(ValueError, match="seed"):
        vec.reset(seed=[1, 2])


def test_make_vec():
    vec = gymnasium.make_vec("emsbench/HybridEms-v0", num_envs=3, vectorization_mode="vector_entry_point",
                             cycle="udds", vehicle=CAR, soc_step=SOC_STEP)
    assert isinstance(vec.unwrapped, HybridEmsVectorEnv)
    obs, _ = vec.reset(seed=0)
    assert vec.observation_space.contains(obs)
    assert vec.action_space.shape == (3,)
    obs, *_ = vec.step(vec.action_space.sample())
    assert vec.single_observation_space.contains(obs[0])


def test_many_episodes_ending_at_once_on_the_pool_settle_their_dp_reference():
    # 96 sub-environments (the thread pool's path) all ending at the same
    # call, the cycle's DP reference not yet solved: it is solved once, off
    # the pool (solving it inside a pool task could pick up another
    # sub-environment's step there, waiting on the same lock), and every
    # sub-environment's end figures equal a single environment's.
    t = np.arange(0, 121, 1.0)
    v = np.interp(t, [0, 30, 90, 120], [0, 15, 15, 0])
    cycle = emsbench.Cycle.from_arrays(t, v, name="plateau")
    n = 96
    vec = HybridEmsVectorEnv(n, cycle=cycle, vehicle=CAR)
    vec.reset(seed=0)
    rng = np.random.default_rng(3)
    acts = rng.integers(0, 22, size=(120, n)).astype(np.int64)
    for a in acts:
        obs, rew, term, _, info = vec.step(a)
    assert term.all() and info["_gap_pct"].all()
    single = HybridEmsEnv(cycle, vehicle=CAR)
    for i in (0, 50, 95):
        single.reset(seed=0)
        for a in acts[:, i]:
            o, r, d, _, inf = single.step(a)
        assert d and rew[i] == r
        assert info["episode_fuel_corrected_g"][i] == inf["episode_fuel_corrected_g"]
        assert info["dp_fuel_corrected_g"][i] == inf["dp_fuel_corrected_g"]
        assert info["gap_pct"][i] == inf["gap_pct"]
