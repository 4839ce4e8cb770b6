"""The execution layer's view of dynamic obstacles: perceive, block, repair, tell the supervisor.

Each tick :meth:`ObstacleWatch.update` takes the obstacles the robot reports
(:attr:`~ballbotnav.runtime.driver.RobotState.obstacles`, never a script),
and at most every ``period_s`` — or at once when the set of perceived
obstacles changes — computes the blocked instances
(:class:`~ballbotnav.planning.blocking.BlockingIndex`). When that set
changes, the tree is repaired (:class:`~ballbotnav.planning.repair.TreeRepairer`)
and handed to :meth:`Supervisor.follow_repaired
<ballbotnav.runtime.supervisor.Supervisor.follow_repaired>`, which leaves a
blocked active policy at once. When every obstacle is gone the base tree
comes back unchanged. Events: ``obstacle`` (the perceived set changed),
``repair`` (nodes blocked, nodes re-planned, milliseconds), and the
supervisor's ``blocked``.

An approach move under way is no library instance, so no repair concerns
it: while obstacles are perceived it is checked against them at every
recompute, and one that would now come too near is given up
(:meth:`Supervisor.follow_repaired
<ballbotnav.runtime.supervisor.Supervisor.follow_repaired>` searches
again: another move, a policy, or balancing).

A perceived obstacle is assumed to keep its velocity and to stay; the
repair is redone as it moves, so a crossing person blocks the part of the
route ahead of them and frees it behind.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ballbotnav.config import setting
from ballbotnav.maps.obstacles import Obstacle, segment_box_distance
from ballbotnav.planning.approach import NEARER_TOL_M, ApproachMove, min_jerk_phase
from ballbotnav.planning.blocking import BlockingIndex
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.planning.repair import TreeRepairer
from ballbotnav.planning.settings import MIN_JERK_PEAK_ACCELERATION
from ballbotnav.runtime.driver import RobotState
from ballbotnav.runtime.supervisor import Event, Status, Supervisor, SupervisorOutput

EVADE_HORIZON_S = 3.0
"""A moving obstacle whose path comes within reach of the balancing robot this soon makes it step aside (s)."""
EVADE_MARGIN_M = 0.1
"""Clearance kept beyond the footprint and the obstacle when stepping aside (m)."""
EVADE_RANGE_M = 1.2
"""Farthest rest node the robot steps aside to (m)."""
EVADE_ACCELERATION_M_S2 = 0.5
"""Peak acceleration of the minimum-jerk step aside (about 3.4° of lean): its duration is sqrt(5.77 d / a)."""
GAP_TOL_M = NEARER_TOL_M
"""A move from closer than the margin may come this much nearer than where it starts (m): as approach moves do."""
MOVE_SAMPLES = 25
"""Fewest instants at which a move is checked against a moving obstacle."""
MOVE_CHECK_S = 0.05
"""A move is checked against a moving obstacle at least this often (s): a walker at 1 m/s goes 5 cm in between."""


def check_samples(duration_s: float) -> int:
    """Instants at which a move of ``duration_s`` is checked: :data:`MOVE_SAMPLES`, more for a long move."""
    return max(MOVE_SAMPLES, math.ceil(max(float(duration_s), 0.0) / MOVE_CHECK_S) + 1)


@dataclasses.dataclass(frozen=True)
class ObstacleConfig:
    """How often the blocked set is recomputed while obstacles are perceived, and how far ahead it looks."""

    period_s: float = setting(
        0.05, unit="s", gt=0.0, le=10.0,
        doc="recompute the blocked instances at most this often (and at once on a new obstacle)",
    )
    standstill_s: float = setting(
        2.0, unit="s", ge=0.0, le=30.0,
        doc="an instance is also blocked if a moving obstacle reaches its swept domain this long after it ends "
        "(the robot may have to balance there)",
    )


def describe(obstacle: Obstacle) -> str:
    """One phrase: kind, size, centre and velocity."""
    x, y = obstacle.center
    size = (
        f"box {2 * obstacle.half_size[0]:g} x {2 * obstacle.half_size[1]:g} m"
        if obstacle.box
        else f"disc r = {obstacle.half_size[0]:g} m"
    )
    vx, vy = obstacle.velocity
    moving = f" moving ({vx:.2g}, {vy:.2g}) m/s" if (vx or vy) else ""
    return f"{size} at ({x:.2f}, {y:.2f}){moving}"


class ObstacleWatch:
    """Keeps a supervisor's tree repaired around the obstacles the robot perceives.

    Parameters
    ----------
    planner
        The planner of the supervisor's library and graph.
    footprint_radius_m
        The robot's footprint radius (m).
    config
        Recompute period.
    """

    def __init__(self, planner: Planner, footprint_radius_m: float, config: ObstacleConfig | None = None) -> None:
        self.planner = planner
        self.config = config or ObstacleConfig()
        self.footprint_radius_m = float(footprint_radius_m)
        self._index: BlockingIndex | None = None  # built when the first obstacle is seen
        self._base: PlanTree | None = None
        self._current: PlanTree | None = None
        self._repaired: PlanTree | None = None  # the last repair's tree (None: no goal node free)
        self._repairer: TreeRepairer | None = None
        self._blocked = np.zeros(len(planner.library), dtype=bool)
        self._any_blocked = False
        self._last_s = -np.inf
        self._perceived = 0
        self._obstacles: tuple[Obstacle, ...] = ()
        self.repair_ms: list[float] = []

    @property
    def index(self) -> BlockingIndex:
        """The blocking index of the planner's library (built on first use)."""
        if self._index is None:
            self._index = BlockingIndex.build(self.planner.library, self.footprint_radius_m)
        return self._index

    def clear_of_obstacles(self, move: ApproachMove, time_s: float | None = None) -> bool:
        """Whether an approach move keeps the footprint clear of every perceived obstacle, from ``time_s`` on.

        The robot is taken where the move's reference puts it at
        :func:`check_samples` instants of what is left of the move, each
        obstacle where its velocity takes it then; after the move, its target
        must stay clear of the obstacle's path for :data:`EVADE_HORIZON_S`.
        """
        if not self._obstacles:
            return True
        start = move.start_s if time_s is None else max(float(time_s), move.start_s)
        end_s = move.start_s + move.duration_s
        when = np.linspace(start, max(end_s, start), check_samples(end_s - start))
        robot = move.positions(when)
        reach = self.footprint_radius_m + EVADE_MARGIN_M
        for obstacle in self._obstacles:
            gap = np.hypot(*(robot - obstacle.center_at(when)).T) - obstacle.radius_m
            # a robot that stopped closer than the margin may still move, as long as it gets no closer
            limit = min(reach, float(gap[0]) - GAP_TOL_M)
            if np.min(gap) < limit or self._gap(obstacle, move.target[None], end_s, EVADE_HORIZON_S)[0] < limit:
                return False
        return True

    def update(
        self, time_s: float, state: RobotState, supervisor: Supervisor
    ) -> tuple[list[Event], SupervisorOutput | None]:
        """Events of this tick, and the supervisor's new answer if it changed (else None).

        First the tree is kept repaired (:meth:`_repair`); then, if the robot
        balances and a moving obstacle is heading for it, it steps aside.
        """
        events, out = self._repair(time_s, state, supervisor)
        evaded = self._evade(time_s, state, supervisor)
        if evaded is None:
            return events, out
        if out is not None:  # both changed the supervisor this tick: report both answers' events
            evaded = dataclasses.replace(evaded, events=out.events + evaded.events)
        return events, evaded

    def _repair(
        self, time_s: float, state: RobotState, supervisor: Supervisor
    ) -> tuple[list[Event], SupervisorOutput | None]:
        """Events of this tick, and the supervisor's new answer if the tree changed (else None)."""
        tree = supervisor.tree
        if tree is not self._current and tree is not self._base:  # a new goal: repair from its tree
            self._base, self._current, self._repairer, self._repaired = tree, tree, None, tree
            self._blocked = np.zeros(tree.nodes, dtype=bool)
            self._any_blocked = False
        assert self._base is not None
        obstacles = state.obstacles
        self._obstacles = obstacles
        if supervisor.approach is not None:  # approach moves go around standing obstacles (a no-op if none changed)
            # the clearance the guard asks of a move: the approach checks its segments against it exactly
            supervisor.approach.avoid(obstacles, self.footprint_radius_m + EVADE_MARGIN_M)
        if supervisor.approach_guard is None:
            supervisor.approach_guard = self.clear_of_obstacles
        events: list[Event] = []
        changed = len(obstacles) != self._perceived
        if changed:
            what = "; ".join(describe(o) for o in obstacles) or "none"
            events.append(Event(time_s, "obstacle", supervisor.node, f"{len(obstacles)} obstacle(s) perceived: {what}"))
            self._perceived = len(obstacles)
        if not obstacles and not self._any_blocked:  # nothing seen, nothing blocked: the common tick costs nothing
            return events, None
        if not changed and time_s - self._last_s < self.config.period_s - 1e-9:
            return events, None
        self._last_s = time_s
        blocked = (
            self.index.blocked(obstacles, time_s, self.config.standstill_s)
            if obstacles else np.zeros(self._base.nodes, dtype=bool)
        )
        reason = f"blocked by an obstacle ({'; '.join(describe(o) for o in obstacles)})"
        if np.array_equal(blocked, self._blocked):
            if obstacles and supervisor.status is Status.APPROACHING:
                # an approach move under way is no library instance: check it against what is perceived now
                return events, supervisor.follow_repaired(self._repaired, time_s, state, reason)
            return events, None
        self._blocked = blocked
        self._any_blocked = bool(blocked.any())
        if not self._any_blocked:
            repaired: PlanTree | None = self._base
            events.append(Event(time_s, "repair", supervisor.node, "no node blocked: the planned tree again"))
        else:
            if self._repairer is None:
                self._repairer = TreeRepairer.build(self.planner, self._base)
            repair = self._repairer.repair(blocked)
            repaired = repair.tree
            self.repair_ms.append(1e3 * repair.seconds)
            reach = "no goal node is free" if repaired is None else (
                f"{int(repaired.reachable.sum())} of {repaired.nodes} nodes reach the goal"
            )
            events.append(Event(
                time_s, "repair", supervisor.node,
                f"{int(blocked.sum())} node(s) blocked, {repair.affected} re-planned in {1e3 * repair.seconds:.2f} ms; "
                f"{reach}",
            ))
        self._current = repaired if repaired is not None else self._base
        self._repaired = repaired
        out = supervisor.follow_repaired(repaired, time_s, state, reason)
        return events, out

    def _evade(self, time_s: float, state: RobotState, supervisor: Supervisor) -> SupervisorOutput | None:
        """Step aside to a nearby rest node if a moving obstacle is heading for the balancing robot."""
        if supervisor.status is not Status.BALANCING or supervisor.approach is None or not self._obstacles:
            return None
        here = np.asarray(state.position[:2], dtype=float)
        reach = self.footprint_radius_m + EVADE_MARGIN_M
        threats = [
            o for o in self._obstacles
            if (o.velocity[0] or o.velocity[1]) and self._gap(o, here[None], time_s, EVADE_HORIZON_S)[0] < reach
        ]
        if not threats:
            return None
        approach = supervisor.approach
        nodes = approach.rest_nodes
        targets = np.asarray(self.planner.library.start_center)[nodes, :2]
        distance = np.hypot(*(targets - here).T)
        near = np.flatnonzero((distance > 1e-6) & (distance <= EVADE_RANGE_M))
        if near.size == 0:
            return None
        duration = np.maximum(np.sqrt(MIN_JERK_PEAK_ACCELERATION * distance[near] / EVADE_ACCELERATION_M_S2), 1.0)
        safe = np.ones(near.size, dtype=bool)
        for obstacle in self._obstacles:  # a handful; all candidate targets at once
            horizon = float(duration.max()) + EVADE_HORIZON_S
            safe &= self._gap(obstacle, targets[near], time_s, horizon) >= reach
            safe &= self._move_gap(obstacle, here, targets[near], duration, time_s) >= reach
        order = np.argsort(duration)
        for k in order[safe[order]]:  # nearest first; a few map checks
            target = targets[near[k]]
            if approach.segment_free(here, target):
                move = approach.move_to(int(nodes[near[k]]), np.stack([here, target]), time_s, [duration[k]])
                return supervisor.evade(move, time_s, state, "; ".join(describe(o) for o in threats))
        return None

    @staticmethod
    def _move_gap(
        obstacle: Obstacle, here: np.ndarray, targets: np.ndarray, duration: np.ndarray, time_s: float
    ) -> np.ndarray:
        """(n,) least distance, less the obstacle's size, between the robot on its minimum-jerk moves and the obstacle.

        Sampled at :func:`check_samples` instants of the longest move; the obstacle is where its velocity takes it then.
        """
        tau = np.linspace(0.0, 1.0, check_samples(float(np.max(duration, initial=0.0))))
        robot = here + min_jerk_phase(tau)[None, :, None] * (targets - here)[:, None, :]  # (n, samples, 2)
        when = time_s + tau[None, :] * duration[:, None]
        centre = obstacle.center_at(when)  # (n, samples, 2)
        return np.min(np.hypot(*np.moveaxis(robot - centre, -1, 0)), axis=1) - obstacle.radius_m

    @staticmethod
    def _gap(obstacle: Obstacle, points: np.ndarray, time_s: float, horizon_s: float) -> np.ndarray:
        """(n,) distance from points to the obstacle's centre path over the horizon, less its size."""
        a, b = obstacle.center_at(np.array([time_s, time_s + horizon_s]))
        count = points.shape[0]
        ends = (np.broadcast_to(a, (count, 2)), np.broadcast_to(b, (count, 2)))
        return segment_box_distance(*ends, points, points) - obstacle.radius_m
