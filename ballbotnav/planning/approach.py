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
  tenth of a degree and left out);
* a move starts only from (near) rest: while the robot is still moving or
  leaning — just let go after a drag — it balances first.

An approach move is not a verified funnel. It is slow, short and collision
checked, and the supervisor hands over to a verified policy as soon as the
state lies in one's switch region.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray
from ballbotnav.maps.obstacles import Obstacle, box_distance, segment_box_distance
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.segments import SAMPLE_CELLS, segment_samples
from ballbotnav.planning.planner import PlanTree
from ballbotnav.planning.settings import ApproachConfig
from ballbotnav.types import FloatArray, PositionState

MIN_JERK_PEAK_SPEED = 1.875
"""Peak speed of a minimum-jerk rest-to-rest move, in units of its mean speed."""

REST_SPEED_TOL_M_S = 1e-9
"""A trim whose centre moves slower than this is a rest trim."""


STAMP_SLACK_M = 0.01
"""A standing obstacle is stamped into the approach map this much beyond the clearance its moves keep (m): the
route field's chains of cell centres then keep the clearance between neighbouring centres too (the chord
between two centres 0.07 m apart sags towards a disc by about a millimetre). The segments themselves are
checked against the obstacles exactly (:meth:`Approach.segments_free`), so this slack is all a route loses."""

NEARER_TOL_M = 1e-3
"""A move that starts nearer than the margin to a standing obstacle may come this much nearer still (m).

Such a robot may leave, as long as it gets no nearer (the guard of approach moves asks the same)."""

KD_SLACK = 1e-9
"""Relative (and absolute, m) slack between the k-d tree's distances and ``numpy.hypot``'s: the tree selects
candidates a little beyond ``max_distance_m`` and the count-th place, the exact distances decide."""

ESCAPE_REACH_CELLS = 3
"""A robot inside an obstacle's stamp looks this many cells beyond the stamp for a free cell to leave to."""




def min_jerk_phase(tau: FloatArray | float) -> FloatArray:
    """Fraction of a minimum-jerk move done at normalised time ``tau`` in [0, 1]: ``10 τ³ - 15 τ⁴ + 6 τ⁵``."""
    tau = np.asarray(tau, dtype=float)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


@dataclasses.dataclass(frozen=True, eq=False)
class ApproachMove:
    """One approach move: rest-to-rest minimum-jerk legs through ``waypoints``.

    Attributes
    ----------
    node : int
        The library node whose start-domain centre is the target.
    waypoints : ndarray (m + 1, 2)
        Positions (m): the start, the corners of the route, the target.
    start_s : float
        Robot time at the move's start (s).
    leg_s : ndarray (m,)
        Duration of each leg (s).
    gain : ndarray (2, 4)
        The tracking gain used about the reference (the rest trim's).
    """

    node: int
    waypoints: FloatArray
    start_s: float
    leg_s: FloatArray
    gain: FloatArray

    @property
    def start(self) -> FloatArray:
        """Where the move starts (m)."""
        return self.waypoints[0]

    @property
    def target(self) -> FloatArray:
        """Where the move ends: the target node's start-domain centre (m)."""
        return self.waypoints[-1]

    @property
    def duration_s(self) -> float:
        """Duration of the whole move (s)."""
        return float(np.sum(self.leg_s))

    def reference(self, time_s: float) -> PositionState:
        """The reference position state ``[x, y, x', y']`` at robot time ``time_s``."""
        elapsed = float(time_s) - self.start_s
        ends = np.cumsum(self.leg_s)
        leg = int(np.clip(np.searchsorted(ends, elapsed, side="right"), 0, len(self.leg_s) - 1))
        begin = ends[leg] - self.leg_s[leg]
        tau = float(np.clip((elapsed - begin) / self.leg_s[leg], 0.0, 1.0))
        phase = min_jerk_phase(tau)
        rate = 30.0 * tau**2 * (1.0 - tau) ** 2 / self.leg_s[leg]
        step = self.waypoints[leg + 1] - self.waypoints[leg]
        return np.concatenate([self.waypoints[leg] + phase * step, rate * step])

    def positions(self, times_s: FloatArray) -> FloatArray:
        """(n, 2) the reference positions at robot times ``times_s`` (n,): :meth:`reference`'s, for many times at once."""
        elapsed = np.asarray(times_s, dtype=float).reshape(-1) - self.start_s
        ends = np.cumsum(self.leg_s)
        leg = np.clip(np.searchsorted(ends, elapsed, side="right"), 0, len(self.leg_s) - 1)
        begin = ends[leg] - self.leg_s[leg]
        tau = np.clip((elapsed - begin) / self.leg_s[leg], 0.0, 1.0)
        step = self.waypoints[leg + 1] - self.waypoints[leg]
        return self.waypoints[leg] + min_jerk_phase(tau)[:, None] * step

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
        self._map = occupancy  # without the standing obstacles of avoid()
        self._avoided: tuple[object, ...] = ()
        self._standing: tuple[Obstacle, ...] = ()  # the standing obstacles of avoid(), and their margin
        self._standing_margin_m = 0.0
        self.config = config if config is not None else ApproachConfig()
        palette = library.policies
        rest = np.array(
            [p.is_trim and float(np.max(np.abs(p.center[0, 2:]))) < REST_SPEED_TOL_M_S for p in palette], dtype=bool
        )
        self._rest_nodes = np.flatnonzero(rest[np.asarray(library.policy)])
        self._cached_tree: PlanTree | None = None  # one tree at a time: surveillance retargets replace it
        self._targets = np.zeros(0, dtype=np.int64)
        self._route_field: RouteField | None = None
        self._kd: Any = None  # a k-d tree of the targets' centres (can_approach), built on first use
        self._gains: dict[int, FloatArray] = {}  # node -> its start gain, the tracking gain of moves to it

    def avoid(self, obstacles: Sequence[Obstacle], margin_m: float) -> None:
        """Plan approach moves around these standing obstacles too; with none, on the map alone again.

        Every obstacle that does not move is stamped into the map grown by
        ``margin_m`` (the footprint and a clearance: the map itself is already
        inflated) and :data:`STAMP_SLACK_M`, so routes go around it, and
        every straight segment a move may take (:meth:`segments_free`) must
        keep ``margin_m`` from its edge, tested exactly: a gap the robot can
        pass with that clearance is not closed by the map's cells. Moving
        ones are not: they stand nowhere, and the caller checks moves
        against their paths. Cheap when nothing changed (the obstacles are
        compared first).

        Parameters
        ----------
        obstacles
            The obstacles perceived now.
        margin_m
            How far from an obstacle's edge a move's path must stay (m).
        """
        standing = tuple(o for o in obstacles if not (o.velocity[0] or o.velocity[1]))
        key = (tuple((o.center, o.half_size, o.box) for o in standing), float(margin_m))
        if key == self._avoided or (not standing and not self._avoided):
            return
        self._avoided = key if standing else ()
        self._standing = standing
        self._standing_margin_m = float(margin_m)
        self._route_field = None
        if not standing:
            self.occupancy = self._map
            return
        centres = self._map.cell_centres()
        grid = np.array(self._map.occupied, dtype=bool)
        stamp = margin_m + STAMP_SLACK_M
        for obstacle in standing:  # a handful, each over the whole grid at once
            center, half = np.asarray(obstacle.center), np.asarray(obstacle.half_size)
            if obstacle.box:
                grid |= box_distance(centres, center - half, center + half) <= stamp
            else:
                grid |= np.hypot(*np.moveaxis(centres - center, -1, 0)) <= half[0] + stamp
        self.occupancy = dataclasses.replace(self._map, occupied=grid)

    def clear_of_standing(self, starts: FloatArray, ends: FloatArray) -> np.ndarray:
        """Whether segments keep the :meth:`avoid` margin from every standing obstacle.

        Exact (the distance from each segment to each disc's centre or box);
        all True when no standing obstacle is avoided. A segment that starts
        nearer than the margin (a robot that stopped there) passes if it
        comes no nearer than its start, less :data:`NEARER_TOL_M`: it leaves.

        Parameters
        ----------
        starts
            (n, 2) or (2,) segment starts (m).
        ends
            (n, 2) segment ends (m).

        Returns
        -------
        ndarray (n,) bool
        """
        ends = np.asarray(ends, dtype=float).reshape(-1, 2)
        starts = np.broadcast_to(np.asarray(starts, dtype=float).reshape(-1, 2), ends.shape)
        clear = np.ones(ends.shape[0], dtype=bool)
        for obstacle in self._standing:
            center, half = np.asarray(obstacle.center), np.asarray(obstacle.half_size)
            lo, hi = (center - half, center + half) if obstacle.box else (center, center)
            size = 0.0 if obstacle.box else float(half[0])
            gap = segment_box_distance(starts, ends, lo, hi) - size
            # from nearer than the margin, a segment may leave but not come nearer: the distance to a convex
            # obstacle along a segment has no maximum inside it, so then its least distance is the start's
            start_gap = segment_box_distance(starts, starts, lo, hi) - size
            clear &= gap >= np.minimum(self._standing_margin_m, start_gap - NEARER_TOL_M)
        return clear

    @property
    def rest_nodes(self) -> np.ndarray:
        """Ids of the library's rest-trim instances (the targets approach moves may end at)."""
        return self._rest_nodes

    def move_to(self, node: int, waypoints: FloatArray, time_s: float, leg_s: FloatArray) -> ApproachMove:
        """A move along ``waypoints`` (m + 1, 2) to ``node`` with the given leg durations (s), tracked with its gain."""
        return ApproachMove(
            node=int(node), waypoints=np.asarray(waypoints, dtype=float).copy(), start_s=float(time_s),
            leg_s=np.asarray(leg_s, dtype=float), gain=self._gain(int(node)),
        )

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
        free = np.flatnonzero(self.segments_free(position, centres[order]))
        if free.size:  # the nearest candidate in a straight line of sight
            index = order[free[0]]
            return self._move_to(int(nodes[index]), np.stack([position, centres[index]]), time_s)
        route = self._routes(tree).route(position)
        if route is None:
            return None
        node, waypoints = route
        return self._move_to(node, waypoints, time_s)

    def can_approach(self, tree: PlanTree, positions: FloatArray) -> np.ndarray:
        """(n,) whether an approach move exists from each position (n, 2): :meth:`move` is not None, batched.

        The candidates are tried rank by rank (nearest first) for the positions still without a target.
        Each position's candidates are :meth:`move`'s (the nearest within ``max_distance_m``, ties to the
        lower node), found through a k-d tree of the targets (:meth:`_nearest_targets`), not a distance to
        every one of them.
        """
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        nodes = self._reaching_rest_nodes(tree)
        found = np.zeros(positions.shape[0], dtype=bool)
        finite = np.all(np.isfinite(positions), axis=1)
        if nodes.size == 0 or not np.any(finite):
            return found
        centres = np.asarray(self.library.origin)[nodes]
        steps = max(2, int(math.ceil(self.config.max_distance_m / (SAMPLE_CELLS * self.occupancy.resolution_m))) + 1)
        fractions = np.linspace(0.0, 1.0, steps)[None, :, None]
        index = np.flatnonzero(finite)
        ranked, ranked_distance = self._nearest_targets(positions[index], min(self.config.candidates, nodes.size))
        pending = np.ones(index.size, dtype=bool)
        for rank in range(ranked.shape[1]):
            rows = np.flatnonzero(pending)
            if rows.size == 0:
                break
            target = ranked[rows, rank]
            near = ranked_distance[rows, rank] <= self.config.max_distance_m
            target = np.where(near, target, 0)  # a placeholder where there is none: never free (near is False)
            start = positions[index[rows]][:, None, :]
            path = start + fractions * (centres[target][:, None, :] - start)
            free = near & np.all(self.occupancy.is_free(path), axis=1)
            free &= self.clear_of_standing(positions[index[rows]], centres[target])
            found[index[rows[free]]] = True
            pending[rows[free]] = False
        if np.any(pending):
            found[index[pending]] = self._routes(tree).connected(positions[index[pending]])
        return found

    def _nearest_targets(self, positions: FloatArray, count: int) -> tuple[IntArray, FloatArray]:
        """Per position, its ``count`` nearest targets (indices into the reaching rest nodes) and their distances.

        Ordered as :meth:`move` orders them: by ``numpy.hypot`` distance,
        ties to the lower index; a slot with no target within
        ``max_distance_m`` has distance inf. The k-d tree only selects a
        superset; the distances are recomputed as :meth:`move` computes them,
        and a row whose tie at the ``count``-th place may reach past the
        query is asked again with twice as many neighbours.
        """
        centres = np.asarray(self.library.origin)[self._targets]
        total = centres.shape[0]
        reach = self.config.max_distance_m
        bound = reach * (1.0 + KD_SLACK) + KD_SLACK
        ranked = np.zeros((positions.shape[0], count), dtype=np.int64)
        distance = np.full((positions.shape[0], count), np.inf)
        rows = np.arange(positions.shape[0])
        asked = min(total, 2 * count)
        while rows.size:
            kd_distance, found = self._kd_tree().query(positions[rows], k=asked, distance_upper_bound=bound)
            kd_distance, found = kd_distance.reshape(rows.size, asked), found.reshape(rows.size, asked)
            present = found < total
            safe = np.where(present, found, 0)
            exact = np.where(
                present, np.hypot(*np.moveaxis(centres[safe] - positions[rows][:, None, :], -1, 0)), np.inf
            )
            exact[exact > reach] = np.inf
            order = np.lexsort((np.where(present, found, total), exact), axis=-1)[:, :count]
            chosen_distance = np.take_along_axis(exact, order, axis=1)
            # the query may have cut a tie (or a rounding twin) of the count-th distance: ask again, wider
            last = chosen_distance[:, -1] if count else np.full(rows.size, np.inf)
            cut = present[:, -1] & np.isfinite(last) & (kd_distance[:, -1] <= last * (1.0 + KD_SLACK) + KD_SLACK)
            done = ~cut | (asked >= total)
            ranked[rows[done]] = np.take_along_axis(safe, order, axis=1)[done]
            distance[rows[done]] = chosen_distance[done]
            rows = rows[~done]
            asked = min(total, 2 * asked)
        return ranked, distance

    def _kd_tree(self) -> Any:
        """A k-d tree of the reaching rest nodes' centres (built once per tree)."""
        if self._kd is None:
            from scipy.spatial import cKDTree

            self._kd = cKDTree(np.asarray(self.library.origin)[self._targets])
        return self._kd

    def segment_free(self, start: FloatArray, end: FloatArray) -> bool:
        """Whether every point of the straight segment is free in the (inflated) map and clear of standing obstacles.

        The map is the one without the obstacles' stamps: the segment is
        tested against the obstacles themselves (:meth:`clear_of_standing`).
        """
        length = float(np.hypot(*(np.asarray(end) - np.asarray(start))))
        steps = max(2, int(math.ceil(length / (SAMPLE_CELLS * self.occupancy.resolution_m))) + 1)
        points = np.linspace(start, end, steps)
        return bool(np.all(self._map.is_free(points))) and bool(self.clear_of_standing(start, end)[0])

    def segments_free(self, start: FloatArray, ends: FloatArray) -> np.ndarray:
        """(n,) :meth:`segment_free` from ``start`` (2,) to each of ``ends`` (n, 2), in one map query.

        Each segment is sampled at exactly the points :meth:`segment_free`
        samples (:func:`segment_samples`), so the answers are the same; and
        each must keep clear of the standing obstacles avoided
        (:meth:`clear_of_standing`).
        """
        ends = np.asarray(ends, dtype=float).reshape(-1, 2)
        if ends.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        points, first = segment_samples(start, ends, SAMPLE_CELLS * self.occupancy.resolution_m)
        return np.logical_and.reduceat(self._map.is_free(points), first) & self.clear_of_standing(start, ends)

    def _gain(self, node: int) -> FloatArray:
        """The start gain of ``node`` (cached: placing the policy to read it costs more than a move)."""
        gain = self._gains.get(node)
        if gain is None:
            gain = np.asarray(self.library.instance(node).gain[0], dtype=float)
            self._gains[node] = gain
        return gain

    def _move_to(self, node: int, waypoints: FloatArray, time_s: float) -> ApproachMove:
        points = np.asarray(waypoints, dtype=float)
        lengths = np.hypot(*np.diff(points, axis=0).T)
        legs = self.config.leg_s(lengths)
        return ApproachMove(node=node, waypoints=points.copy(), start_s=float(time_s), leg_s=legs, gain=self._gain(node))

    def _routes(self, tree: PlanTree) -> RouteField:
        nodes = self._reaching_rest_nodes(tree)
        if self._route_field is None:
            self._route_field = RouteField(self.occupancy, nodes, np.asarray(self.library.origin)[nodes], self)
        return self._route_field

    def _reaching_rest_nodes(self, tree: PlanTree) -> np.ndarray:
        """The rest nodes with a finite cost-to-go in ``tree``; a new tree drops the cached routes too."""
        if tree is not self._cached_tree:
            cost = np.asarray(tree.cost_to_go)[self._rest_nodes]
            self._targets = self._rest_nodes[np.isfinite(cost)]
            self._route_field = None
            self._kd = None
            self._cached_tree = tree
        return self._targets


class RouteField:
    """Shortest routes over the free cells to the nearest reaching rest node, for moves no straight line serves.

    One multi-source Dijkstra (:func:`scipy.sparse.csgraph.dijkstra`) over the
    8-connected free cells of the inflated map, from the cells of the targets'
    centres, gives every free cell its predecessor towards the nearest target
    (by route length). A route is simplified to the corners a straight line of
    sight needs (each leg free in the map, checked like a straight move).
    """

    def __init__(self, occupancy: OccupancyMap, nodes: np.ndarray, centres: FloatArray, approach: Approach) -> None:
        import scipy.sparse
        from scipy.sparse.csgraph import dijkstra

        self.occupancy = occupancy
        self._approach = approach
        rows, cols = occupancy.shape
        free = ~np.asarray(occupancy.occupied)
        ids = np.full(free.shape, -1, dtype=np.int64)
        ids[free] = np.arange(int(free.sum()))
        self._ids = ids
        self._cells = np.argwhere(free)
        heads, tails, weights = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            r0, r1 = max(0, -dr), rows - max(0, dr)
            c0, c1 = max(0, -dc), cols - max(0, dc)
            a = ids[r0:r1, c0:c1]
            b = ids[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
            both = (a >= 0) & (b >= 0)
            heads.append(a[both])
            tails.append(b[both])
            weights.append(np.full(int(both.sum()), np.hypot(dr, dc) * occupancy.resolution_m))
        head, tail, weight = (np.concatenate(x) if x else np.zeros(0) for x in (heads, tails, weights))
        count = self._cells.shape[0]
        graph = scipy.sparse.coo_matrix(
            (np.concatenate([weight, weight]), (np.concatenate([head, tail]), np.concatenate([tail, head]))),
            shape=(count, count),
        ).tocsr()
        cell = occupancy.world_to_cell(np.asarray(centres, dtype=float).reshape(-1, 2))
        inside = occupancy.is_free(np.asarray(centres, dtype=float).reshape(-1, 2))
        source_ids = ids[cell[inside, 0], cell[inside, 1]]
        self._node_of_source = dict(zip(source_ids.tolist(), np.asarray(nodes)[inside].tolist(), strict=True))
        self._centre_of_source = dict(zip(source_ids.tolist(), np.asarray(centres)[inside].tolist(), strict=True))
        if source_ids.size:
            self._distance, self._predecessor, self._source = dijkstra(
                graph, directed=False, indices=np.unique(source_ids), min_only=True, return_predecessors=True
            )
        else:
            self._distance = np.full(count, np.inf)
            self._predecessor = np.full(count, -9999)
            self._source = np.full(count, -9999)

    def _cell_ids(self, positions: FloatArray) -> np.ndarray:
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        cell = self.occupancy.world_to_cell(positions)
        ok = self.occupancy.is_free(positions)
        out = np.full(positions.shape[0], -1, dtype=np.int64)
        out[ok] = self._ids[cell[ok, 0], cell[ok, 1]]
        return out

    def connected(self, positions: FloatArray) -> np.ndarray:
        """(n,) whether each position's free cell has a route to some target."""
        ids = self._cell_ids(positions)
        found = np.zeros(ids.size, dtype=bool)
        ok = ids >= 0
        found[ok] = np.isfinite(self._distance[ids[ok]])
        return found

    def route(self, position: FloatArray) -> tuple[int, FloatArray] | None:
        """``(node, waypoints)`` from ``position`` to the nearest target by route, or None.

        A robot inside a standing obstacle's stamp (it stopped nearer than the
        margin) first leaves it for the nearest free cell with a route that a
        straight segment reaches without coming nearer (:meth:`_escape`).
        """
        position = np.asarray(position, dtype=float).reshape(2)
        (cell,) = self._cell_ids(position)
        points = [position]
        if cell < 0:
            escape = self._escape(position)
            if escape is None:
                return None
            cell = escape
            points.append(self._centres([cell])[0])
        if not np.isfinite(self._distance[cell]):
            return None
        chain = [int(cell)]
        while self._predecessor[chain[-1]] >= 0:
            chain.append(int(self._predecessor[chain[-1]]))
        source = int(self._source[cell])
        res = self.occupancy.resolution_m
        ox, oy = self.occupancy.origin_xy
        centres = np.array([(ox + (c + 0.5) * res, oy + (r + 0.5) * res) for r, c in self._cells[chain]])
        centres[-1] = self._centre_of_source[source]
        at = 0
        while at < len(centres) - 1:  # the farthest cell centre in line of sight, greedily
            ahead = np.arange(at + 1, len(centres))
            seen = np.flatnonzero(self._approach.segments_free(points[-1], centres[ahead]))
            reach = int(ahead[seen[-1]]) if seen.size else at + 1
            points.append(centres[reach])
            at = reach
        return self._node_of_source[source], np.stack(points)

    def _centres(self, cells: np.ndarray) -> FloatArray:
        """(n, 2) centres (m) of the free cells ``cells`` (ids)."""
        row_col = self._cells[np.asarray(cells, dtype=np.int64)]
        return np.asarray(self.occupancy.origin_xy) + (row_col[:, ::-1] + 0.5) * self.occupancy.resolution_m

    def _escape(self, position: FloatArray) -> int | None:
        """The nearest free cell with a route, within the stamp's reach, that a leaving segment reaches (None: none).

        Only for a position free in the map without the stamps: a robot in a
        wall has nowhere to go.
        """
        approach = self._approach
        if not bool(approach._map.is_free(position[None])[0]):
            return None
        res = self.occupancy.resolution_m
        reach = approach._standing_margin_m + STAMP_SLACK_M + ESCAPE_REACH_CELLS * res
        span = int(math.ceil(reach / res))
        row, col = (int(v) for v in self.occupancy.world_to_cell(position[None])[0])
        rows, cols = self._ids.shape
        window = self._ids[max(row - span, 0) : min(row + span + 1, rows), max(col - span, 0) : min(col + span + 1, cols)]
        cells = window[window >= 0]
        cells = cells[np.isfinite(self._distance[cells])]
        if cells.size == 0:
            return None
        centres = self._centres(cells)
        order = np.argsort(np.hypot(*(centres - position).T), kind="stable")
        free = np.flatnonzero(approach.segments_free(position, centres[order]))
        return int(cells[order[free[0]]]) if free.size else None
