"""Planning in the space of motion policies (docs/method.md §9, the ``plan`` stage).

A navigation task is a motion between trim policies. The **goal set** is
every trim instance whose goal domain contains the goal state; the **goal
node** is the one of them whose goal-domain centre is nearest to it
(Euclidean distance in the 4D position state ``[x, y, x', y']``), the tree's
representative. :meth:`Planner.tree` runs one multi-source Dijkstra from the
whole goal set over the *reversed* edges of the (gracefully) prepares graph
(``scipy.sparse.csgraph.dijkstra``; on an explicit graph over its distinct
successor sets, :mod:`~ballbotnav.planning.row_groups`), which gives the
single-goal optimal tree: every node stores its next node and its
cost-to-go, so the supervisor never replans when a push moves the robot to
another policy's domain. :meth:`Planner.path` finds one path from a start
state by A*, for large maps where only one start matters.

Costs
-----
The weight of an edge ``i → j`` is the cost of executing its from-node ``i``:
its duration (criterion ``"time"``, the default) or its XY path length
(``"distance"``). So ``cost_to_go[k]`` is the cost of running ``k`` and every
node after it up to the *start* of the goal node (0 at the goal node), and an
A* path's cost is the same sum along the path.

A* heuristics
-------------
See :mod:`~ballbotnav.planning.astar`: ``"abstraction"`` (default)
is the exact cost-to-go of the graph contracted onto its nodes' start states,
``"euclidean"`` the XY distance over the largest displacement per unit cost.
Both are consistent, so A* returns a path of the same cost as the tree.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from functools import cached_property
from types import MappingProxyType

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike
from scipy.sparse.csgraph import dijkstra

from ballbotnav.errors import GoalError
from ballbotnav.graph.policy_graph import JunctionGraph, PolicyGraph
from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.segments import segments_free
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.astar import (
    AStarWorkspace,
    Heuristic,
    TrimStateAbstraction,
    astar,
    euclidean_heuristic,
    heuristic_speed,
)
from ballbotnav.planning.goal_lookup import GoalLookup, goal_centers
from ballbotnav.planning.junction_tree import StateTree
from ballbotnav.planning.lattice_heuristic import TemplateAbstraction
from ballbotnav.planning.row_groups import RowGroupTree
from ballbotnav.planning.settings import ApproachConfig, Criterion, PlanConfig
from ballbotnav.planning.start_lookup import StartLookup
from ballbotnav.safe_yaml import short_repr
from ballbotnav.types import FloatArray, PositionState

GRAPH_CRITERION: Mapping[str, str] = MappingProxyType({"time": "duration", "distance": "distance"})
"""The graph's edge-weight name of each planning criterion."""

GOAL_SCAN_CHUNK = 1 << 20
"""Trims tested at once by the goal scan behind a failed look-up (bounds its (n, 4, 4) shapes: 128 MB)."""

GOAL_VELOCITY_TOL_M_S = 0.02
"""A goal is reached by the trims whose goal-domain centre moves at the goal's velocity within this (m/s): a goal
at rest by rest trims only, as the supervisor's arrival at rest asks (its ``ARRIVAL_SPEED_M_S``). A large moving
trim's goal domain can hold a rest state too, but ending it leaves the robot moving, up to half a metre on."""

GOAL_TOLERANCE_M = 0.25
"""Default of how far from the goal position a goal node's goal-domain centre may lie (m), as Nav2's
``xy_goal_tolerance``; the ``plan.goal_tolerance_m`` setting."""

APPROACH_LEG_M = 0.75
"""Default of the longest approach leg between a rest node and a start (or goal at rest) that no verified domain
holds (m), the ``plan.approach_leg_m`` setting: past the diagonal (0.71 m) of the coarsest grid, so that a library
of one 0.5 m grid has a lattice neighbour in reach."""

FINAL_LEG_SLACK_M = 0.25
"""A goal reached by a final approach move has as goal set the rest nodes whose leg is at most this much longer than
the shortest (m; half the coarsest lattice step). Trees do not price the leg, and a long one creeps: 0.7 m takes 20 s
where 0.2 m takes 11 s, so a start inside a far goal node's domain would creep from there."""

FOOTPRINT_TOL_M = 1e-9
"""A goal whose footprint touches an obstacle by less than this (m) is still clear."""


def _owned(value: ArrayLike, dtype: type) -> np.ndarray:
    """``value`` as a 1-D array of ``dtype`` that no one else writes: a copy, unless it already is a read-only one.

    A tree's arrays are as large as the library (0.5 GB on a building);
    :meth:`Planner.tree_to_nodes` hands over read-only arrays, others get copied.
    """
    if isinstance(value, np.ndarray) and value.ndim == 1 and value.dtype == dtype and not value.flags.writeable:
        return value
    return np.array(value, dtype=dtype).reshape(-1)


def _format(state: FloatArray) -> str:
    shown = ", ".join(f"{v:g}" for v in state[:_SHOWN_ENTRIES])
    return f"({shown}{', ...' if len(state) > _SHOWN_ENTRIES else ''})"


_SHOWN_ENTRIES = 8
"""Entries of a state shown in a message (a malformed one may be long)."""


def as_goal_state(goal: ArrayLike, what: str = "goal") -> PositionState:
    """A goal or start given as ``[x, y]`` (at rest) or ``[x, y, x', y']``, as a (4,) state.

    Raises
    ------
    GoalError
        If it has another length or a non-finite entry.
    """
    try:
        values = np.asarray(goal, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise GoalError(f"{what} {short_repr(goal)} is not a list of numbers") from exc
    if values.size not in (2, 4):
        raise GoalError(f"{what} {_format(values)} must be [x, y] or [x, y, x', y'], got {values.size} numbers")
    if not np.all(np.isfinite(values)):
        raise GoalError(f"{what} {_format(values)} has a non-finite entry")
    return np.concatenate([values, np.zeros(4 - values.size)]) if values.size == 2 else values


def footprint_clear(occupancy: OccupancyMap, xy: ArrayLike, radius_m: float) -> bool:
    """Whether a disc of ``radius_m`` at ``xy`` overlaps no obstacle cell and stays inside the map.

    Cells outside the grid count as obstacles, as in the inflated map. Only
    the cells under the disc are examined.
    """
    r = float(radius_m) - FOOTPRINT_TOL_M
    return obstacle_distance(occupancy, xy, r) >= r


def obstacle_distance(occupancy: OccupancyMap, xy: ArrayLike, within_m: float) -> float:
    """Distance (m) from ``xy`` to the nearest obstacle cell or the map's edge, if it is below ``within_m``; else inf.

    Only the cells within ``within_m`` of the point are examined.
    """
    x, y = (float(v) for v in np.asarray(xy, dtype=float).reshape(2))
    x0, x1, y0, y1 = occupancy.extent
    edge = min(x - x0, x1 - x, y - y0, y1 - y)
    r = float(within_m)
    nearest = edge if edge < r else math.inf
    res = occupancy.resolution_m
    ox, oy = occupancy.origin_xy
    rows, cols = occupancy.shape
    c_lo, c_hi = max(math.floor((x - r - ox) / res), 0), min(math.floor((x + r - ox) / res), cols - 1)
    r_lo, r_hi = max(math.floor((y - r - oy) / res), 0), min(math.floor((y + r - oy) / res), rows - 1)
    window = occupancy.occupied[r_lo : r_hi + 1, c_lo : c_hi + 1]
    if not np.any(window):
        return nearest
    cx = ox + res * np.arange(c_lo, c_hi + 1)
    cy = oy + res * np.arange(r_lo, r_hi + 1)
    dx = np.maximum(np.maximum(cx - x, x - (cx + res)), 0.0)
    dy = np.maximum(np.maximum(cy - y, y - (cy + res)), 0.0)
    distance = np.hypot(dx[None, :], dy[:, None])[window]
    closest = float(distance.min())
    return min(nearest, closest) if closest < r else nearest


@dataclasses.dataclass(frozen=True, eq=False)
class PlanTree:
    """The single-goal optimal tree over a library's K nodes.

    Attributes
    ----------
    goal_node : int
        The goal trim instance nearest to the goal state (one of ``goal_nodes``).
    goal_state : ndarray (4,)
        The goal position state ``[x, y, x', y']`` (m, m/s).
    criterion : {"time", "distance"}
        What the costs measure (s or m).
    next : ndarray (K,) int64
        Next node towards the goal; -1 at the goal node and where the goal is unreachable.
    cost_to_go : ndarray (K,)
        Cost from the start of node ``k`` to the start of the goal node (0 at
        the goal, inf where unreachable).
    relation : str
        The graph relation the tree was planned on (``gracefully_prepares`` or ``prepares``).
    goal_nodes : ndarray (G,) int64
        The goal set: every trim instance whose goal domain holds the goal
        state (increasing; ``(goal_node,)`` if not given). Each has ``next =
        -1`` and cost 0; reaching any of them reaches the goal.
    """

    goal_node: int
    goal_state: PositionState
    criterion: Criterion
    next: IntArray
    cost_to_go: FloatArray
    relation: str = "gracefully_prepares"
    goal_nodes: IntArray | None = None

    def __post_init__(self) -> None:
        nxt = _owned(self.next, np.int64)
        cost = _owned(self.cost_to_go, np.float64)
        goal_state = np.array(self.goal_state, dtype=float).reshape(-1)
        count = nxt.size
        if cost.size != count:
            raise ValueError(f"tree cost_to_go has {cost.size} entries but next has {count}")
        if goal_state.shape != (4,):
            raise ValueError(f"tree goal_state must have 4 entries, got {goal_state.size}")
        if self.criterion not in GRAPH_CRITERION:
            raise ValueError(f"tree criterion must be 'time' or 'distance', got {self.criterion!r}")
        goal = int(self.goal_node)
        if not 0 <= goal < count:
            raise ValueError(f"tree goal_node {goal} out of range 0..{count - 1}")
        goals = np.unique(np.append(np.asarray(() if self.goal_nodes is None else self.goal_nodes, np.int64), goal))
        if goals.min() < 0 or goals.max() >= count:
            raise ValueError(f"tree goal_nodes must lie in 0..{count - 1}")
        if count and (nxt.min() < -1 or nxt.max() >= count):
            raise ValueError(f"tree next must lie in -1..{count - 1}")
        if np.any(nxt[goals] != -1) or np.any(cost[goals] != 0.0):
            raise ValueError("every goal node must have next = -1 and cost_to_go = 0")
        is_goal = np.zeros(count, dtype=bool)
        is_goal[goals] = True
        if np.any((nxt == -1) & np.isfinite(cost) & ~is_goal):
            raise ValueError("a node with a finite cost-to-go must have a next node")
        for name, value in (("next", nxt), ("cost_to_go", cost), ("goal_state", goal_state), ("goal_nodes", goals)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        is_goal.setflags(write=False)
        object.__setattr__(self, "_is_goal", is_goal)
        object.__setattr__(self, "goal_node", goal)

    def is_goal(self, node: int) -> bool:
        """Whether ``node`` is in the goal set (reaching it reaches the goal)."""
        return bool(self._is_goal[int(node)])  # type: ignore[attr-defined]

    @property
    def nodes(self) -> int:
        """Number of nodes K."""
        return int(self.next.size)

    @property
    def reachable(self) -> np.ndarray:
        """(K,) bool: the goal can be reached from the node."""
        return np.isfinite(self.cost_to_go)

    def path_from(self, node: int) -> IntArray:
        """Nodes from ``node`` to the goal node (both included), following ``next``.

        Raises
        ------
        GoalError
            If the goal cannot be reached from ``node``.
        IndexError
            If ``node`` is out of range.
        """
        node = int(node)
        if not 0 <= node < self.nodes:
            raise IndexError(f"node {node} out of range 0..{self.nodes - 1}")
        if not np.isfinite(self.cost_to_go[node]):
            raise GoalError(f"node {node} cannot reach the goal node {self.goal_node}")
        path = [node]
        while not self.is_goal(node):
            node = int(self.next[node])
            path.append(node)
            if len(path) > self.nodes:
                raise ValueError("the tree's next pointers form a cycle")
        return np.asarray(path, dtype=np.int64)

    def best(self, candidates: ArrayLike) -> int:
        """The candidate with the lowest finite cost-to-go (lowest id on ties), or -1 if none can reach the goal."""
        nodes = np.asarray(candidates, dtype=np.int64).reshape(-1)
        if nodes.size == 0:
            return -1
        cost = self.cost_to_go[nodes]
        if not np.any(np.isfinite(cost)):
            return -1
        low = cost.min()
        return int(nodes[cost == low].min())


@dataclasses.dataclass(frozen=True, eq=False)
class PlanPath:
    """One path found by A* (:meth:`Planner.path`).

    Attributes
    ----------
    nodes : ndarray (n,) int64
        From the start node to the goal node.
    cost : float
        Sum of the costs of every node before the goal (s or m).
    criterion : {"time", "distance"}
    expanded : int
        Nodes A* expanded (closed) to find it.
    approach_m : float
        Length of the approach move the path begins with (m): 0 when a start
        domain of the first node holds the start state, else the straight leg
        from the start to the first node's centre (a rest node), whose
        duration (or length) ``cost`` includes.
    final_approach_m : float
        Length of the approach move the path ends with (m): 0 when the goal
        node's goal domain holds the goal, else the straight leg from the goal
        node's centre to the goal, which ``cost`` includes likewise.
    """

    nodes: IntArray
    cost: float
    criterion: Criterion
    expanded: int
    approach_m: float = 0.0
    final_approach_m: float = 0.0

    @property
    def start_node(self) -> int:
        """First node of the path."""
        return int(self.nodes[0])

    @property
    def goal_node(self) -> int:
        """Last node of the path."""
        return int(self.nodes[-1])


@dataclasses.dataclass(frozen=True, eq=False)
class Planner:
    """Goal selection, Dijkstra trees and A* paths on one library and graph.

    Everything that does not depend on the goal (the reversed weighted graph,
    the start-domain index, the heuristic speed) is computed once on first
    use and reused by every plan, so replanning for a new goal costs one
    Dijkstra run.

    Parameters
    ----------
    library
        The instantiated library.
    graph
        Its (gracefully) prepares graph.
    criterion
        ``"time"`` (default) or ``"distance"``.
    occupancy
        The map, for the goal checks (outside the map, inside an inflated
        obstacle); None skips them.
    footprint_radius_m
        Clearance a goal needs from obstacles (m); None: the model's footprint radius.
    goal_tolerance_m
        How far from the goal position a goal node's goal-domain centre may lie (m): where the robot comes
        to rest (see :meth:`goal_set`).
    approach_leg_m
        Longest approach leg between a rest node and a start (or goal at rest) that no verified domain holds
        (m; see :meth:`path` and :meth:`goal_set`); 0: no approach legs.
    approach
        The supervisor's approach moves (their speed prices an approach leg under the time criterion).
    """

    library: Library
    graph: PolicyGraph | JunctionGraph
    criterion: Criterion = "time"
    occupancy: OccupancyMap | None = None
    footprint_radius_m: float | None = None
    goal_tolerance_m: float = GOAL_TOLERANCE_M
    approach_leg_m: float = APPROACH_LEG_M
    approach: ApproachConfig = dataclasses.field(default_factory=ApproachConfig)

    def __post_init__(self) -> None:
        nodes = self.graph.instances if isinstance(self.graph, JunctionGraph) else self.graph.nodes
        if nodes != len(self.library):
            raise ValueError(f"graph has {nodes} nodes but the library has {len(self.library)} instances")
        if self.criterion not in GRAPH_CRITERION:
            raise ValueError(f"criterion must be 'time' or 'distance', got {self.criterion!r}")
        radius = BallbotParams().footprint_radius_m if self.footprint_radius_m is None else self.footprint_radius_m
        object.__setattr__(self, "footprint_radius_m", float(radius))
        if not self.goal_tolerance_m >= 0.0:
            raise ValueError(f"goal_tolerance_m must be >= 0, got {self.goal_tolerance_m!r}")
        if not self.approach_leg_m >= 0.0:
            raise ValueError(f"approach_leg_m must be >= 0, got {self.approach_leg_m!r}")

    @classmethod
    def from_config(
        cls, library: Library, graph: PolicyGraph, config: PlanConfig | None = None, occupancy: OccupancyMap | None = None,
        approach: ApproachConfig | None = None,
    ) -> Planner:
        """A planner with the criterion, footprint radius, goal tolerance and approach legs of a ``plan`` section
        (and the supervisor's ``approach`` section, which says whether runs make approach moves and prices them)."""
        cfg = config or PlanConfig()
        return cls(
            library, graph, cfg.criterion, occupancy, cfg.footprint_radius_m, cfg.goal_tolerance_m,
            cfg.approach_leg_m, approach if approach is not None else ApproachConfig(),
        )

    # ------------------------------------------------------------------ cached data
    @property
    def search_graph(self) -> PolicyGraph:
        """The graph the searches run on: the policy graph, or a junction graph's instances and states."""
        return self.graph.graph if isinstance(self.graph, JunctionGraph) else self.graph

    @cached_property
    def node_start_center(self) -> FloatArray:
        """(N, 4) start state of every search-graph node (a junction state: its members')."""
        if not isinstance(self.graph, JunctionGraph):
            return self.library.start_center
        return np.concatenate([self.library.start_center, self.library.start_center[self.graph.state_member]])

    @cached_property
    def node_cost(self) -> FloatArray:
        """(N,) cost of executing each search-graph node (s or m): the weight of its out-edges (0 at a state)."""
        if self.criterion == "time":
            return self.search_graph.node_duration_s
        return self.search_graph.node_length_m

    @cached_property
    def reversed_graph(self) -> scipy.sparse.csr_matrix:
        """The transposed weighted adjacency of the search graph (row = to-node), explicit zero weights kept."""
        forward = self.search_graph.csr(GRAPH_CRITERION[self.criterion])
        return forward.transpose().tocsr()

    @cached_property
    def template_abstraction(self) -> TemplateAbstraction:
        """A junction graph's trim-state abstraction, built from its templates (for the A* heuristic)."""
        if not isinstance(self.graph, JunctionGraph):
            raise TypeError("the template abstraction needs a junction graph")
        return TemplateAbstraction.build(self.library, self.graph, self.node_cost)

    @cached_property
    def astar_workspace(self) -> AStarWorkspace:
        """Search arrays over the search graph, kept between A* queries (reset after each)."""
        return AStarWorkspace.of(self.search_graph.nodes)

    @cached_property
    def goal_lookup(self) -> GoalLookup:
        """The trim instances bucketed by goal-domain centre (for goal sets without a scan of every trim)."""
        return GoalLookup.build(self.library, self.trim_nodes)

    @cached_property
    def state_tree(self) -> StateTree | None:
        """The state graph of a junction graph for trees (None: trees run on the search graph itself)."""
        if isinstance(self.graph, JunctionGraph) and StateTree.applies(self.graph):
            return StateTree.build(self.graph, self.node_cost)
        return None

    @cached_property
    def row_group_tree(self) -> RowGroupTree | None:
        """An explicit graph's successor sets for trees (None: trees run on the search graph itself)."""
        if isinstance(self.graph, JunctionGraph):
            return None
        return RowGroupTree.build(self.graph, self.node_cost)

    @cached_property
    def lookup(self) -> StartLookup:
        """The start-domain index of the library."""
        return StartLookup.build(self.library)

    @cached_property
    def footprint_occupancy(self) -> OccupancyMap | None:
        """The map inflated by the footprint radius (the library's own when it has it), for legs into and out of
        the library; None without a map."""
        return None if self.occupancy is None else self.library.footprint_map(self.occupancy, self.footprint_radius_m)

    @cached_property
    def trim_nodes(self) -> IntArray:
        """Ids of the trim instances, increasing."""
        is_trim = np.array([p.is_trim for p in self.library.policies.policies], dtype=bool)
        return np.flatnonzero(is_trim[self.library.policy]).astype(np.int64)

    @cached_property
    def heuristic_speed(self) -> float:
        """Largest start-point displacement per unit of cost over the graph's edges (inf: use h = 0)."""
        return heuristic_speed(self.library, self.search_graph, self.node_cost, self.node_start_center)

    @cached_property
    def abstraction(self) -> TrimStateAbstraction:
        """The graph contracted onto its nodes' start states (for the A* heuristic)."""
        return TrimStateAbstraction.build(self.library, self.search_graph, self.node_cost, self.node_start_center)

    # ------------------------------------------------------------------ goals
    def goal_node(self, goal: ArrayLike) -> int:
        """The goal node of a goal state: the nearest trim instance whose goal domain contains it at its velocity.

        Parameters
        ----------
        goal
            ``[x, y]`` (at rest) or ``[x, y, x', y']`` (m, m/s).

        Raises
        ------
        GoalError
            If the goal is malformed, outside the map, inside an inflated
            obstacle, or in no trim instance's goal domain.
        """
        return self._goals(as_goal_state(goal))[0]

    def goal_set(self, goal: ArrayLike) -> IntArray:
        """Every trim instance whose goal domain contains the goal state at its velocity (increasing ids).

        The nearest of them is :meth:`goal_node`; ending any of them in its
        goal domain puts the robot at the goal, so a tree has them all as
        sources (whichever sub-lattice or scale the robot is on). A trim
        whose goal-domain centre moves at another velocity than the goal's
        (:data:`GOAL_VELOCITY_TOL_M_S`) is not one, even if its domain holds
        the goal state: a goal at rest is reached by rest trims.

        A goal at rest that no such goal domain holds (nearer an obstacle than
        the smallest verified domain can rest, or between lattice points) is
        reached by a *final approach move* instead: its goal set is the rest
        trims of :meth:`legs_to`, whose centres lie within ``approach_leg_m``
        in a straight footprint-clear line (those of the shortest legs: at
        most :data:`FINAL_LEG_SLACK_M` longer), and the supervisor, once the robot
        is at rest in one's goal domain, moves it slowly to the goal. Neither
        the tree nor :meth:`path` chooses the goal node by that last leg
        (every goal node costs 0); a path adds the leg of the node it ends at
        to its cost. With the supervisor's approach moves off there are no
        such goal sets.

        Raises
        ------
        GoalError
            As :meth:`goal_node`.
        """
        return self._goals(as_goal_state(goal))[1]

    def _goals(self, state: PositionState) -> tuple[int, IntArray]:
        """The goal node and the goal set of a checked goal state (see :meth:`goal_node`, :meth:`goal_set`)."""
        self._check_on_map(state)
        trims = self.trim_nodes
        where = f" of {self.occupancy.source}" if self.occupancy is not None and self.occupancy.source else ""
        if trims.size == 0:
            raise GoalError(f"goal {_format(state)}: the library{where} has no trim policy")
        lib = self.library
        candidates, distance = self.goal_lookup.containing(lib, state)
        matching = _goal_members(lib, candidates, state, self.goal_tolerance_m)
        candidates, distance = candidates[matching], distance[matching]
        if candidates.size:
            return int(candidates[np.flatnonzero(distance == distance.min()).min()]), candidates
        at_rest = float(np.hypot(state[2], state[3])) <= GOAL_VELOCITY_TOL_M_S
        final = at_rest and self.approach.enabled  # a run reaches the goal by a final approach move
        near, leg = self.legs_to(state, self.approach_leg_m) if final else (np.zeros(0, dtype=np.int64), np.zeros(0))
        if near.size:  # a goal at rest with no room for a domain: the rest nodes a final approach move leaves from
            return int(near[0]), np.sort(near[leg <= leg[0] + FINAL_LEG_SLACK_M])
        # only when neither found one (the message names the nearest): a scan of every trim, in chunks
        inside_parts, distance_parts = [], []
        nearest, nearest_distance = -1, np.inf
        for begin in range(0, trims.size, GOAL_SCAN_CHUNK):
            chunk = trims[begin : begin + GOAL_SCAN_CHUNK]
            error = state - goal_centers(lib, chunk)
            levels = np.einsum("ni,nij,nj->n", error, lib.goal_shapes(chunk), error)
            distance = np.linalg.norm(error, axis=1)
            inside = levels <= 1.0
            inside[inside] = _goal_members(lib, chunk[inside], state, self.goal_tolerance_m)
            inside_parts.append(chunk[inside])
            distance_parts.append(distance[inside])
            at = int(np.argmin(distance))
            if distance[at] < nearest_distance:
                nearest, nearest_distance = int(chunk[at]), float(distance[at])
        candidates = np.concatenate(inside_parts)
        if candidates.size == 0:
            centre = goal_centers(lib, np.array([nearest], dtype=np.int64))[0]
            raise GoalError(
                f"goal {_format(state)} is in no trim policy's goal domain of the library{where} "
                f"(nearest trim goal centre {_format(np.round(centre, 4))}){self._room_note(state)}"
            )
        distance = np.concatenate(distance_parts)
        return int(candidates[np.flatnonzero(distance == distance.min()).min()]), candidates

    def legs_to(self, state: ArrayLike, within_m: float) -> tuple[IntArray, FloatArray]:
        """The trims that come to rest (or move at ``state``'s velocity) within ``within_m`` of ``state``'s position,
        in a straight line clear of the footprint-inflated map; nearest first.

        These serve a start or a goal at rest that no verified domain holds
        (next to an obstacle, or between lattice points): such a start is
        left by an approach move to one of them (:meth:`path`), and such a
        goal is reached by an approach move from one (:meth:`goal_set`). The
        velocity must match within :data:`GOAL_VELOCITY_TOL_M_S`. Without a
        map there are none.

        Returns
        -------
        nodes : ndarray (n,) int64
            Trim ids, by distance and then id.
        distance : ndarray (n,)
            Straight distance (m) from the state's position to each goal-domain centre.
        """
        state = as_goal_state(state, "state")
        inflated = self.footprint_occupancy
        empty = np.zeros(0, dtype=np.int64), np.zeros(0)
        if inflated is None or within_m <= 0.0 or self.trim_nodes.size == 0:
            return empty
        near = self.goal_lookup.candidates(state, within_m) if math.isfinite(within_m) else self.trim_nodes
        centres = goal_centers(self.library, near)
        error = centres - state
        distance = np.hypot(error[:, 0], error[:, 1])
        keep = (distance <= within_m) & (np.hypot(error[:, 2], error[:, 3]) <= GOAL_VELOCITY_TOL_M_S)
        near, distance, centres = near[keep], distance[keep], centres[keep]
        order = np.lexsort((near, distance))
        near, distance, centres = near[order], distance[order], centres[order]
        clear = segments_free(inflated, state[:2], centres[:, :2])
        return near[clear], distance[clear]

    def _room_note(self, state: PositionState) -> str:
        """``"; it is ... m from ..."`` when ``state`` is nearer the footprint's obstacles than the smallest domain reaches.

        A policy is placed only where its swept outer domain keeps the
        footprint clear, so near obstacles there is none whose domain holds
        the state; the note says so, with the two distances. Empty without a
        map or when the state has that room.
        """
        occupancy, library = self.occupancy, self.library
        if occupancy is None or len(library) == 0:
            return ""
        radius = float(self.footprint_radius_m)
        room = library.smallest_outer_reach_m
        distance = obstacle_distance(occupancy, state[:2], radius + room)
        if not np.isfinite(distance):
            return ""
        return (
            f"; it is {max(distance - radius, 0.0):.3f} m from the obstacles inflated by the footprint radius "
            f"{radius:g} m, and the smallest verified domain reaches {room:.3f} m (no policy is centred nearer)"
        )

    def check_start(self, start: ArrayLike) -> PositionState:
        """A start state of a run, checked like a goal: on the map and clear of the inflated obstacles.

        Raises
        ------
        GoalError
            If the start is malformed, outside the map or inside an obstacle.
        """
        state = as_goal_state(start, "start")
        self._check_on_map(state, "start")
        return state

    def _check_on_map(self, state: PositionState, what: str = "goal") -> None:
        occupancy = self.occupancy
        if occupancy is None:
            return
        name = occupancy.source or "the map"
        if not bool(occupancy.contains(state[:2])):
            x0, x1, y0, y1 = occupancy.extent
            raise GoalError(
                f"{what} {_format(state)} is outside {name} (x in [{x0:g}, {x1:g}] m, y in [{y0:g}, {y1:g}] m)"
            )
        radius = float(self.footprint_radius_m)
        extra = max(radius - occupancy.inflation_radius_m, 0.0)
        if not bool(occupancy.is_free(state[:2])) or not footprint_clear(occupancy, state[:2], extra):
            raise GoalError(
                f"{what} {_format(state)} is inside an obstacle of {name} inflated by the footprint radius {radius:g} m"
            )

    # ------------------------------------------------------------------ plans
    def tree(self, goal: ArrayLike) -> PlanTree:
        """The single-goal optimal tree towards ``goal`` (Dijkstra over reversed edges).

        Raises
        ------
        GoalError
            As :meth:`goal_node`.
        """
        state = as_goal_state(goal)
        node, goal_set = self._goals(state)
        return self.tree_to_nodes(node, goal_set, state)

    def tree_to_node(self, goal_node: int, goal_state: ArrayLike | None = None) -> PlanTree:
        """The optimal tree towards a given goal node (its goal-domain centre if no state is given)."""
        return self.tree_to_nodes(goal_node, (int(goal_node),), goal_state)

    def tree_to_nodes(
        self, goal_node: int, goal_nodes: ArrayLike, goal_state: ArrayLike | None = None
    ) -> PlanTree:
        """The optimal tree towards a goal set: multi-source Dijkstra from ``goal_nodes`` over reversed edges.

        Every node's cost-to-go is its cost to the nearest (cheapest) goal node;
        ``goal_node`` (one of the set) is the tree's representative goal. On
        an explicit graph the Dijkstra runs over its successor sets
        (:class:`~ballbotnav.planning.row_groups.RowGroupTree`: the same costs,
        and on ties the lowest-id next node, i.e. the largest rung), on a
        junction graph over its states (:class:`StateTree`), else over the
        search graph itself.
        """
        node = int(goal_node)
        count = len(self.library)
        sources = np.unique(np.append(np.asarray(goal_nodes, dtype=np.int64).reshape(-1), node))
        if sources.min() < 0 or sources.max() >= count:
            raise GoalError(f"goal node {sources.max() if sources.max() >= count else sources.min()} "
                            f"is not a node of the library (0..{count - 1})")
        state = self.library.goal_center[node] if goal_state is None else as_goal_state(goal_state)
        if self.state_tree is not None:
            cost, nxt = self.state_tree.tree(sources)
        elif self.row_group_tree is not None:
            cost, nxt = self.row_group_tree.tree(sources)
        else:
            cost, predecessor, _ = dijkstra(
                self.reversed_graph, directed=True, indices=sources, return_predecessors=True, min_only=True
            )
            nxt = np.maximum(predecessor.astype(np.int64), -1)  # scipy's "no predecessor" (-9999) as -1
            if isinstance(self.graph, JunctionGraph):
                nxt, cost = through_states(nxt, count), cost[:count]
        nxt = np.asarray(nxt, dtype=np.int64)
        nxt[sources] = -1
        cost = np.asarray(cost, dtype=float)
        cost[sources] = 0.0
        nxt.setflags(write=False)  # handed over without a copy (PlanTree keeps read-only arrays as they are)
        cost.setflags(write=False)
        return PlanTree(
            goal_node=node, goal_state=state, criterion=self.criterion, next=nxt, cost_to_go=cost,
            relation=self.graph.relation, goal_nodes=sources,
        )

    def start_nodes(self, start: ArrayLike) -> IntArray:
        """Nodes whose start domain contains a start state ``[x, y]`` or ``[x, y, x', y']``."""
        return self.lookup.containing(as_goal_state(start, "start"))

    def heuristic(
        self, goal_node: int | IntArray, kind: Heuristic = "abstraction", start: ArrayLike | None = None,
        start_nodes: ArrayLike | None = None,
    ) -> FloatArray:
        """(K,) the A* heuristic ``kind`` towards a goal node or a goal set (inf where it is unreachable).

        ``start`` (a position, m) and optionally its ``start_nodes``: the
        query's start, which bounds a junction graph's abstract Dijkstra to
        the region A* from there can need
        (:meth:`TemplateAbstraction.bounded_cost`; finite, below the
        cost-to-go, far from it); None: every state.
        """
        if kind == "abstraction" and isinstance(self.graph, JunctionGraph):
            xy = None if start is None else np.asarray(start, dtype=float).reshape(-1)[:2]
            return self.template_abstraction.heuristic(goal_node, xy, start_nodes)
        if kind == "abstraction":
            return self.abstraction.heuristic(goal_node)
        if kind == "euclidean":
            return euclidean_heuristic(self.library, goal_node, self.heuristic_speed, self.node_start_center)
        raise ValueError(f"heuristic must be 'abstraction' or 'euclidean', got {kind!r}")

    def path(self, start: ArrayLike, goal: ArrayLike, heuristic: Heuristic = "abstraction") -> PlanPath:
        """The optimal path from a start state to a goal state, by A* from every start node.

        Parameters
        ----------
        start
            ``[x, y]`` (at rest) or ``[x, y, x', y']``: the path may begin at
            any node whose start domain contains it.
        goal
            As for :meth:`goal_node`: the path ends at the cheapest node of
            the goal set (:meth:`goal_set`), so its cost is the tree's.
        heuristic
            ``"abstraction"`` or ``"euclidean"`` (see the module docstring).

        Raises
        ------
        GoalError
            If the goal is invalid, neither a start domain holds the start nor
            an approach leg leaves it, or the goal cannot be reached from it.

        Notes
        -----
        A start that no start domain holds (too near an obstacle for one, or
        off the lattice) is left as a run's supervisor leaves it: by an
        approach move, here the straight footprint-clear leg to one of the
        rest nodes within ``approach_leg_m`` (:meth:`legs_to`). Each is an
        A* start whose cost is the leg's (its duration at the approach speed,
        or its length), so the path is optimal over leg and policies
        together; :attr:`PlanPath.approach_m` gives the leg taken. A goal
        that no goal domain holds ends with a final approach move
        (:meth:`goal_set`), whose cost the path includes too
        (:attr:`PlanPath.final_approach_m`).
        """
        start_state = as_goal_state(start, "start")
        goal_state = as_goal_state(goal)
        goal_node, goal_set = self._goals(goal_state)
        starts = self.lookup.containing(start_state)
        start_cost, legs = None, None
        if starts.size == 0:
            starts, legs = self._approach_starts(start_state)
            start_cost = self.approach.leg_s(legs) if self.criterion == "time" else legs
        found = astar(
            self.search_graph, self.node_cost, starts, goal_set, self.heuristic(goal_set, heuristic, start_state, starts),
            workspace=self.astar_workspace,
            lookahead_below=len(self.library) if isinstance(self.graph, JunctionGraph) else 0,
            start_cost=start_cost,
        )
        if found is None:
            where = f"goal node {goal_node}" if goal_set.size == 1 else f"{goal_set.size} goal nodes (as node {goal_node})"
            raise GoalError(f"the {where} cannot be reached from the start {_format(start_state)}")
        nodes, cost, expanded = found
        nodes = nodes[nodes < len(self.library)]  # junction states are not policies
        approach_m = 0.0 if legs is None else float(legs[np.flatnonzero(starts == nodes[0])[0]])
        final_m = final_approach_m(self.library, int(nodes[-1]), goal_state)
        if final_m > 0.0:
            cost += float(self.approach.final_leg_s(final_m)) if self.criterion == "time" else final_m
        return PlanPath(
            nodes=nodes, cost=cost, criterion=self.criterion, expanded=expanded, approach_m=approach_m,
            final_approach_m=final_m,
        )

    def _approach_starts(self, start: PositionState) -> tuple[IntArray, FloatArray]:
        """The rest nodes an approach move from ``start`` may go to, and the legs' lengths (m); GoalError if none."""
        at_rest = np.zeros(4)
        at_rest[:2] = start[:2]
        nodes, legs = self.legs_to(at_rest, self.approach_leg_m if self.approach.enabled else 0.0)
        if nodes.size == 0:
            approach = (
                f" nor a rest node within {self.approach_leg_m:g} m in a straight footprint-clear line"
                if self.approach_leg_m > 0.0 and self.approach.enabled and self.occupancy is not None else ""
            )
            raise GoalError(
                f"start {_format(start)} is in no policy's start domain{approach}{self._room_note(start)}"
            )
        return nodes, legs


def plan_tree(
    library: Library,
    graph: PolicyGraph,
    goal: ArrayLike,
    config: PlanConfig | None = None,
    occupancy: OccupancyMap | None = None,
) -> PlanTree:
    """Stage function of ``plan``: the single-goal optimal tree towards ``goal``.

    See :class:`Planner` (build one to plan repeatedly on the same library).

    Raises
    ------
    GoalError
        If the goal is malformed, outside the map, inside an inflated
        obstacle, or in no trim policy's goal domain.
    """
    return Planner.from_config(library, graph, config, occupancy).tree(goal)


def plan_path(
    library: Library,
    graph: PolicyGraph,
    start: ArrayLike,
    goal: ArrayLike,
    config: PlanConfig | None = None,
    occupancy: OccupancyMap | None = None,
    heuristic: Heuristic = "abstraction",
) -> PlanPath:
    """One optimal path from ``start`` to ``goal`` by A*; see :meth:`Planner.path`."""
    return Planner.from_config(library, graph, config, occupancy).path(start, goal, heuristic)


def final_approach_m(library: Library, node: int, goal: PositionState) -> float:
    """Length (m) of the final approach move from goal node ``node`` to ``goal``: 0 if its goal domain holds the goal.

    A goal set holds the goal in every member's goal domain, except for a goal at rest that no domain holds
    (:meth:`Planner.goal_set`): a run then ends with an approach move from the node's centre to the goal.
    """
    nodes = np.array([int(node)])
    error = np.asarray(goal, dtype=float) - goal_centers(library, nodes)[0]
    if float(error @ library.goal_shapes(nodes)[0] @ error) <= 1.0:
        return 0.0
    return float(np.hypot(error[0], error[1]))


def _goal_members(library: Library, nodes: IntArray, state: PositionState, tolerance_m: float) -> np.ndarray:
    """(n,) bool: which trims whose goal domain holds ``state`` are goal nodes of it.

    Their goal-domain centre must move at the goal's velocity (within
    :data:`GOAL_VELOCITY_TOL_M_S`) and lie within ``tolerance_m`` of its position.
    """
    error = goal_centers(library, nodes) - np.asarray(state, dtype=float)
    return (np.hypot(error[:, 2], error[:, 3]) <= GOAL_VELOCITY_TOL_M_S) & (
        np.hypot(error[:, 0], error[:, 1]) <= tolerance_m
    )


def through_states(nxt: IntArray, count: int, instances: IntArray | None = None) -> IntArray:
    """Each instance's next instance, following a junction graph's next pointers through its states.

    ``nxt`` (over instances and states) comes from Dijkstra on the junction
    graph; an instance's next may be a junction state, whose next may be
    another (a chain state leads to states), and so on until an instance.

    Parameters
    ----------
    nxt
        (N,) next node of every search-graph node, -1 at goals and dead ends.
    count
        Number of instances K (the first K nodes).
    instances
        Only these instances (default: all K).

    Returns
    -------
    ndarray
        The next instance (-1: none) of each of ``instances``.
    """
    instance_next = nxt[:count].copy() if instances is None else nxt[instances]
    via = np.flatnonzero(instance_next >= count)
    while via.size:
        instance_next[via] = nxt[instance_next[via]]
        via = via[instance_next[via] >= count]
    return instance_next
