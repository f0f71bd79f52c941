"""emsbench in Python: the hybrid-vehicle model, the DP optimum, the Pontryagin
solution, the causal strategies and the scoring of the Rust benchmark suite,
in-process.

Every function calls the same Rust code as the ``emsbench`` command line, so a
figure from Python is the CLI's figure, bit for bit. Solves release the GIL.
Bad input raises ``ValueError`` (``FileNotFoundError`` for a missing file,
``MemoryError`` for a solve that would not fit) with the CLI's message.

>>> import emsbench
>>> sol = emsbench.dp("udds", "toyota-prius-like")
>>> round(sol.fuel_corrected_g, 1) > 0
True

Units are SI unless a name says otherwise (``_kj``, ``_kmh``, ``_g``).
``emsbench.gym`` holds the Gymnasium environment ``emsbench/HybridEms-v0``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import _emsbench
from ._emsbench import Cycle, Vehicle, __version__

__all__ = [
    "Cycle",
    "Vehicle",
    "Solution",
    "Trajectory",
    "cycles",
    "default_settings",
    "dp",
    "pmp",
    "simulate",
    "export_problem",
    "run",
    "score",
    "__version__",
]


class Trajectory(Mapping[str, np.ndarray]):
    """A run's trajectory: one numpy array per column of the CLI's trajectory
    CSV (``time_s``, ``soc``, ``fuel_gps``, ``battery_w``, ..., the layout's
    controls and machines), one value per sample ``t_k`` (the last sample has
    no step: its step columns are 0), plus ``candidate`` (the applied
    candidate's index in its step's table).

    Columns that are undefined at some samples (``s`` and ``lambda``: a
    strategy without an equivalence factor or co-state, the last sample) are
    ``numpy.ma.MaskedArray`` with those samples masked; no column holds NaN.
    """

    def __init__(self, columns: dict[str, np.ndarray]):
        self._columns: dict[str, np.ndarray] = {}
        for name, values in columns.items():
            if name.endswith("_defined"):
                continue
            defined = columns.get(f"{name}_defined")
            if defined is not None:
                values = np.ma.MaskedArray(values, mask=~defined)
            self._columns[name] = values

    def __getitem__(self, name: str) -> np.ndarray:
        return self._columns[name]

    def __iter__(self):
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    def __repr__(self) -> str:
        n = len(self._columns.get("time_s", ()))
        return f"Trajectory({n} samples: {', '.join(self._columns)})"


@dataclass(frozen=True)
class Solution:
    """A solved or simulated cycle.

    ``metrics`` is the dict of the CLI's ``simulate --json`` (fuel_g,
    fuel_corrected_g, soc_final, battery_loss_kj, ah_throughput,
    engine_starts, ev_share, ...); ``report`` the solver's own JSON (``dp
    --json``, ``pmp --json``), when a solver made it. ``status`` is
    ``optimal`` only when the constraints are met (the DP: ``optimal`` or
    ``infeasible``; the PMP: optimal, inactive, state_constrained,
    target_missed, unreachable, iteration_limit; a simulation: ``ok``).
    """

    method: str
    status: str
    metrics: dict[str, Any]
    trajectory: Trajectory | None
    report: dict[str, Any] | None = None
    path: np.ndarray | None = None
    soc_grid: np.ndarray | None = None
    cost_to_go: np.ndarray | None = field(default=None, repr=False)
    temperature_grid: np.ndarray | None = None
    reason: str | None = None

    @property
    def fuel_g(self) -> float:
        """Fuel including start fuel [g]."""
        return self._figure("fuel_g")

    @property
    def fuel_corrected_g(self) -> float:
        """Fuel corrected for ending below the SoC target [g] (the score)."""
        return self._figure("fuel_corrected_g")

    @property
    def soc_final(self) -> float:
        """SoC at the end."""
        return self._figure("soc_final")

    @property
    def costate(self) -> np.ndarray:
        """The co-state dJ/dSoC [g per unit SoC] per sample (masked where undefined)."""
        return self._column("lambda")

    @property
    def s(self) -> np.ndarray:
        """The co-state as an ECMS equivalence factor per sample (masked where undefined)."""
        return self._column("s")

    @property
    def lower_bound_g(self) -> float | None:
        """The DP's proven lower bound on the optimum [g] (None: not proven, see
        ``report["lower_bound_note"]``; or not a DP)."""
        return (self.report or {}).get("lower_bound_g")

    @property
    def bracket_g(self) -> float | None:
        """The DP's fuel minus its lower bound [g]: the optimum lies in between."""
        return (self.report or {}).get("bracket_g")

    @property
    def bracket_pct(self) -> float | None:
        """:attr:`bracket_g` in % of the lower bound."""
        return (self.report or {}).get("bracket_pct")

    @property
    def refinements(self) -> int:
        """Refinement passes the certified DP ran (0: the uniform grid's path)."""
        return (self.report or {}).get("refinements", 0)

    @property
    def certified(self) -> bool:
        """The bracket is within the tolerance asked for."""
        return bool((self.report or {}).get("certified", False))

    def _column(self, name: str) -> np.ndarray:
        if self.trajectory is None:
            raise ValueError(f"{self.method} has no trajectory ({self.status}: {self.reason})")
        return self.trajectory[name]

    def _figure(self, name: str) -> float:
        if name in self.metrics:
            return self.metrics[name]
        raise ValueError(f"{self.method} has no {name} ({self.status}: {self.reason})")


def _trajectory(d: dict[str, Any]) -> Trajectory | None:
    t = d.get("trajectory")
    return None if t is None else Trajectory(t)


def cycles() -> list[dict[str, Any]]:
    """The built-in cycles and trips: name, duration_s, distance_km,
    estimated_km (the trip-length estimate given to causal strategies),
    max_speed_kmh, mean_speed_kmh, steps (``emsbench cycles --json``)."""
    return _emsbench.cycles()


def default_settings() -> dict[str, Any]:
    """The default strategy settings, as the ``settings`` dict of
    :func:`simulate` takes them (``emsbench settings`` documents every field)."""
    return _emsbench.default_settings()


def dp(
    cycle: Cycle | str,
    vehicle: Vehicle | str | None = None,
    soc_step: float = 0.001,
    *,
    engine_state: bool = True,
    max_memory_gb: float | None = None,
    cost_to_go: bool = False,
    loss_weight: float = 0.0,
    wear_weight: float = 0.0,
    tolerance: float | None = None,
    tolerance_g: float | None = None,
    temp_step: float | None = None,
    temperature_state: bool = True,
    engine_temp_start: float | None = None,
    ambient: float | None = None,
) -> Solution:
    """The global optimum by dynamic programming on the SoC grid
    (``emsbench dp``), certified: beside its path's fuel a proven lower bound
    on the optimum (``Solution.lower_bound_g``, ``bracket_g``, ``bracket_pct``).

    ``cycle``: a :class:`Cycle` or a built-in name; ``vehicle``: a
    :class:`Vehicle`, a library name or None (the built-in car).
    ``soc_step``: the grid spacing (0.001 = 0.1 % SoC). ``engine_state``:
    carry the engine on/off state (start fuel in the recursion).
    ``cost_to_go``: also return ``Solution.cost_to_go``, the array
    ``[stage, engine state, SoC point]`` [g] over ``Solution.soc_grid``
    (``+inf`` where the constraints cannot be met). ``loss_weight`` [g per kJ]
    and ``wear_weight`` [g per Ah] price the battery's loss and charge
    throughput in the objective (0: least fuel, the benchmark's problem).
    ``tolerance`` [%] (with its floor ``tolerance_g`` [g], default 1): refine
    the grid in a band around the path until the bracket is within it
    (``Solution.certified``); ``ValueError`` for a tolerance <= 0 or NaN, and
    ``MemoryError``-like ``RuntimeError`` when memory runs out first.

    On a car with an engine thermal model (``[engine.thermal]``) the engine
    temperature is a DP state, on a grid ``temp_step`` K apart (default 2;
    ``temperature_state=False``: the one-state DP of the warm map, its path
    replayed through the temperature), started at ``engine_temp_start`` K (the
    file's by default) with ``ambient`` K; ``cost_to_go`` is then
    ``[stage, engine state, temperature, SoC point]`` with
    ``Solution.temperature_grid`` [K].

    An infeasible problem is a Solution with status ``infeasible`` and its
    ``reason`` (no exception: it is a finding about the problem).
    """
    d = _emsbench.dp(
        cycle,
        vehicle,
        soc_step,
        engine_state,
        max_memory_gb,
        cost_to_go,
        loss_weight,
        wear_weight,
        tolerance,
        tolerance_g,
        temp_step,
        temperature_state,
        engine_temp_start,
        ambient,
    )
    report = d["report"]
    return Solution(
        method="dp",
        status=report["status"],
        metrics=d.get("metrics", {}),
        trajectory=_trajectory(d),
        report=report,
        path=d["path"],
        soc_grid=d.get("soc_grid"),
        cost_to_go=d.get("cost_to_go"),
        temperature_grid=d.get("temperature_grid"),
        reason=report.get("reason"),
    )


def pmp(
    cycle: Cycle | str,
    vehicle: Vehicle | str | None = None,
    *,
    dynamic_costate: bool = False,
    engine_costate: bool = True,
) -> Solution:
    """The Pontryagin solution found by shooting on the co-state
    (``emsbench pmp``): ``report`` holds s0, λ0, the iterations and the
    status; ``status`` is ``optimal`` only when SoC_N meets the target and no
    SoC limit is ridden."""
    d = _emsbench.pmp(cycle, vehicle, dynamic_costate, engine_costate)
    report = d["report"]
    return Solution(
        method="pmp",
        status=report["status"],
        metrics=d["metrics"],
        trajectory=_trajectory(d),
        report=report,
    )


def simulate(
    cycle: Cycle | str,
    vehicle: Vehicle | str | None = None,
    strategy: str = "rule-cdcs",
    settings: Mapping[str, Any] | str | os.PathLike | None = None,
    *,
    s: float | None = None,
    trip_km: float | None = None,
) -> Solution:
    """A causal strategy over a cycle (``emsbench simulate``): rule-cdcs,
    ecms-blended, ecms-cdcs, ecms-const (give ``s``), aecms, ecms-battery
    (blended ECMS pricing battery loss), or pmp.

    ``settings``: None (the defaults), a dict shaped like
    :func:`default_settings` (sections may be left out), or the path of a
    settings TOML file. ``trip_km`` overrides the trip-length estimate.
    """
    d = _emsbench.simulate(cycle, vehicle, strategy, settings, s, trip_km)
    return Solution(
        method=strategy,
        status="ok",
        metrics=d["metrics"],
        trajectory=_trajectory(d),
    )


def export_problem(
    cycle: Cycle | str,
    vehicle: Vehicle | str | None = None,
    soc_step: float = 0.001,
    path: str | os.PathLike | None = None,
) -> str:
    """The discretised problem as JSON (emsbench.problem.v1, the format of
    ``emsbench export``), for an external solver; also written atomically to
    ``path`` if given."""
    return _emsbench.export_problem(cycle, vehicle, soc_step, path)


def run(
    out: str | os.PathLike,
    vehicles: Sequence[Vehicle | str | os.PathLike] | None = None,
    cycles: Sequence[str] | None = None,
    strategies: Sequence[str] | None = None,
    settings: str | os.PathLike | None = None,
    soc_step: float = 0.001,
    experiments: bool = True,
    trajectories: str = "gz",
) -> list[dict[str, Any]]:
    """The benchmark with its report (``emsbench run``): every vehicle ×
    cycle × strategy scored against the DP, written to ``out`` (report.md,
    summary.csv/json, charts). Returns the summary rows."""
    if isinstance(vehicles, (str, os.PathLike)):
        vehicles = [vehicles]
    if isinstance(cycles, str):
        cycles = [cycles]
    if isinstance(strategies, str):
        strategies = [strategies]
    return _emsbench.run(
        os.fspath(out),
        None if vehicles is None else [_vehicle_spec(v) for v in vehicles],
        None if cycles is None else list(cycles),
        None if strategies is None else list(strategies),
        None if settings is None else os.fspath(settings),
        soc_step,
        experiments,
        trajectories,
    )


def score(
    policy: Callable[[Any], Any] | None = None,
    *,
    controller_cmd: str | None = None,
    strategy: str | None = None,
    s: float | None = None,
    name: str = "python",
    observation: str = "protocol",
    action_type: str = "discrete",
    levels: int = 11,
    step_timeout: float = 10.0,
    seed: int = 0,
    train: Sequence[str] = (),
    generated: int = 3,
    minutes: float = 20.0,
    standard: bool = True,
    soc_init: float | None = None,
    vehicle: Vehicle | str | os.PathLike | None = None,
    soc_step: float = 0.001,
    tolerance: float | None = None,
    tolerance_g: float | None = None,
    max_memory_gb: float | None = None,
    settings: Mapping[str, Any] | str | os.PathLike | None = None,
    out: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """Scores a controller on cycles it has never seen against the certified
    optimum, as ``emsbench score`` does (docs/score-protocol.md): the test
    set drawn from ``seed`` (the standard cycles not in ``train`` unless
    ``standard=False``, and ``generated`` cycles of ``minutes`` each), the DP
    with its proven lower bound and the controller on each, on the same
    model. Returns the score card: the dict of ``score.json``.

    The controller, exactly one of:

    - ``policy``, a Python callable. With ``observation="protocol"`` it gets
      the external protocol's messages as dicts: ``policy.reset(start)`` at
      each cycle's start if it has a ``reset``, then ``policy(step)`` per step
      (the step's observation and its feasible candidates), answered by a
      candidate index or ``{"candidate": i, "s": s}``. With
      ``observation="env"`` it gets the Gymnasium environment's observation
      (float32, shape (7,), :data:`emsbench.gym.OBSERVATIONS`) and answers
      the environment's action (``action_type`` ``"discrete"`` with
      ``levels``, or ``"continuous"``), mapped to a candidate as
      :class:`emsbench.gym.HybridEmsEnv` maps it: an agent trained on the
      environment is scored as it acts there. Its cases run one at a time;
      the card names it ``name``.
    - ``controller_cmd``, an external process speaking the protocol
      (``step_timeout`` seconds per answer).
    - ``strategy``, a registry strategy by name (``s`` for ``ecms-const``).

    A controller that raises, answers what is not a feasible candidate, or
    (a process) crashes or hangs fails that cycle with the reason
    (``cycles[i]["reason"]``); the others are scored.

    ``out``: a folder for ``report.md``, ``score.json`` and the generated
    cycles (``cycles/``); by default a temporary one, removed afterwards.
    """
    import tempfile

    args = dict(
        policy=policy,
        controller_cmd=controller_cmd,
        strategy=strategy,
        s=s,
        name=name,
        observation=observation,
        action_type=action_type,
        levels=levels,
        step_timeout=step_timeout,
        seed=seed,
        train=list(train),
        generated=generated,
        minutes=minutes,
        standard=standard,
        soc_init=soc_init,
        vehicle=vehicle,
        soc_step=soc_step,
        tolerance=tolerance,
        tolerance_g=tolerance_g,
        max_memory_gb=max_memory_gb,
        settings=settings,
    )
    if out is not None:
        return _emsbench.score(os.fspath(out), **args)
    with tempfile.TemporaryDirectory(prefix="emsbench-score-") as d:
        return _emsbench.score(d, **args)


def _vehicle_spec(v: Vehicle | str | os.PathLike) -> str:
    if isinstance(v, Vehicle):
        raise TypeError(
            "run() takes vehicles by library name or file path (it writes a folder per vehicle, named after it)"
        )
    return os.fspath(v)


# `gymnasium.make("emsbench/HybridEms-v0")` works after `import emsbench`.
from . import gym as gym  # noqa: E402
