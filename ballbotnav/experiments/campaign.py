"""Stage ``campaign``: seeded random pushes during point-point runs on a simulated robot.

The robot is the sim driver's Lagrangian model or, with ``driver="mujoco"``,
the MuJoCo ballbot (:mod:`ballbotnav.drivers.mujoco_driver`); the same seed
draws the same pushes on both.

A campaign first runs the tree once, unpushed, from every start (the *nominal*
runs, which fix how long a run lasts), then makes ``runs`` pushed runs, the
starts taken in turn. Every push is one step-shaped horizontal force on the
body (:class:`~ballbotnav.drivers.settings.ScriptedForce`, no ramp) drawn from a
``numpy`` generator seeded with the campaign's seed, all draws made up front:

* magnitude uniform in ``[0, max_force]`` N, direction uniform in ``[0, 2π)``;
* duration uniform in ``[0.1, 0.3]`` s;
* start uniform in ``[0, T_nominal − duration]`` s, where ``T_nominal`` is the
  nominal run time from that start (robot clock).

With ``kind="drag"`` the forces are drags instead: longer, smooth pulls like
the demo's (duration uniform in :data:`DRAG_DURATION_S`, rising and falling
over :data:`DRAG_RAMP_S`), drawn the same way otherwise — anywhere along the
route, in any direction.

Each pushed run is classified (:class:`PushRun`); the aggregates
(:class:`CampaignReport`) are computed from the rows, so they always agree
with them. The same seed, config and artifacts give the same report.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from ballbotnav.drivers.settings import MAX_FORCE_N, ScriptedForce
from ballbotnav.errors import ConfigError, GoalError
from ballbotnav.library.coverage import StartIndex, StartKinds
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import PlanTree
from ballbotnav.runtime.execution import RunResult
from ballbotnav.stages import execute
from ballbotnav.stages.settings import Config
from ballbotnav.types import FloatArray, ProgressCallback

__all__ = [
    "DEFAULT_MAX_FORCE_N",
    "DRAG_DURATION_S",
    "DRAG_RAMP_S",
    "PUSH_DURATION_S",
    "CampaignReport",
    "PushRun",
    "ReachSummary",
    "default_starts",
    "draw_pushes",
    "run_campaign",
]

ForceKind = Literal["push", "drag"]
"""What a campaign applies: short pushes or longer drags."""

TASK = "campaign"
DEFAULT_MAX_FORCE_N = 40.0
MAX_RUNS = 100_000
"""Most pushed runs of one campaign."""
"""Default upper bound of the push magnitude (N)."""
PUSH_DURATION_S = (0.1, 0.3)
"""Range of the push durations (s)."""
DRAG_DURATION_S = (0.5, 1.0)
"""Range of the drag durations (s), ramps included (the demo's drag lasts 0.8 s)."""
DRAG_RAMP_S = 0.1
"""Rise and fall time of a drag (s)."""
DEFAULT_STARTS = 4
"""How many fallback starts to pick when none of the configured starts is usable."""
_TIME_EPS_S = 1e-9
_REST_SPEED_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class PushRun:
    """One pushed point-point run.

    Attributes
    ----------
    index : int
        Run number from 0.
    start_xy : tuple[float, float]
        Start position, at rest (m).
    push : ScriptedForce
        The push applied.
    outcome : str
        The run's outcome (``reached_goal``, ``balancing``, ``stopped``, ``timeout``).
    fell : bool
        ``hypot(roll, pitch)`` exceeded the model's ``balancing_lean_limit_deg`` at some tick.
    peak_lean_deg : float
        Largest ``hypot(roll, pitch)`` over the run (deg).
    recovery_s : float
        Time from the end of the push, ``t_e = start_s + duration_s``, to the
        first tick at or after ``t_e`` where a policy is active (``policy >= 0``);
        if no policy is active after ``t_e`` but the goal was reached, to the
        last tick (the goal); 0 if the run ended at the goal before ``t_e``.
        NaN if the run never recovered (no policy after ``t_e`` and no goal).
        A push that does not knock the robot out of its funnel has recovery 0
        (to within a tick).
    in_reach : bool
        The push stayed within the policies' verified reach: at some tick in
        ``[t_e, t_e + balancing_timeout_s]`` (to the end of the run if the
        timeout is null) a policy was active or the measured position state lay
        in the start domain of a node that can reach the goal; or the run
        reached the goal before ``t_e``.
    duration_s : float
        Robot time of the run (s).
    """

    index: int
    start_xy: tuple[float, float]
    push: ScriptedForce
    outcome: str
    fell: bool
    peak_lean_deg: float
    recovery_s: float
    in_reach: bool
    duration_s: float

    @property
    def reached_goal(self) -> bool:
        """Whether the run reached the goal."""
        return self.outcome == "reached_goal"

    @property
    def recovered(self) -> bool:
        """Reached the goal without falling."""
        return self.reached_goal and not self.fell

    @property
    def peak_force_n(self) -> float:
        """Magnitude of the push force at full strength (N)."""
        return float(np.hypot(*self.push.force_xy))

    @property
    def impulse_ns(self) -> float:
        """Magnitude of the push's impulse (N·s)."""
        return float(np.hypot(*self.push.impulse_ns))

    def row(self) -> dict[str, Any]:
        """The run as plain values, for JSON."""
        return {
            "index": self.index,
            "kind": self.push.kind,
            "start": list(self.start_xy),
            "push_start_s": self.push.start_s,
            "push_duration_s": self.push.duration_s,
            "force_xy_n": list(self.push.force_xy),
            "peak_force_n": self.peak_force_n,
            "impulse_ns": self.impulse_ns,
            "outcome": self.outcome,
            "fell": self.fell,
            "peak_lean_deg": self.peak_lean_deg,
            "recovery_s": None if math.isnan(self.recovery_s) else self.recovery_s,
            "in_reach": self.in_reach,
            "duration_s": self.duration_s,
        }


@dataclasses.dataclass(frozen=True)
class ReachSummary:
    """Success and falls of a subset of the runs."""

    runs: int
    successes: int
    falls: int

    @property
    def success_rate(self) -> float:
        """Fraction of the runs that reached the goal (NaN for no runs)."""
        return self.successes / self.runs if self.runs else float("nan")

    @classmethod
    def of(cls, rows: Sequence[PushRun]) -> ReachSummary:
        """The summary of some rows."""
        return cls(len(rows), sum(r.reached_goal for r in rows), sum(r.fell for r in rows))

    def plain(self) -> dict[str, Any]:
        """Plain values, for JSON."""
        return {"runs": self.runs, "successes": self.successes, "falls": self.falls,
                "success_rate": None if self.runs == 0 else self.success_rate}


@dataclasses.dataclass(frozen=True)
class CampaignReport:
    """A push-recovery campaign: the settings, the nominal runs and one row per pushed run.

    Attributes
    ----------
    seed : int
    max_force_n : float
    starts : tuple[tuple[float, float], ...]
        The starts used, at rest (m).
    nominal_s : tuple[float, ...]
        Duration of the unpushed run from each start (s).
    nominal_outcomes : tuple[str, ...]
        Outcome of the unpushed run from each start.
    lean_limit_deg : float
        The fall threshold (the model's ``balancing_lean_limit_deg``).
    rows : tuple[PushRun, ...]
        The pushed runs in order.
    kind : {"push", "drag"}
        What the forces were.
    driver : {"sim", "mujoco"}
        The simulated robot the runs were made on.
    """

    seed: int
    max_force_n: float
    starts: tuple[tuple[float, float], ...]
    nominal_s: tuple[float, ...]
    nominal_outcomes: tuple[str, ...]
    lean_limit_deg: float
    rows: tuple[PushRun, ...]
    kind: ForceKind = "push"
    driver: execute.SimulatorName = "sim"

    @property
    def overall(self) -> ReachSummary:
        """Success and falls over all runs."""
        return ReachSummary.of(self.rows)

    @property
    def within_reach(self) -> ReachSummary:
        """Success and falls over the runs whose push stayed within the verified reach."""
        return ReachSummary.of([r for r in self.rows if r.in_reach])

    @property
    def beyond_reach(self) -> ReachSummary:
        """Success and falls over the other runs."""
        return ReachSummary.of([r for r in self.rows if not r.in_reach])

    @property
    def recovery_s(self) -> FloatArray:
        """(n,) recovery times of the runs that recovered (s), in run order."""
        return np.array([r.recovery_s for r in self.rows if r.recovered and not math.isnan(r.recovery_s)])

    def largest_recovered(self) -> tuple[float, float]:
        """Largest impulse (N·s) and largest peak force (N) among recovered runs (0, 0 if none)."""
        recovered = [r for r in self.rows if r.recovered]
        return (max((r.impulse_ns for r in recovered), default=0.0),
                max((r.peak_force_n for r in recovered), default=0.0))

    def summary(self) -> dict[str, Any]:
        """Aggregates and rows as plain values, for JSON."""
        recovery = self.recovery_s
        impulse, force = self.largest_recovered()
        return {
            "seed": self.seed,
            "kind": self.kind,
            "driver": self.driver,
            "max_force_n": self.max_force_n,
            "starts": [list(s) for s in self.starts],
            "nominal_s": list(self.nominal_s),
            "nominal_outcomes": list(self.nominal_outcomes),
            "lean_limit_deg": self.lean_limit_deg,
            "overall": self.overall.plain(),
            "within_reach": self.within_reach.plain(),
            "beyond_reach": self.beyond_reach.plain(),
            "recovery_s_median": float(np.median(recovery)) if recovery.size else None,
            "recovery_s_max": float(recovery.max()) if recovery.size else None,
            "largest_recovered_impulse_ns": impulse,
            "largest_recovered_force_n": force,
            "rows": [r.row() for r in self.rows],
        }


def draw_pushes(
    rng: np.random.Generator,
    runs: int,
    max_force_n: float,
    nominal_s: FloatArray,
    start_of_run: np.ndarray,
    kind: ForceKind = "push",
) -> tuple[ScriptedForce, ...]:
    """``runs`` random pushes or drags (see the module docstring), vectorised draws from ``rng``.

    Parameters
    ----------
    rng
        The generator; its state advances by four batches of ``runs`` draws.
    runs
        Number of pushes.
    max_force_n
        Upper bound of the magnitude (N).
    nominal_s
        (S,) nominal run duration of each start (s).
    start_of_run
        (runs,) start index of each run.
    kind
        ``"push"`` (a step of 0.1–0.3 s) or ``"drag"`` (a ramped pull of 0.5–1 s).
    """
    magnitude = rng.uniform(0.0, max_force_n, runs)
    angle = rng.uniform(0.0, 2.0 * math.pi, runs)
    duration = rng.uniform(*(DRAG_DURATION_S if kind == "drag" else PUSH_DURATION_S), runs)
    ramp = DRAG_RAMP_S if kind == "drag" else 0.0
    fraction = rng.uniform(0.0, 1.0, runs)
    window = np.maximum(np.asarray(nominal_s, dtype=float)[start_of_run] - duration, 0.0)
    start = fraction * window
    fx, fy = magnitude * np.cos(angle), magnitude * np.sin(angle)
    return tuple(
        ScriptedForce(kind=kind, start_s=float(s), duration_s=float(d), force_xy=(float(x), float(y)), ramp_s=ramp)
        for s, d, x, y in zip(start, duration, fx, fy, strict=True)
    )


def _reach_index(library: Library, tree: PlanTree) -> StartIndex:
    """The start domains of the nodes that can reach the goal."""
    reach = np.flatnonzero(tree.reachable)
    return StartIndex.build(StartKinds.from_templates(library.templates), library.template[reach],
                            library.lattice[reach], library.grid_spacing_m)


def default_starts(config: Config, library: Library, tree: PlanTree, index: StartIndex | None = None) -> FloatArray:
    """(S, 4) the configured demo starts that lie, at rest, in a start domain that reaches the goal.

    If none does, the start-domain centres at rest of up to four such nodes
    farthest (by cost-to-go) from the goal, at distinct positions.

    Raises
    ------
    GoalError
        If no node with a start domain at rest can reach the goal.
    """
    index = index if index is not None else _reach_index(library, tree)
    starts = np.array([[*p.xy, 0.0, 0.0] for p in config.demo.starts], dtype=float)
    usable = starts[index.covered(starts)]
    if usable.size:
        return usable
    centre = library.start_center
    at_rest = tree.reachable & (np.hypot(centre[:, 2], centre[:, 3]) <= _REST_SPEED_TOL)
    at_rest &= tree.cost_to_go > 0.0
    nodes = np.flatnonzero(at_rest)
    if nodes.size == 0:
        raise GoalError("no start at rest can reach the tree's goal: give --start X,Y")
    nodes = nodes[np.argsort(-tree.cost_to_go[nodes], kind="stable")]
    _, first = np.unique(np.round(centre[nodes, :2], 9), axis=0, return_index=True)
    chosen = nodes[np.sort(first)][:DEFAULT_STARTS]
    out = centre[chosen].copy()
    out[:, 2:] = 0.0
    return out


def _check(runs: int, max_force_n: float, starts: FloatArray, occupancy: OccupancyMap) -> None:
    if not 1 <= runs <= MAX_RUNS:
        raise ConfigError(f"--runs {runs}: need between 1 and {MAX_RUNS} runs")
    if not (math.isfinite(max_force_n) and 0.0 <= max_force_n <= MAX_FORCE_N):
        raise ConfigError(f"--max-force {max_force_n:g}: must be a finite number in [0, {MAX_FORCE_N:g}] N")
    for start in starts:
        if not bool(np.all(occupancy.is_free(start[:2]))):
            raise GoalError(f"--start {start[0]:g},{start[1]:g}: not in free space on the map")


def _classify(config: Config, result: RunResult, push: ScriptedForce, index: StartIndex) -> tuple[bool, float, float,
                                                                                                    bool]:
    """(fell, peak lean (deg), recovery (s), in reach) of one pushed run; see :class:`PushRun`."""
    state = np.asarray(result.state, dtype=float).reshape(-1, 8)
    t = np.asarray(result.t, dtype=float)
    policy = np.asarray(result.policy)
    lean = np.degrees(np.hypot(state[:, 4], state[:, 5])) if t.size else np.zeros(1)
    peak = float(lean.max())
    fell = peak > config.model.balancing_lean_limit_deg
    reached = result.outcome == "reached_goal"
    end = push.start_s + push.duration_s
    after = t >= end - _TIME_EPS_S
    if not after.any():
        return fell, peak, 0.0 if reached else float("nan"), reached
    active = after & (policy >= 0)
    if active.any():
        recovery = max(float(t[np.argmax(active)]) - end, 0.0)
    else:
        recovery = max(float(t[-1]) - end, 0.0) if reached else float("nan")
    timeout = config.execution.balancing_timeout_s
    window = after & (t <= end + (math.inf if timeout is None else timeout) + _TIME_EPS_S)
    in_reach = bool(np.any(policy[window] >= 0)) or bool(np.any(index.covered(state[window, :4])))
    return fell, peak, recovery, in_reach


def _run(config: Config, library: Library, tree: PlanTree, start: FloatArray,
         forces: Sequence[ScriptedForce], occupancy: OccupancyMap, driver_name: execute.SimulatorName) -> RunResult:
    driver = execute.simulated_driver(config, driver_name, start, forces)
    with driver:
        return execute.supervise(config, library, tree, driver, occupancy=occupancy)


def run_campaign(
    config: Config,
    library: Library,
    tree: PlanTree,
    occupancy: OccupancyMap,
    runs: int,
    seed: int,
    starts: FloatArray | None = None,
    max_force: float = DEFAULT_MAX_FORCE_N,
    progress: ProgressCallback | None = None,
    kind: ForceKind = "push",
    driver: execute.SimulatorName = "sim",
) -> CampaignReport:
    """A push-recovery campaign: ``runs`` seeded random pushes during point-point runs.

    Parameters
    ----------
    config
        Settings; the driver runs as fast as possible whatever ``sim.real_time`` says.
    library, tree, occupancy
        The library, a plan tree over it and the map it was instantiated on.
    runs
        Number of pushed runs (>= 1); the starts are used in turn.
    seed
        Seed of the push generator.
    starts
        (S, 2) or (S, 4) start positions (velocity ignored: the robot starts at
        rest); None for :func:`default_starts`.
    max_force
        Upper bound of the push magnitude (N).
    progress
        Called with ``("campaign", done, total)`` after each run (nominal runs included).
    kind
        ``"push"`` or ``"drag"`` (see :func:`draw_pushes`).
    driver
        The simulated robot: ``"sim"`` (the Lagrangian model) or ``"mujoco"``
        (MuJoCo, the ``mujoco`` config section); the same pushes either way.

    Returns
    -------
    CampaignReport

    Raises
    ------
    ConfigError
        If ``runs`` < 1 or ``max_force`` is negative or not finite.
    GoalError
        If a start is not in free space, or no default start can reach the goal.
    """
    report = progress or (lambda task, done, total: None)
    config = dataclasses.replace(config, sim=dataclasses.replace(config.sim, real_time=False))
    index = _reach_index(library, tree)
    if starts is None:
        chosen = default_starts(config, library, tree, index)
    else:
        given = np.asarray(starts, dtype=float).reshape(len(starts), -1)
        chosen = np.zeros((given.shape[0], 4))
        chosen[:, :2] = given[:, :2]
    if chosen.shape[0] == 0:
        raise ConfigError("no starts given")
    _check(int(runs), float(max_force), chosen, occupancy)
    total = chosen.shape[0] + runs
    nominal: list[RunResult] = []
    for s, start in enumerate(chosen):
        nominal.append(_run(config, library, tree, start, (), occupancy, driver))
        report(TASK, s + 1, total)
    nominal_s = np.array([r.duration_s for r in nominal])
    start_of_run = np.arange(runs) % chosen.shape[0]
    pushes = draw_pushes(np.random.default_rng(seed), runs, float(max_force), nominal_s, start_of_run, kind)
    rows: list[PushRun] = []
    for i, (s, push) in enumerate(zip(start_of_run, pushes, strict=True)):
        result = _run(config, library, tree, chosen[s], (push,), occupancy, driver)
        fell, peak, recovery, in_reach = _classify(config, result, push, index)
        rows.append(PushRun(
            index=i, start_xy=(float(chosen[s, 0]), float(chosen[s, 1])), push=push, outcome=result.outcome,
            fell=fell, peak_lean_deg=peak, recovery_s=recovery, in_reach=in_reach, duration_s=result.duration_s,
        ))
        report(TASK, chosen.shape[0] + i + 1, total)
    return CampaignReport(
        seed=int(seed), max_force_n=float(max_force), kind=kind,
        starts=tuple((float(x), float(y)) for x, y in chosen[:, :2]),
        nominal_s=tuple(float(v) for v in nominal_s), nominal_outcomes=tuple(r.outcome for r in nominal),
        lean_limit_deg=float(config.model.balancing_lean_limit_deg), rows=tuple(rows), driver=driver,
    )
