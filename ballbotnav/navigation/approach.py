"""Approach moves: from where no policy may be entered, slowly to where one may.

A discrete switch into a policy is verified only from its *switch region*
(:class:`~ballbotnav.policies.policy.SwitchRegion`): the start domain shrunk
towards its centre, with a lean close to the plan's. A robot that is balancing
somewhere else — pushed, dragged, or started off the library's lattice — would
hold its position there forever. An approach move takes it, at walking pace,
to the centre of the nearest rest node that reaches the goal:

* the target is the nearest node, by straight-line distance, among the rest
  trims with a finite cost-to-go whose straight segment from the robot is
  free in the map inflated by the footprint (checked at half-cell steps);
* the reference is a minimum-jerk rest-to-rest path along that segment, its
  duration set by ``speed_m_s`` (the path's mean speed);
* the lean reference is the rest trim's tracking law about the moving
  reference, ``K (r(t) - s)`` (the feed-forward of so slow a path is below a
  tenth of a degree and left out).

An approach move is not a verified funnel. It is slow, short and collision
checked, and the supervisor hands over to a verified policy as soon as the
state lies in one's switch region.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ballbotnav.config import setting
from ballbotnav.navigation.library import Library
from ballbotnav.navigation.occupancy import OccupancyMap
from ballbotnav.navigation.planning import PlanTree
from ballbotnav.types import FloatArray, PositionState

MIN_JERK_PEAK_SPEED = 1.875
"""Peak speed of a minimum-jerk rest-to-rest move, in units of its mean speed."""

REST_SPEED_TOL_M_S = 1e-9
"""A trim whose centre moves slower than this is a rest trim."""


@dataclasses.dataclass(frozen=True)
class ApproachConfig:
    """Approach moves of the supervisor (the ``supervisor.approach`` config section)."""

    enabled: bool = setting(
        True, doc="move slowly to the nearest reaching rest node when no switch region holds the state"
    )
    speed_m_s: float = setting(0.1, unit="m/s", gt=0.0, le=0.5, doc="mean speed of an approach move")
    max_distance_m: float = setting(6.0, unit="m", gt=0.0, doc="farthest target an approach move goes to")
    settle_s: float = setting(3.0, unit="s", ge=0.0, doc="time after the move's end to reach the switch region")
    candidates: int = setting(64, ge=1, le=1024, doc="nearest targets whose straight segments are checked")


@dataclasses.dataclass(frozen=True, eq=False)
class ApproachMove:
    """One approach move: a minimum-jerk path from ``start`` to ``target``.

    Attributes
    ----------
    node : int
        The library node whose start-domain centre is the target.
    start, target : ndarray (2,)
        Positions (m).
    start_s, duration_s : float
        Robot time at the move's start and its duration (s).
    gain : ndarray (2, 4)
        The tracking gain used about the reference (the rest trim's).
    """

    node: int
    start: FloatArray
    target: FloatArray
    start_s: float
    duration_s: float
    gain: FloatArray

    def reference(self, time_s: float) -> PositionState:
        """The reference position state ``[x, y, x', y']`` at robot time ``time_s``."""
        tau = float(np.clip((time_s - self.start_s) / self.duration_s, 0.0, 1.0))
        phase = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        rate = 30.0 * tau**2 * (1.0 - tau) ** 2 / self.duration_s
        step = self.target - self.start
        return np.concatenate([self.start + phase * step, rate * step])

    def lean_reference(self, time_s: float, state: PositionState) -> FloatArray:
        """``K (r(t) - s)``: the lean (roll, pitch) the tracking law asks for."""
        return self.gain @ (self.reference(time_s) - np.asarray(state, dtype=float)[:4])

    def over(self, time_s: float, settle_s: float) -> bool:
        """Whether the move and its settling time have run out."""
        return time_s > self.start_s + self.duration_s + settle_s


class Approach:
    """Chooses approach moves on one map for a library and its current tree.

    Parameters
    ----------
    library
        The library the supervisor runs.
    occupancy
        The map, inflated by the robot's footprint (``occupancy.inflation_radius_m > 0``
        is expected; a raw map is used as it is).
    config
        Speeds and limits.
    """

    def __init__(self, library: Library, occupancy: OccupancyMap, config: ApproachConfig | None = None) -> None:
        self.library = library
        self.occupancy = occupancy
        self.config = config if config is not None else ApproachConfig()
        palette = library.policies
        rest = np.array(
            [p.is_trim and float(np.max(np.abs(p.center[0, 2:]))) < REST_SPEED_TOL_M_S for p in palette], dtype=bool
        )
        self._rest_nodes = np.flatnonzero(rest[np.asarray(library.policy)])
        self._trees: dict[int, np.ndarray] = {}

    def move(self, tree: PlanTree, time_s: float, state: PositionState) -> ApproachMove | None:
        """The approach move from ``state`` for ``tree``, or None if no reaching rest node can be approached."""
        position = np.asarray(state, dtype=float)[:2]
        nodes = self._reaching_rest_nodes(tree)
        if nodes.size == 0 or not np.all(np.isfinite(position)):
            return None
        centres = np.asarray(self.library.origin)[nodes]
        distance = np.hypot(*(centres - position).T)
        near = np.flatnonzero(distance <= self.config.max_distance_m)
        order = near[np.argsort(distance[near], kind="stable")][: self.config.candidates]
        for index in order:
            node = int(nodes[index])
            if self.segment_free(position, centres[index]):
                return self._move_to(node, position, centres[index], time_s)
        return None

    def can_approach(self, tree: PlanTree, positions: FloatArray) -> np.ndarray:
        """(n,) whether an approach move exists from each position (n, 2): :meth:`move` is not None, batched.

        The candidates are tried rank by rank (nearest first) for the positions still without a target.
        """
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        nodes = self._reaching_rest_nodes(tree)
        found = np.zeros(positions.shape[0], dtype=bool)
        finite = np.all(np.isfinite(positions), axis=1)
        if nodes.size == 0 or not np.any(finite):
            return found
        centres = np.asarray(self.library.origin)[nodes]
        steps = max(2, int(math.ceil(self.config.max_distance_m / (0.5 * self.occupancy.resolution_m))) + 1)
        fractions = np.linspace(0.0, 1.0, steps)[None, :, None]
        index = np.flatnonzero(finite)
        distance = np.hypot(centres[None, :, 0] - positions[index, None, 0], centres[None, :, 1] - positions[index, None, 1])
        ranked = np.argsort(distance, axis=1, kind="stable")[:, : min(self.config.candidates, nodes.size)]
        pending = np.ones(index.size, dtype=bool)
        for rank in range(ranked.shape[1]):
            rows = np.flatnonzero(pending)
            if rows.size == 0:
                break
            target = ranked[rows, rank]
            near = distance[rows, target] <= self.config.max_distance_m
            start = positions[index[rows]][:, None, :]
            path = start + fractions * (centres[target][:, None, :] - start)
            free = near & np.all(self.occupancy.is_free(path), axis=1)
            found[index[rows[free]]] = True
            pending[rows[free]] = False
        return found

    def segment_free(self, start: FloatArray, end: FloatArray) -> bool:
        """Whether every point of the straight segment is free in the (inflated) map."""
        length = float(np.hypot(*(np.asarray(end) - np.asarray(start))))
        steps = max(2, int(math.ceil(length / (0.5 * self.occupancy.resolution_m))) + 1)
        points = np.linspace(start, end, steps)
        return bool(np.all(self.occupancy.is_free(points)))

    def _move_to(self, node: int, start: FloatArray, target: FloatArray, time_s: float) -> ApproachMove:
        length = float(np.hypot(*(target - start)))
        duration = max(length / self.config.speed_m_s, 1.0)
        gain = self.library.instance(node).gain[0]
        return ApproachMove(
            node=node, start=start.copy(), target=np.asarray(target, dtype=float).copy(),
            start_s=float(time_s), duration_s=duration, gain=np.asarray(gain, dtype=float),
        )

    def _reaching_rest_nodes(self, tree: PlanTree) -> np.ndarray:
        key = id(tree)
        found = self._trees.get(key)
        if found is None:
            cost = np.asarray(tree.cost_to_go)[self._rest_nodes]
            found = self._rest_nodes[np.isfinite(cost)]
            self._trees = {key: found}  # one tree at a time: surveillance retargets replace it
        return found
