"""Run the hybrid supervisor against a robot driver (the ``simulate`` and ``run`` stages).

:func:`execute` is the outer loop of docs/method.md §3 and §10: every tick it reads
the robot's state, asks the :class:`~ballbotnav.runtime.supervisor.Supervisor`
for a lean reference and a mode, sends them through the
:class:`~ballbotnav.runtime.driver.Driver` interface (never a concrete
driver) and records the tick. It stops when the task's last goal is reached
(at a goal at rest, after the hold: the goal trim keeps balancing the robot
at the goal until its timer runs out, recorded, and the outcome is
``reached_goal`` whatever but a fall ends the hold early), on a timeout, when the
supervisor has been balancing too long (or at once, if it does not resume),
when the caller asks it to stop, when the robot drops
out of navigation (link lost, watchdog, tilt limit), or when the robot falls:
given the plant's lean limit (``fall_lean_rad``), a measured body lean beyond
it ends the run at once with outcome ``fell``. The result is a frozen
:class:`RunResult`; ticks can also be streamed as they happen to a sink
(``on_tick``), e.g. a run-file writer that flushes as it goes.

A *mission* supplies the trees: :class:`PointToPoint` has one goal;
:class:`~ballbotnav.runtime.surveillance.SurveillanceMission` replans at each
goal change. Every plan made during the run is timed (wall clock) and logged
as a ``replan`` event.

The *arrival* at a goal is the tick the supervisor reports it reached (for a
goal at rest, the first tick with the state at rest in the goal node's goal
domain: see :mod:`~ballbotnav.runtime.supervisor`); :attr:`RunResult.arrival_s`
is the robot time from the first tick to the last goal's arrival, the figure
to compare with a minimum-time move.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import math
import time
from collections.abc import Callable, Iterator
from typing import Literal, Protocol, TypeVar

import numpy as np

from ballbotnav.maps.obstacles import Obstacle, ObstacleLog
from ballbotnav.planning.planner import PlanTree
from ballbotnav.runtime.driver import Driver, DriverMode, RobotState
from ballbotnav.runtime.obstacle_watch import ObstacleWatch
from ballbotnav.runtime.settings import ExecutionConfig
from ballbotnav.runtime.supervisor import (
    NO_NODE,
    Event,
    EventKind,
    Status,
    Supervisor,
    SupervisorOutput,
)
from ballbotnav.types import FloatArray

_T = TypeVar("_T")

Outcome = Literal["reached_goal", "balancing", "stopped", "timeout", "fell"]

OUTCOMES: tuple[str, ...] = ("reached_goal", "balancing", "stopped", "timeout", "fell")

EVENT_COLUMNS = ("time_s", "kind", "node", "reason")
"""Columns of the events table."""


class Mission(Protocol):
    """Where the supervisor's trees come from.

    :meth:`first_tree` is called once before the first tick; :meth:`next_tree`
    each time the current goal is reached, returning the tree of the next goal
    or None when the task is complete.
    """

    def first_tree(self) -> PlanTree:
        """The tree of the first goal."""
        ...

    def next_tree(self) -> PlanTree | None:
        """The tree of the next goal, or None if the task is complete."""
        ...


@dataclasses.dataclass
class PointToPoint:
    """A mission with a single, fixed goal tree (no replanning)."""

    tree: PlanTree

    def first_tree(self) -> PlanTree:
        """The tree."""
        return self.tree

    def next_tree(self) -> PlanTree | None:
        """None: one goal only."""
        return None


@dataclasses.dataclass(frozen=True, eq=False)
class TickRecord:
    """One recorded tick, as streamed to ``on_tick``.

    Attributes
    ----------
    index : int
        Tick number from 0.
    time_s : float
        Robot clock (s).
    state : ndarray (8,)
        Measured full state ``[x, y, x', y', roll, pitch, roll', pitch']``.
    lean_reference : ndarray (2,)
        Lean reference sent ``[roll, pitch]`` (rad); zero while balancing.
    policy : int
        Active node, -1 when none (balancing).
    policy_time_s : float
        The active node's timer ``τ`` (s), NaN when none.
    mode : DriverMode
        The mode the supervisor asked for.
    events : tuple[Event, ...]
        Events of this tick.
    obstacles : tuple[Obstacle, ...]
        The dynamic obstacles the robot perceived at this tick.
    """

    index: int
    time_s: float
    state: FloatArray
    lean_reference: FloatArray
    policy: int
    policy_time_s: float
    mode: DriverMode
    events: tuple[Event, ...]
    obstacles: tuple[Obstacle, ...] = ()


@dataclasses.dataclass(frozen=True, eq=False)
class EventTable:
    """Events of a run as columns.

    Attributes
    ----------
    time_s : ndarray (E,) ; kind : tuple[str, ...] ; node : ndarray (E,) int ; reason : tuple[str, ...]
    """

    time_s: FloatArray
    kind: tuple[str, ...]
    node: np.ndarray
    reason: tuple[str, ...]

    @classmethod
    def from_events(cls, events: list[Event] | tuple[Event, ...]) -> EventTable:
        """Columns of a list of events."""
        time_s = np.array([e.time_s for e in events], dtype=float)
        node = np.array([e.node for e in events], dtype=np.int64)
        time_s.setflags(write=False)
        node.setflags(write=False)
        return cls(time_s, tuple(e.kind for e in events), node, tuple(e.reason for e in events))

    def __len__(self) -> int:
        return int(self.time_s.size)

    def rows(self) -> list[Event]:
        """The events as :class:`~ballbotnav.runtime.supervisor.Event` objects."""
        return [Event(float(t), k, int(n), r) for t, k, n, r in zip(self.time_s, self.kind, self.node, self.reason)]  # type: ignore[arg-type]

    def of_kind(self, kind: str) -> list[Event]:
        """The events of one kind, in order."""
        return [e for e in self.rows() if e.kind == kind]

    def count(self, kind: str) -> int:
        """How many events of one kind."""
        return sum(1 for k in self.kind if k == kind)


@dataclasses.dataclass(frozen=True, eq=False)
class RunResult:
    """What a supervised run recorded.

    Attributes
    ----------
    t : ndarray (T,)
        Robot time of each tick (s).
    state : ndarray (T, 8)
        Measured full state at each tick.
    lean_ref : ndarray (T, 2)
        Lean reference sent at each tick (rad); zero while balancing.
    policy : ndarray (T,) int
        Active node at each tick, -1 while balancing.
    policy_time : ndarray (T,)
        The active node's timer ``τ`` at each tick (s), NaN while balancing.
    events : EventTable
        Every event, with time, kind, node and reason.
    outcome : {"reached_goal", "balancing", "stopped", "timeout", "fell"}
    message : str
        One line on why the run ended.
    goals_reached : int
        Goals reached (1 for a successful point-point run; goals × loops for surveillance).
    replan_time_s : ndarray (R,)
        Robot time of each plan made by the mission (s).
    replan_wall_s : ndarray (R,)
        Wall time each of those plans took (s).
    goal_nodes : ndarray (R,) int
        Goal node of each of those plans.
    arrival_time_s : ndarray (G,)
        Robot time of each goal's arrival (s), one per goal reached (None: none).
    obstacles : ObstacleLog
        The dynamic obstacles perceived, per tick (None: none).
    """

    t: FloatArray
    state: FloatArray
    lean_ref: FloatArray
    policy: np.ndarray
    policy_time: FloatArray
    events: EventTable
    outcome: Outcome
    message: str
    goals_reached: int
    replan_time_s: FloatArray
    replan_wall_s: FloatArray
    goal_nodes: np.ndarray
    arrival_time_s: FloatArray | None = None
    obstacles: ObstacleLog | None = None

    def __post_init__(self) -> None:
        if self.obstacles is None:
            object.__setattr__(self, "obstacles", ObstacleLog.collect(()))
        if self.outcome not in OUTCOMES:
            raise ValueError(f"run outcome must be one of {', '.join(OUTCOMES)}, got {self.outcome!r}")
        count = np.asarray(self.t).size
        for name, shape in (("t", (count,)), ("state", (count, 8)), ("lean_ref", (count, 2)), ("policy", (count,)),
                            ("policy_time", (count,)),
                            ("replan_time_s", None), ("replan_wall_s", None), ("goal_nodes", None),
                            ("arrival_time_s", None)):
            raw = getattr(self, name)
            if raw is None:
                raw = ()
            value = np.array(raw, dtype=np.int64 if name in ("policy", "goal_nodes") else float)
            if shape is not None and value.shape != shape:
                raise ValueError(f"run {name} must have shape {shape}, got {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def success(self) -> bool:
        """The last goal was reached."""
        return self.outcome == "reached_goal"

    @property
    def ticks(self) -> int:
        """Number of recorded ticks T."""
        return int(self.t.size)

    @property
    def duration_s(self) -> float:
        """Robot time from the first to the last tick (s)."""
        return float(self.t[-1] - self.t[0]) if self.ticks else 0.0

    @property
    def arrival_s(self) -> float:
        """Robot time from the first tick to the arrival at the last goal reached (s); NaN if none was."""
        times = self.arrival_time_s
        assert times is not None
        return float(times[-1] - self.t[0]) if times.size and self.ticks else float("nan")

    @property
    def arrival_tick(self) -> int:
        """Index of the tick of the last goal's arrival, -1 if no goal was reached."""
        times = self.arrival_time_s
        assert times is not None
        if not times.size or not self.ticks:
            return -1
        return int(np.searchsorted(self.t, times[-1]))

    def lean_jumps(self) -> FloatArray:
        """(T - 1,) size of the change of the lean reference from each tick to the next (rad)."""
        return np.linalg.norm(np.diff(self.lean_ref, axis=0), axis=1)

    def jumps_at(self, kind: EventKind) -> FloatArray:
        """Lean-reference change (rad) into each tick where an event of ``kind`` happened (first tick excluded)."""
        ticks = np.searchsorted(self.t, np.array([e.time_s for e in self.events.of_kind(kind)]))
        ticks = np.unique(ticks[(ticks > 0) & (ticks < self.ticks)])
        return self.lean_jumps()[ticks - 1]


def _plan_event(time_s: float, tree: PlanTree, wall_s: float, what: str) -> Event:
    goal = ", ".join(f"{v:g}" for v in tree.goal_state)
    return Event(time_s, "replan", tree.goal_node, f"{what} for goal ({goal}) in {1e3 * wall_s:.2f} ms")


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Keep the garbage collector's full passes off the set-up objects while a real-time loop runs.

    A full (generation-2) collection walks every tracked object: with CasADi, a
    library and a tree loaded that is ~75 000 objects and 16-22 ms on an idle
    core, several times that on a loaded one, which a 10 ms loop feeding a
    robot with a 100 ms command watchdog cannot afford. This collects once,
    then :func:`gc.freeze` moves everything alive to a permanent generation
    that later collections skip; :func:`gc.unfreeze` restores it at the end.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def execute(
    driver: Driver,
    supervisor: Supervisor,
    mission: Mission | None = None,
    config: ExecutionConfig | None = None,
    *,
    stop: Callable[[], bool] | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
    fall_lean_rad: float | None = None,
    obstacles: ObstacleWatch | None = None,
) -> RunResult:
    """Run a supervised task on a robot until it ends (see the module docstring).

    Parameters
    ----------
    driver
        The robot (any :class:`~ballbotnav.runtime.driver.Driver`); its
        current state is the start. It is left balancing (or stopped, if the
        caller asked to stop); it is not closed.
    supervisor
        The supervisor; with a mission it is reset to the mission's first tree.
    mission
        Where the trees come from; None: :class:`PointToPoint` on the
        supervisor's tree.
    config
        Timeouts (defaults if None). During the hold after the last goal (the goal trim's remaining
        timer, or the recovery from a push out of it) only ``timeout_s`` applies, and ends the hold with
        the outcome ``"reached_goal"``; a fall during the hold still ends the run with outcome ``"fell"``.
    stop
        Polled once per tick; True ends the run with outcome ``"stopped"`` (during the hold after the
        last goal: ends the hold, the outcome stays ``"reached_goal"``, the robot is left stopped).
    on_tick
        Called with each :class:`TickRecord` as soon as the tick is done.
    fall_lean_rad
        The plant's lean limit (rad): a measured body lean ``hypot(roll, pitch)``
        beyond it (or a non-finite state) is a fall and ends the run with
        outcome ``"fell"``. None: never judged.
    obstacles
        Keeps the tree repaired around the obstacles the robot reports
        (:class:`~ballbotnav.runtime.obstacle_watch.ObstacleWatch`); None:
        obstacles are ignored.

    Returns
    -------
    RunResult
    """
    cfg = config or ExecutionConfig()
    plan = mission if mission is not None else PointToPoint(supervisor.tree)
    run = _Run(driver, supervisor, plan, cfg, _Recorder(on_tick), driver.read_state(), stop, fall_lean_rad, obstacles)
    if mission is not None:
        run.plan_first()
    while run.outcome is None:
        run.tick()
    _leave(driver, run.halt or run.outcome == "stopped")
    return run.record.result(run.outcome, run.message)


@dataclasses.dataclass(frozen=True)
class _Hold:
    """The goal trim's hold after the last goal's arrival: the run's message once it ends."""

    message: str


def _timed_plan(make: Callable[[], _T]) -> tuple[_T, float]:
    """A tree from ``make`` and the wall-clock seconds it took."""
    wall = time.perf_counter()
    tree = make()
    wall = time.perf_counter() - wall
    return tree, wall


class _Run:
    """The loop of one :func:`execute` call: the current state, the mode sent, the hold and the outcome.

    :meth:`tick` handles one tick and waits for the next one unless the run has ended
    (:attr:`outcome` set).
    """

    def __init__(
        self,
        driver: Driver,
        supervisor: Supervisor,
        plan: Mission,
        cfg: ExecutionConfig,
        record: _Recorder,
        state: RobotState,
        stop: Callable[[], bool] | None,
        fall_lean_rad: float | None,
        obstacles: ObstacleWatch | None,
    ) -> None:
        self.driver = driver
        self.supervisor = supervisor
        self.plan = plan
        self.cfg = cfg
        self.record = record
        self.stop = stop
        self.fall_lean_rad = fall_lean_rad
        self.obstacles = obstacles
        self.state = state
        self.t_begin = state.time_s
        self.pending: list[Event] = []
        self.mode: DriverMode | None = None
        self.balancing_since: float | None = None
        self.outcome: Outcome | None = None
        self.message = ""
        self.hold: _Hold | None = None
        self.halt = False

    def plan_first(self) -> None:
        """Plan the mission's first tree (timed, logged as ``planned``) and reset the supervisor to it."""
        tree, wall = _timed_plan(self.plan.first_tree)
        self.record.replans.append((self.t_begin, wall, tree.goal_node))
        self.pending.append(_plan_event(self.t_begin, tree, wall, "planned"))
        self.supervisor.reset(tree)

    def tick(self) -> None:
        """One tick: judge the state, step the supervisor, drive the robot, record; then wait for the next."""
        state, t = self.state, self.state.time_s
        events, self.pending = self.pending, []
        if self._ended_before_step(state, t, events):
            return
        out = self.supervisor.step(t, state)
        events.extend(out.events)
        if self.hold is not None:  # the last goal is reached: the hold, recorded until the supervisor asks for BALANCE
            self._hold_tick(out, t, events)
        else:
            self._navigate_tick(out, t, events)
        if self.outcome is None:
            self.state = self.driver.wait_next_tick()

    def _ended_before_step(self, state: RobotState, t: float, events: list[Event]) -> bool:
        """End the run (and record the tick) if the robot left navigation or fell."""
        if self.record.ticks > 0 and self.mode is DriverMode.NAVIGATE and not state.navigating:
            self._left_navigation(state, t, events)
        elif self.fall_lean_rad is not None and _fallen(state, self.fall_lean_rad):
            self.outcome, self.message = "fell", _fall_message(state, self.fall_lean_rad, t - self.t_begin)
            events.append(Event(t, "fell", self.supervisor.node, self.message))
        else:
            return False
        self.record.tick(state, np.zeros(2), NO_NODE, float("nan"), state.mode, events)
        return True

    def _left_navigation(self, state: RobotState, t: float, events: list[Event]) -> None:
        why = "the link to the robot was lost" if not state.link_ok else (
            f"the robot left navigation (mode {state.mode.value}, "
            f"flags {', '.join(sorted(state.faults)) or 'none'})"
        )
        if self.hold is not None:  # the goal is reached already: the hold ends, the outcome stands
            self.outcome, self.message = "reached_goal", f"{self.hold.message}; the hold ended early: {why}"
        else:
            self.outcome, self.message = "stopped", f"{why} at t = {t - self.t_begin:.2f} s"
            events.append(Event(t, "stopped", self.supervisor.node, self.message))

    def _hold_tick(self, out: SupervisorOutput, t: float, events: list[Event]) -> None:
        """A tick of the hold after the last goal: it ends on a stop, on BALANCE or at the timeout."""
        assert self.hold is not None
        if self.stop is not None and self.stop():
            self.outcome, self.message = "reached_goal", f"{self.hold.message}; stop requested during the hold"
            self.halt = True
        elif out.mode is not DriverMode.NAVIGATE:
            self.outcome, self.message = "reached_goal", self.hold.message
        elif t - self.t_begin >= self.cfg.timeout_s:
            self.outcome, self.message = (
                "reached_goal", f"{self.hold.message}; the hold ended at the {self.cfg.timeout_s:g} s timeout"
            )
        else:
            self.driver.send_lean_reference(out.lean_reference)
        self.record.tick(self.state, np.array(out.lean_reference), out.node, out.policy_time_s, out.mode, events)

    def _navigate_tick(self, out: SupervisorOutput, t: float, events: list[Event]) -> None:
        """A tick before the last goal's arrival: obstacles, goals, the mode, the reference, the end checks."""
        out = self._watch_obstacles(out, t, events)
        out = self._reach_goals(out, t, events)
        if self.outcome is None and out.mode is not self.mode:
            self._switch_mode(out, t, events)
        if self.outcome is None and out.mode is DriverMode.NAVIGATE:
            self.driver.send_lean_reference(out.lean_reference)
        if out.node != NO_NODE:
            self.balancing_since = None
        elif self.balancing_since is None:
            self.balancing_since = t
        if self.outcome is None and self.hold is None:
            self.outcome, self.message = _check_end(
                self.cfg, self.supervisor, out, t - self.t_begin, self.balancing_since, t, self.stop
            )
            if self.outcome is not None:
                kind: EventKind = "timeout" if self.outcome == "timeout" else "stopped"
                events.append(Event(t, kind, out.node, self.message))
        self.record.tick(self.state, np.array(out.lean_reference), out.node, out.policy_time_s, out.mode, events)

    def _watch_obstacles(self, out: SupervisorOutput, t: float, events: list[Event]) -> SupervisorOutput:
        """The supervisor's output after the obstacle watch (a repaired tree's output if it repaired one)."""
        if self.obstacles is None or out.reached_goal:
            return out
        seen, repaired = self.obstacles.update(t, self.state, self.supervisor)
        events.extend(seen)
        if repaired is None:
            return out
        events.extend(repaired.events)
        return repaired

    def _reach_goals(self, out: SupervisorOutput, t: float, events: list[Event]) -> SupervisorOutput:
        """Count each goal reached and retarget to the mission's next tree; after the last one, the hold."""
        while out.reached_goal:
            self.record.goals += 1
            self.record.arrivals.append(t)
            following, wall = _timed_plan(self.plan.next_tree)
            if following is None:
                self.hold = _Hold(f"goal reached at t = {t - self.t_begin:.2f} s ({self.record.goals} goal(s))")
                if out.mode is not DriverMode.NAVIGATE:  # a moving goal, or a goal trim run out: no hold
                    self.outcome, self.message = "reached_goal", self.hold.message
                break
            self.record.replans.append((t, wall, following.goal_node))
            events.append(_plan_event(t, following, wall, "replanned"))
            out = self.supervisor.retarget(following, t, self.state)
            events.extend(out.events)
        return out

    def _switch_mode(self, out: SupervisorOutput, t: float, events: list[Event]) -> None:
        """Ask the robot for the supervisor's new mode; a refusal ends the run."""
        self.mode = out.mode
        if self.driver.set_mode(out.mode):
            return
        refused = f"the robot refused mode {out.mode.value} at t = {t - self.t_begin:.2f} s"
        if self.hold is not None:  # at the goal already: no hold, the goal stays reached
            self.outcome, self.message = "reached_goal", f"{self.hold.message}; {refused}, so no hold"
        else:
            self.outcome, self.message = "stopped", refused
            events.append(Event(t, "stopped", out.node, self.message))


class _Recorder:
    """Collects the ticks of a run, streams them, and makes the :class:`RunResult`."""

    def __init__(self, on_tick: Callable[[TickRecord], None] | None) -> None:
        self.on_tick = on_tick
        self.times: list[float] = []
        self.states: list[FloatArray] = []
        self.leans: list[FloatArray] = []
        self.policies: list[int] = []
        self.taus: list[float] = []
        self.events: list[Event] = []
        self.replans: list[tuple[float, float, int]] = []
        self.arrivals: list[float] = []
        self.obstacles: list[tuple[float, tuple[Obstacle, ...]]] = []
        self.goals = 0

    @property
    def ticks(self) -> int:
        return len(self.times)

    def tick(
        self, state: RobotState, lean: FloatArray, node: int, tau: float, mode: DriverMode, events: list[Event]
    ) -> None:
        record = TickRecord(
            self.ticks, state.time_s, state.full_state, lean, node, tau, mode, tuple(events), state.obstacles
        )
        if state.obstacles:
            self.obstacles.append((record.time_s, state.obstacles))
        self.times.append(record.time_s)
        self.states.append(record.state)
        self.leans.append(lean)
        self.policies.append(node)
        self.taus.append(tau)
        self.events.extend(events)
        if self.on_tick is not None:
            self.on_tick(record)

    def result(self, outcome: Outcome, message: str) -> RunResult:
        replan = np.array(self.replans, dtype=float).reshape(-1, 3)
        return RunResult(
            t=np.array(self.times), state=np.array(self.states).reshape(-1, 8),
            lean_ref=np.array(self.leans).reshape(-1, 2), policy=np.array(self.policies, dtype=np.int64),
            policy_time=np.array(self.taus, dtype=float), events=EventTable.from_events(self.events),
            outcome=outcome, message=message, goals_reached=self.goals, replan_time_s=replan[:, 0],
            replan_wall_s=replan[:, 1], goal_nodes=replan[:, 2].astype(np.int64),
            arrival_time_s=np.array(self.arrivals, dtype=float), obstacles=ObstacleLog.collect(self.obstacles),
        )


def _fallen(state: RobotState, limit_rad: float) -> bool:
    """The measured body lean is beyond the plant's limit (a non-finite state counts as a fall)."""
    shape = np.asarray(state.shape, dtype=float)
    return not bool(np.all(np.isfinite(shape))) or float(np.hypot(shape[0], shape[1])) > limit_rad


def _fall_message(state: RobotState, limit_rad: float, elapsed: float) -> str:
    lean = float(np.hypot(state.shape[0], state.shape[1]))
    shown = f"{math.degrees(lean):.1f}°" if math.isfinite(lean) else "not finite"
    return (
        f"the robot fell at t = {elapsed:.2f} s: body lean {shown}, beyond the plant's limit of "
        f"{math.degrees(limit_rad):.1f}°"
    )


def _check_end(
    cfg: ExecutionConfig,
    supervisor: Supervisor,
    out: SupervisorOutput,
    elapsed: float,
    balancing_since: float | None,
    t: float,
    stop: Callable[[], bool] | None,
) -> tuple[Outcome | None, str]:
    if stop is not None and stop():
        return "stopped", f"stop requested at t = {elapsed:.2f} s"
    if out.status is Status.BALANCING and balancing_since is not None:
        waited = t - balancing_since
        if not supervisor.config.resume_from_balancing:
            return "balancing", f"no policy contains the state at t = {elapsed:.2f} s; the robot balances"
        if cfg.balancing_timeout_s is not None and waited >= cfg.balancing_timeout_s:
            return "balancing", (
                f"no policy contained the state for {waited:.2f} s (t = {elapsed:.2f} s); the robot balances"
            )
    if elapsed >= cfg.timeout_s:
        if out.status is Status.BALANCING:
            return "balancing", f"timeout after {elapsed:.2f} s while balancing"
        return "timeout", f"goal not reached within {cfg.timeout_s:g} s"
    return None, ""


def _leave(driver: Driver, stopped: bool) -> None:
    """Leave the robot balancing (stopped if the run was stopped, or a stop was requested during the hold)."""
    state = driver.read_state()
    if not state.link_ok:
        return
    target = DriverMode.STOP if stopped else DriverMode.BALANCE
    if state.mode is not target and state.mode is not DriverMode.STOP:
        driver.set_mode(target)
