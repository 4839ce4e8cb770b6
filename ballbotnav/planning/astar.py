"""A* in the policy graph, with two consistent heuristics.

The edge weight of ``i → j`` is the cost ``w_i`` of the from-node (its
duration or path length), so the cost of a path is the sum of the costs of
every node before its last. :func:`astar` searches from several start nodes
at once (every node whose start domain contains the start state, at cost 0,
or the targets of an approach leg at the leg's cost) to a goal node or a goal
set (the cheapest member is reached first; a heuristic towards the set is the
least of its members').

Heuristics (both consistent, ``h(i) <= w_i + h(j)`` on every edge, so A*
with a closed set returns an optimal path):

``"euclidean"`` — :func:`euclidean_heuristic`
    ``|p_goal - p_i| / v`` with ``p_i`` the XY start of node ``i`` and ``v``
    the largest start-point displacement per unit of cost over the graph's
    edges (:func:`heuristic_speed`). For the time criterion on a graceful
    graph ``v`` is the largest *average* speed of a primitive (a fast lane
    change: 1.58 m in 3 s, 0.53 m/s — more than the fastest trim, so the
    largest trim speed would not be admissible).

``"abstraction"`` — :class:`TrimStateAbstraction` (the default)
    The graph contracted onto the nodes' *start states*: all nodes that start
    at the same position state (a trim state: a grid point and a trim
    velocity) become one abstract state, and every edge ``i → j`` an abstract
    edge ``state(i) → state(j)`` of weight ``w_i`` (the least over merged
    edges). Every path of the graph maps to an abstract path of no larger
    cost, so the abstract cost-to-go ``D(state(i))`` — one Dijkstra run from
    the goal's state on the much smaller abstract graph — is an admissible and
    consistent heuristic. On a gracefully-prepares graph, whose successors of
    a node are exactly the nodes starting at its end trim state, it equals the
    best cost-to-go among the nodes sharing ``i``'s start state, and A*
    expands little more than the optimal path. On a large warehouse library
    this is the difference between expanding a third of the graph and a few
    hundred nodes (see ``ballbotnav bench --suite planning``).
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import scipy.sparse
from scipy.sparse.csgraph import dijkstra

from ballbotnav.graph.policy_graph import PolicyGraph
from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray
from ballbotnav.types import FloatArray

Heuristic = Literal["abstraction", "euclidean"]

STATE_DECIMALS = 9
"""Start states equal to this many decimals (m, m/s) are one abstract state."""


def heuristic_speed(
    library: Library, graph: PolicyGraph, node_cost: FloatArray, start_center: FloatArray | None = None
) -> float:
    """Largest start-point displacement per unit of cost over the graph's edges (inf: no bound, use h = 0).

    ``start_center`` (N, 4): the start state of each graph node, when the
    graph has more nodes than the library (junction states); default the
    library's start centres.
    """
    if graph.edges == 0:
        return math.inf
    source = graph.sources()
    start = (library.start_center if start_center is None else start_center)[:, :2]
    step = np.hypot(*(start[graph.indices] - start[source]).T)
    cost = node_cost[source]
    moving = step > 0.0
    if not np.any(moving) or np.any(moving & (cost <= 0.0)):
        return math.inf
    return float(np.max(step[moving] / cost[moving]))


def euclidean_heuristic(
    library: Library, goal_node: int | IntArray, speed: float, start_center: FloatArray | None = None
) -> FloatArray:
    """(N,) ``|p_goal - p_i| / speed``, the least over a goal set (zeros if the speed is not finite);
    ``start_center`` as in :func:`heuristic_speed`."""
    centers = library.start_center if start_center is None else start_center
    if not math.isfinite(speed):
        return np.zeros(centers.shape[0])
    start = centers[:, :2]
    out = np.full(centers.shape[0], np.inf)
    for goal in np.unique(np.atleast_1d(np.asarray(goal_node, dtype=np.int64))).tolist():  # a handful of goal nodes
        np.minimum(out, np.hypot(*(start - start[goal]).T) / speed, out=out)
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class TrimStateAbstraction:
    """The policy graph contracted onto its nodes' start states (see the module docstring).

    Attributes
    ----------
    state : ndarray (K,) int64
        Abstract state of each node.
    reversed_graph : scipy.sparse.csr_matrix (S, S)
        Abstract edges reversed (row = to-state), least weight per pair, explicit zeros kept.
    """

    state: IntArray
    reversed_graph: scipy.sparse.csr_matrix

    @classmethod
    def build(
        cls, library: Library, graph: PolicyGraph, node_cost: FloatArray, start_center: FloatArray | None = None
    ) -> TrimStateAbstraction:
        """Contract ``graph`` (with node costs ``node_cost``) onto the start states of its nodes.

        ``start_center`` (N, 4): the start state of each graph node (default
        the library's); a junction state has its members' start state.
        """
        rows = np.round(library.start_center if start_center is None else start_center, STATE_DECIMALS)
        _, state = np.unique(rows, axis=0, return_inverse=True)
        state = state.reshape(-1).astype(np.int64)
        count = int(state.max()) + 1 if state.size else 0
        source = graph.sources()
        key = state[source] * count + state[graph.indices]
        weight = node_cost[source]
        order = np.lexsort((weight, key))
        key, weight = key[order], weight[order]
        first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if key.size else np.zeros(0, dtype=np.int64)
        key, weight = key[first], weight[first]
        frm, to = np.divmod(key, max(count, 1))
        # reversed: row = to-state; build CSR directly so explicit zero weights stay edges
        order = np.lexsort((frm, to))
        indptr = np.zeros(count + 1, dtype=np.int64)
        np.cumsum(np.bincount(to, minlength=count), out=indptr[1:])
        matrix = scipy.sparse.csr_matrix((weight[order], frm[order], indptr), shape=(count, count))
        state.setflags(write=False)
        return cls(state=state, reversed_graph=matrix)

    @property
    def states(self) -> int:
        """Number of abstract states S."""
        return int(self.reversed_graph.shape[0])

    def heuristic(self, goal_node: int | IntArray) -> FloatArray:
        """(K,) abstract cost-to-go of each node's start state towards the goal node's (or the nearest of a goal
        set's) start state."""
        states = np.unique(self.state[np.atleast_1d(np.asarray(goal_node, dtype=np.int64))])
        cost = dijkstra(self.reversed_graph, directed=True, indices=states, min_only=True)
        return np.asarray(cost, dtype=float)[self.state]


@dataclasses.dataclass(frozen=True, eq=False)
class AStarWorkspace:
    """The per-node arrays of :func:`astar`, allocated once and reset after each search.

    A search touches few nodes of a large graph; allocating its arrays over
    all N nodes per query would cost more than the search. ``g`` is ``inf``
    where not reached and ``-inf`` where closed; ``parent`` is int32 below
    2^31 nodes (half the memory of int64 on a building-sized graph).
    """

    g: FloatArray
    parent: IntArray

    @classmethod
    def of(cls, nodes: int) -> AStarWorkspace:
        """A workspace for a graph of ``nodes`` nodes."""
        index = np.int32 if nodes < 2**31 else np.int64
        return cls(np.full(nodes, np.inf), np.full(nodes, -1, dtype=index))


def astar(
    graph: PolicyGraph,
    node_cost: FloatArray,
    starts: Sequence[int] | IntArray,
    goal: int | Sequence[int] | IntArray,
    heuristic: FloatArray,
    *,
    workspace: AStarWorkspace | None = None,
    lookahead_below: int = 0,
    start_cost: FloatArray | None = None,
) -> tuple[IntArray, float, int] | None:
    """A* over a graph whose edge weight is its from-node's cost, from several starts (at cost 0 by default).

    Parameters
    ----------
    graph
        CSR graph (row = from-node).
    node_cost
        (K,) cost of each node (>= 0).
    starts
        Start nodes (each at cost 0).
    goal
        The goal node, or a goal set: the search ends at the first member it closes, the cheapest.
    heuristic
        (K,) a consistent lower bound of the cost from each node to the goal
        (set) (inf where it cannot be reached: such nodes are never queued).
    lookahead_below
        Nodes below this id (a junction graph's instances) are ranked by the
        one-step look-ahead of the heuristic instead (:func:`lookahead`).
    start_cost
        (len(starts),) cost already paid on reaching each start (>= 0, e.g.
        an approach leg to it); None: 0 at every start. A node listed twice
        starts at the lower of its costs.

    Returns
    -------
    (nodes, cost, expanded) or None
        The path from a start to the goal, its cost, and the number of
        expanded nodes; None if the goal cannot be reached.

    Notes
    -----
    Ties in ``g + h`` go to the larger ``g`` (the node deeper along its path).
    """
    if workspace is None:
        workspace = AStarWorkspace.of(graph.nodes)
    touched: list[IntArray] = []
    try:
        return _search(graph, node_cost, starts, goal, heuristic, workspace, touched, lookahead_below, start_cost)
    finally:
        nodes = np.concatenate(touched) if touched else np.zeros(0, dtype=np.int64)
        workspace.g[nodes] = np.inf
        workspace.parent[nodes] = -1


def _search(
    graph: PolicyGraph,
    node_cost: FloatArray,
    starts: Sequence[int] | IntArray,
    goal: int | Sequence[int] | IntArray,
    heuristic: FloatArray,
    workspace: AStarWorkspace,
    touched: list[IntArray],
    lookahead_below: int = 0,
    start_cost: FloatArray | None = None,
) -> tuple[IntArray, float, int] | None:
    """:func:`astar` on the workspace's arrays; every node it writes is listed in ``touched``.

    The successors a node improves are one *batch*, sorted by ``f``; the heap
    holds one entry per batch (its next unpopped node), so a node queued and
    never reached costs no heap operation. A closed node's ``g`` is set to
    ``-inf``: no new cost improves it and its queued entries are stale.
    Ties in ``f`` go to the larger ``g``, then to the batch queued last
    (depth first along a plateau of equal ``f``).
    """
    first, first_cost = _starts(starts, start_cost)
    touched.append(first)
    single: list[int] = []  # nodes written one at a time, listed in touched at the end
    try:
        return _loop(
            graph, node_cost, first, np.unique(np.atleast_1d(np.asarray(goal, dtype=np.int64))), heuristic, workspace,
            touched, single, lookahead_below, first_cost,
        )
    finally:
        touched.append(np.asarray(single, dtype=np.int64))


def _starts(starts: Sequence[int] | IntArray, start_cost: FloatArray | None) -> tuple[IntArray, FloatArray]:
    """The distinct start nodes (increasing) and each one's least start cost (zeros without ``start_cost``)."""
    nodes = np.asarray(starts, dtype=np.int64).reshape(-1)
    if start_cost is None:
        first = np.unique(nodes)
        return first, np.zeros(first.size)
    cost = np.asarray(start_cost, dtype=float).reshape(-1)
    if cost.shape != nodes.shape:
        raise ValueError(f"start_cost has {cost.size} entries for {nodes.size} starts")
    if np.any(~(cost >= 0.0)):
        raise ValueError("start costs must be >= 0")
    order = np.lexsort((cost, nodes))  # by node, the cheapest first
    nodes, cost = nodes[order], cost[order]
    keep = np.ones(nodes.size, dtype=bool)
    keep[1:] = nodes[1:] != nodes[:-1]
    return nodes[keep], cost[keep]


def _loop(
    graph: PolicyGraph,
    node_cost: FloatArray,
    first: IntArray,
    goal: IntArray,
    heuristic: FloatArray,
    workspace: AStarWorkspace,
    touched: list[IntArray],
    single: list[int],
    lookahead_below: int,
    first_cost: FloatArray,
) -> tuple[IntArray, float, int] | None:
    """The search loop of :func:`_search` (nodes written in batches go to ``touched``, one by one to ``single``).

    Single entries are read and written through memoryviews of the arrays
    (:func:`_scalars`): an item of a memoryview is a Python number, several
    times cheaper to get and compare than a numpy scalar, and the same value.
    """
    indptr, indices = graph.indptr, graph.indices
    g, parent = workspace.g, workspace.parent
    indptr_at, indices_at, g_at, parent_at, cost_at = _scalars(indptr, indices, g, parent, node_cost)
    goals = frozenset(goal.tolist())
    if first.size == 0:
        return None
    estimate = _estimate(graph, node_cost, heuristic, first, goal, lookahead_below) + first_cost
    finite = np.isfinite(estimate)
    first, estimate, first_cost = first[finite], estimate[finite], first_cost[finite]
    if first.size == 0:
        return None
    g[first] = first_cost
    # a batch: (f, node) entries of one cost g in the order they are popped; the starts make one per start cost
    batches: list[list[tuple[float, int]]] = []
    heap: list[tuple[float, float, int, int, int]] = []
    for paid in np.unique(first_cost).tolist():
        members = np.flatnonzero(first_cost == paid)
        members = members[np.argsort(estimate[members], kind="stable")]
        batches.append(list(zip(estimate[members].tolist(), first[members].tolist())))
        heap.append((batches[-1][0][0], -paid, 0, len(batches) - 1, 0))
    heapq.heapify(heap)
    pop, push = heapq.heappop, heapq.heappush
    inf = math.inf
    lazy = hasattr(heuristic, "cost") and hasattr(heuristic, "state")  # a LazyHeuristic: read its arrays directly
    if lazy:
        h_cost, h_state = _scalars(heuristic.cost, heuristic.state)
        h_node = None
    else:
        h_cost = h_state = None
        (h_node,) = _scalars(np.asarray(heuristic, dtype=float))
    tag = 0
    expanded = 0
    while heap:
        _, negative, label, batch, at = pop(heap)
        entries = batches[batch]
        if at + 1 < len(entries):
            push(heap, (entries[at + 1][0], negative, label, batch, at + 1))
        node = entries[at][1]
        cost = -negative
        if cost > g_at[node]:  # improved since it was queued, or closed (g = -inf)
            continue
        if node in goals:
            path = [node]
            while parent_at[path[-1]] >= 0:
                path.append(parent_at[path[-1]])
            return np.asarray(path[::-1], dtype=np.int64), float(cost), expanded
        g_at[node] = -inf  # closed
        expanded += 1
        lo, hi = indptr_at[node], indptr_at[node + 1]
        if hi == lo:
            continue
        new_cost = cost + cost_at[node]
        if hi - lo <= SCALAR_ROW:  # a few successors (an instance's target, a chain state's two): scalars
            items: list[tuple[float, int]] = []
            for slot in range(lo, hi):
                succ = indices_at[slot]
                if not g_at[succ] > new_cost:
                    continue
                if succ >= lookahead_below:
                    estimate_one = h_cost[h_state[succ]] if lazy else h_node[succ]
                elif succ in goals:
                    estimate_one = 0.0
                else:  # the look-ahead at one node (lookahead(), in scalars when it has one successor)
                    a, b = indptr_at[succ], indptr_at[succ + 1]
                    if b == a:
                        continue
                    if b - a == 1:
                        after = indices_at[a]
                        estimate_one = (h_cost[h_state[after]] if lazy else h_node[after]) + cost_at[succ]
                    else:
                        estimate_one = float(lookahead(graph, node_cost, heuristic, np.array([succ]), goal)[0])
                f_one = estimate_one + new_cost
                if f_one < inf:
                    items.append((f_one, succ))
                    single.append(succ)
                    g_at[succ] = new_cost
                    parent_at[succ] = node
            if not items:
                continue
            if len(items) > 1:
                items.sort()
            tag -= 1
            batches.append(items)
            push(heap, (items[0][0], -new_cost, tag, len(batches) - 1, 0))
            continue
        successors = indices[lo:hi]
        if lookahead_below > 0:
            chosen = successors[g[successors] > new_cost]
            if chosen.size == 0:
                continue
            f = _estimate(graph, node_cost, heuristic, chosen, goal, lookahead_below) + new_cost
            better = f < inf
        else:
            chosen, f = successors, heuristic[successors] + new_cost
            better = (g[successors] > new_cost) & (f < inf)
        if not better.all():
            if not better.any():
                continue
            chosen, f = chosen[better], f[better]
        touched.append(chosen)
        g[chosen] = new_cost
        parent[chosen] = node
        if f.size > 1:
            order = f.argsort(kind="stable")
            chosen, f = chosen[order], f[order]
        tag -= 1
        f_list = f.tolist()
        batches.append(list(zip(f_list, chosen.tolist())))
        push(heap, (f_list[0], -new_cost, tag, len(batches) - 1, 0))
    return None


def _scalars(*arrays: np.ndarray) -> list[memoryview]:
    """Memoryviews of one-dimensional arrays (no copies: writes reach the arrays), for item access in Python numbers."""
    return [memoryview(a) for a in arrays]


SCALAR_ROW = 64
"""Rows of at most this many successors are expanded in scalars: a numpy call costs more than a few entries
(a junction state has up to ~50 members; 16 to 1000 measured alike, 3 slower on a 30 m hall)."""


def lookahead(
    graph: PolicyGraph, node_cost: FloatArray, heuristic: FloatArray, nodes: IntArray, goal: int | IntArray
) -> FloatArray:
    """The heuristic looked one step ahead: ``h1(i) = w_i + min over successors j of h(j)`` (0 at the goal, or at
    every node of a goal set).

    With ``h`` consistent, so is ``h1`` on the nodes it is used for (and
    ``h`` elsewhere): on an edge ``i → j``, ``h1(i) <= w_i + h(j) <= w_i +
    h1(j)`` because ``h(j) <= h1(j)``; into such a node ``m``, ``h(s) <= h(m)
    <= h1(m)``. It is never below ``h`` and ranks apart the members of a
    junction state, which share one abstract state and so one ``h``: a
    member that leads away from the goal is not expanded (inf: no
    successor can reach the goal).
    """
    indptr, indices = graph.indptr, graph.indices
    first, stop = indptr[nodes], indptr[nodes + 1]
    counts = stop - first
    if counts.size and counts.max() <= 1:  # at most one successor each (instances leading to one state)
        if counts.all():
            out = np.array(heuristic[indices[first]], dtype=float)
        else:
            out = np.full(nodes.size, np.inf)
            one = counts == 1
            out[one] = heuristic[indices[first[one]]]
        out += node_cost[nodes]
        out[_at_goal(nodes, goal)] = 0.0
        return out
    out = np.full(nodes.size, np.inf)
    total = int(counts.sum())
    if total:
        ends = np.cumsum(counts)
        begin = ends - counts
        slots = np.repeat(first - begin, counts) + np.arange(total)
        values = np.asarray(heuristic[indices[slots]], dtype=float)
        some = counts > 0
        out[some] = np.minimum.reduceat(values, begin[some])
    out += node_cost[nodes]
    out[_at_goal(nodes, goal)] = 0.0
    return out


def _at_goal(nodes: IntArray, goal: int | IntArray) -> np.ndarray:
    """(n,) whether each node is the goal, or in the goal set (a comparison for one goal: the common case)."""
    goal = np.asarray(goal, dtype=np.int64).reshape(-1)
    return nodes == goal[0] if goal.size == 1 else np.isin(nodes, goal)


def _estimate(
    graph: PolicyGraph, node_cost: FloatArray, heuristic: FloatArray, nodes: IntArray, goal: int | IntArray,
    below: int,
) -> FloatArray:
    """The search's estimate at ``nodes``: :func:`lookahead` below node id ``below``, ``heuristic`` above."""
    if below <= 0:
        return np.asarray(heuristic[nodes], dtype=float)
    low = nodes < below
    if low.all():
        return lookahead(graph, node_cost, heuristic, nodes, goal)
    out = np.array(heuristic[nodes], dtype=float)
    if low.any():
        out[low] = lookahead(graph, node_cost, heuristic, nodes[low], goal)
    return out
