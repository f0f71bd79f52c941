"""A Gymnasium environment of hybrid-vehicle energy management whose every
episode is scored against the DP optimum of the same cycle, vehicle and model.

>>> import gymnasium, emsbench
>>> env = gymnasium.make("emsbench/HybridEms-v0", cycle="udds", vehicle="toyota-prius-like")
>>> obs, info = env.reset(seed=1)

An episode is one drive cycle (``cycle``, or one drawn from ``cycles`` with the
seed's generator) on one vehicle. Each step applies one candidate of the
step's candidate table: the table every emsbench strategy and the DP choose
from, through the same battery step. Episodes run to the cycle's end
(``terminated``); nothing truncates them.

Observation (``Box``, float32, shape (7,), names in ``OBSERVATIONS``):

====================  ===================================================
speed_mps             mean speed of the coming step [m/s], >= 0
accel_mps2            its acceleration [m/s^2]
wheel_power_w         its power demand at the wheels [W] (< 0 braking)
soc                   state of charge now, in [0, 1]
engine_on             1 if the engine ran over the last step, else 0
distance_fraction     distance driven / the cycle's distance, in [0, 1]
dt_s                  the coming step's length [s] (0 at the end)
====================  ===================================================

Actions. Both variants ask for an engine state and a battery power; the step's
feasible candidate (battery current and SoC within limits) of that engine
state nearest in battery power is applied, ties broken by less fuel, then by
the candidate's index; if no candidate of that engine state is feasible (the
engine must run, or cannot), the nearest feasible of either state. The power
is a fraction f of the battery's scale: f*P_dis for f >= 0, f*P_chg for
f < 0, with P_dis, P_chg the highest open-circuit voltage times the
discharge and charge current limits (``power_scale_w``).

- ``HybridEms-v0``: ``Discrete(2*levels)``; action a: engine on for
  a >= levels, f = -1 + 2*(a mod levels)/(levels - 1) (levels=11: f in
  steps of 0.2, 0 included).
- ``HybridEmsContinuous-v0``: ``Box([0, -1], [1, 1])`` float32; engine on
  for action[0] >= 0.5, f = action[1].

Reward: minus the step's fuel including the start fuel [g]; the last step
also subtracts the final-SoC correction (ending below the target is paid at
the vehicle's s_dis), so the episode's return is minus the corrected fuel,
as the benchmark scores a strategy.

``info`` per step: fuel_g, soc, candidate, engine_on, battery_w; at the end
also episode_fuel_g, episode_fuel_corrected_g, soc_final,
dp_fuel_corrected_g (the DP optimum of the cycle, solved once per cycle and
kept), gap_pct and gap_g (the episode's gap to it). If no candidate at all is
feasible (the policy has driven the battery to its window's edge where the
car cannot recover, e.g. empty at standstill), the episode terminates there
with ``info["failed"]`` saying why, and its last reward charges a whole cycle
at the optimum's corrected fuel plus the final-SoC correction at the SoC
reached (``info["penalty_g"]``): ending early never scores better than
finishing at the optimum.

``env.unwrapped.reference()`` returns the DP solution; ``candidates()`` the
step's candidate table (for model-based policies such as ECMS);
``result()`` the finished episode as :func:`emsbench.simulate` returns a run.

:class:`HybridEmsVectorEnv` (``gymnasium.make_vec("emsbench/HybridEms-v0",
num_envs=N, vectorization_mode="vector_entry_point")``) steps N episodes in
one call into Rust, for training throughput; it equals N of these
environments stepped alike, bit for bit.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _emsbench

OBSERVATIONS: tuple[str, ...] = tuple(_emsbench.EnvCore.observation_names())



def _cycle(spec: Any):
    """A cycle as the command line's ``--cycle``: a built-in name or
    composition, or a CSV file's path."""
    from . import Cycle

    text = str(spec)
    if text.endswith(".csv"):
        return Cycle.from_csv(text)
    return Cycle.builtin(text)


def _vehicle(spec: Any):
    """A vehicle as the command line's ``--vehicle``: a library name, or a
    vehicle file's path."""
    from . import Vehicle

    text = str(spec)
    if text.endswith(".toml"):
        return Vehicle.from_toml(text)
    return Vehicle.builtin(text)


class HybridEmsEnv(gymnasium.Env):
    """One drive cycle on one vehicle, scored against the DP optimum.

    Parameters: ``cycle`` (an :class:`emsbench.Cycle` or a built-in name;
    default ``wltc3b``), ``cycles`` (a list to draw each episode's cycle from
    with the reset seed; overrides ``cycle``), ``vehicle`` (an
    :class:`emsbench.Vehicle`, a library name, or None for the built-in car),
    ``action_type`` (``"discrete"`` or ``"continuous"``), ``levels``
    (battery-power levels per engine state of the discrete action),
    ``soc_step`` (the DP reference's grid).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        cycle: Any = "wltc3b",
        vehicle: Any = None,
        cycles: Sequence[Any] | None = None,
        action_type: str = "discrete",
        levels: int = 11,
        soc_step: float = 0.001,
    ):
        from . import Cycle, Vehicle

        if action_type not in ("discrete", "continuous"):
            raise ValueError(f"action_type must be 'discrete' or 'continuous', got {action_type!r}")
        choices = list(cycles) if cycles is not None else [cycle]
        if not choices:
            raise ValueError("cycles is empty: give at least one cycle")
        self._cycles = [c if isinstance(c, Cycle) else _cycle(c) for c in choices]
        if vehicle is None:
            vehicle = Vehicle.builtin()
        self._vehicle = vehicle if isinstance(vehicle, Vehicle) else _vehicle(vehicle)
        self._levels = int(levels)
        self._soc_step = float(soc_step)
        self._cores: dict[int, Any] = {}
        # Every cycle's tables built now: bad input (a car that cannot follow a
        # cycle, a bad level count, a grid too fine) fails at construction,
        # not at some later reset.
        for i in range(len(self._cycles)):
            self._core_for(i)
        self._core = self._cores[0]
        self.action_type = action_type
        # Finite bounds: each observation's range over every cycle the
        # episodes draw from (SoC, engine state and distance fraction in
        # [0, 1]), so check_env has no infinite bound to warn about.
        bounds = [core.observation_bounds() for core in self._cores.values()]
        low = np.min([np.asarray(b[0], dtype=np.float32) for b in bounds], axis=0)
        high = np.max([np.asarray(b[1], dtype=np.float32) for b in bounds], axis=0)
        # A quantity constant over every cycle (no acceleration on a
        # constant-speed cycle) would give an empty range, which Gymnasium
        # warns about: such a range is widened by one unit on each side.
        flat = high <= low
        low = np.where(flat, low - 1.0, low).astype(np.float32)
        high = np.where(flat, high + 1.0, high).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        if action_type == "discrete":
            self.action_space = spaces.Discrete(2 * self._levels)
            self._step = self._core.step_discrete
        else:
            self.action_space = spaces.Box(
                np.array([0.0, -1.0], dtype=np.float32),
                np.array([1.0, 1.0], dtype=np.float32),
                dtype=np.float32,
            )
            self._step = self._box_step

    def _core_for(self, i: int):
        core = self._cores.get(i)
        if core is None:
            core = _emsbench.EnvCore(self._cycles[i], self._vehicle, self._levels, self._soc_step)
            self._cores[i] = core
        return core

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        i = 0 if len(self._cycles) == 1 else int(self.np_random.integers(len(self._cycles)))
        self._core = self._core_for(i)
        if self.action_type == "discrete":
            self._step = self._core.step_discrete
        obs = self._core.reset()
        return obs, {"cycle": self._cycles[i].name, "steps": self._core.steps}

    def step(self, action):
        obs, reward, terminated, info = self._step(action)
        return obs, reward, terminated, False, info

    def _box_step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"a continuous action has shape (2,), got {a.shape}")
        return self._core.step_box(float(a[0]), float(a[1]))

    # Model access for model-based policies and for scoring.

    def candidates(self) -> dict[str, np.ndarray]:
        """The coming step's candidate table: arrays fuel_g (with the start
        fuel from the current engine state), battery_w, chemical_w and
        soc_next (+inf where infeasible), feasible, engine_on; and floats
        speed_mps (the step's mean speed), dt_s, soc, engine_was_on,
        engine_on_for_s."""
        return self._core.candidates()

    def reference(self):
        """The DP optimum of the current cycle (an :class:`emsbench.Solution`)."""
        from . import Solution, Trajectory

        d = self._core.reference()
        return Solution(
            method="dp",
            status=d["status"],
            metrics=d["metrics"],
            trajectory=Trajectory(d["trajectory"]),
            path=d["path"],
        )

    def result(self):
        """The finished episode (an :class:`emsbench.Solution`), or None."""
        from . import Solution, Trajectory

        d = self._core.result()
        if d is None:
            return None
        return Solution(method="env", status="ok", metrics=d["metrics"], trajectory=Trajectory(d["trajectory"]))

    @property
    def power_scale_w(self) -> tuple[float, float]:
        """(P_dis, P_chg): the battery power of action fraction +1 and -1 [W]."""
        return self._core.power_scale_w

    @property
    def vehicle(self):
        """The vehicle (an :class:`emsbench.Vehicle`)."""
        return self._vehicle

    @property
    def cycle(self):
        """The current episode's cycle."""
        return self._core.cycle


class HybridEmsVectorEnv(VectorEnv):
    """``num_envs`` episodes of :class:`HybridEmsEnv` stepped together in
    Rust: one call per step for all of them, numpy arrays in and out
    (observations (N, 7) float32, rewards float64, terminations bool), and
    Gymnasium's next-step autoreset (``metadata["autoreset_mode"]``): a
    sub-environment whose episode terminated at a step is reset at the next
    one, which ignores its action and returns its first observation with
    reward 0. Nothing truncates an episode.

    The parameters are :class:`HybridEmsEnv`'s, and every sub-environment
    behaves as one of those: sub-environment i reset with seed ``seed + i``
    draws its cycles (from ``cycles``) as a single environment reset with
    that seed does, and steps bit for bit as it would. Actions: integers of
    shape (N,) (``discrete``) or floats of shape (N, 2) (``continuous``); an
    action out of range raises ``ValueError`` naming the sub-environment,
    and nothing is stepped.

    ``infos`` holds arrays with Gymnasium's ``_key`` masks: ``fuel_g``,
    ``soc``, ``candidate`` (for the sub-environments that stepped), and at an
    episode's end ``episode_fuel_g``, ``episode_fuel_corrected_g``,
    ``soc_final``, ``dp_fuel_corrected_g``, ``gap_pct`` (the episode's gap
    to the DP optimum of its cycle, solved once per cycle and shared) and
    ``failed`` (no candidate was feasible: the episode ended early, charged
    as :class:`HybridEmsEnv` charges it).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    _STEP_KEYS = ("fuel_g", "soc", "candidate")
    _END_KEYS = ("episode_fuel_g", "episode_fuel_corrected_g", "soc_final", "dp_fuel_corrected_g", "gap_pct", "failed")

    def __init__(
        self,
        num_envs: int = 1,
        cycle: Any = "wltc3b",
        vehicle: Any = None,
        cycles: Sequence[Any] | None = None,
        action_type: str = "discrete",
        levels: int = 11,
        soc_step: float = 0.001,
    ):
        # One single environment builds (and checks) every cycle's core and
        # the spaces; the vector's sub-environments share those cores.
        single = HybridEmsEnv(cycle, vehicle, cycles, action_type, levels, soc_step)
        self._single = single
        self.num_envs = int(num_envs)
        self._cores = [single._core_for(i) for i in range(len(single._cycles))]
        self._core = _emsbench.VecEnvCore(self._cores, self.num_envs, action_type)
        self.action_type = action_type
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(single.observation_space, self.num_envs)
        self.action_space = batch_space(single.action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._pending = np.zeros(self.num_envs, dtype=bool)
        self._many = len(self._cores) > 1

    def _draw(self, i: int) -> int:
        """Sub-environment i's next cycle, as HybridEmsEnv.reset draws it."""
        if not self._many:
            return 0
        if self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(None)
        return int(self._rngs[i].integers(len(self._cores)))

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: give one per sub-environment ({self.num_envs}), got {len(seeds)}")
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i], _ = seeding.np_random(s)
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        index = np.array([self._draw(i) for i in range(self.num_envs)], dtype=np.int64)
        obs = self._core.reset(index)
        self._pending[:] = False
        steps = np.array([self._cores[c].steps for c in index], dtype=np.int64)
        return obs, {"cycle_index": index, "_cycle_index": np.ones(self.num_envs, dtype=bool),
                     "steps": steps, "_steps": np.ones(self.num_envs, dtype=bool)}

    def step(self, actions):
        a = np.asarray(actions)
        if self.action_type == "discrete":
            if not np.issubdtype(a.dtype, np.integer):
                raise ValueError(f"Discrete actions are integers, got an array of {a.dtype}")
            a = a.astype(np.int64, copy=False)
        else:
            a = a.astype(np.float64, copy=False)
        next_cycle = None
        if self._many and self._pending.any():
            next_cycle = np.zeros(self.num_envs, dtype=np.int64)
            for i in np.flatnonzero(self._pending):
                next_cycle[i] = self._draw(int(i))
        obs, rewards, terminated, reset, raw = self._core.step(a, next_cycle)
        self._pending = terminated.copy()
        stepped = ~reset
        ended = raw.pop("ended")
        infos: dict[str, Any] = {}
        for key in self._STEP_KEYS:
            infos[key], infos[f"_{key}"] = raw[key], stepped
        if ended.any():
            for key in self._END_KEYS:
                infos[key], infos[f"_{key}"] = raw[key], ended
        return obs, rewards, terminated, np.zeros(self.num_envs, dtype=bool), infos

    @property
    def vehicle(self):
        """The vehicle (an :class:`emsbench.Vehicle`)."""
        return self._single.vehicle

    def reference(self, cycle_index: int = 0):
        """The DP optimum of cycle ``cycle_index`` (an :class:`emsbench.Solution`)."""
        from . import Solution, Trajectory

        d = self._cores[cycle_index].reference()
        return Solution(method="dp", status=d["status"], metrics=d["metrics"],
                        trajectory=Trajectory(d["trajectory"]), path=d["path"])


def _register() -> None:
    for name, action_type in (("HybridEms-v0", "discrete"), ("HybridEmsContinuous-v0", "continuous")):
        env_id = f"emsbench/{name}"
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="emsbench.gym:HybridEmsEnv",
                vector_entry_point="emsbench.gym:HybridEmsVectorEnv",
                kwargs={"action_type": action_type},
            )


_register()
