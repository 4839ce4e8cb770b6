"""Tree repair: the optimal tree of a graph with some nodes blocked, from the unblocked tree.

Removing nodes from a graph can only raise costs-to-go. A node whose optimal
route in the base tree avoids every blocked node keeps that route, and its
cost stays optimal. Only the *affected* nodes — the blocked ones and every
node whose route passes through one, i.e. the union of the blocked nodes'
subtrees — need new costs, and their new routes leave the affected set
through some unaffected node. So a repair is a Dijkstra over the affected
nodes alone, seeded from their unaffected successors:

1. the subtrees are contiguous ranges of a preorder of the base tree
   (computed once per tree), so the affected set is a union of ranges;
2. every affected, unblocked node gets the seed cost ``w_k + min cost(s)``
   over its unaffected, unblocked successors ``s``;
3. a Dijkstra from one virtual source joined to every seeded node with its
   seed cost, over the reversed edges among the affected nodes, gives their
   costs and next pointers.

The graph is renumbered in that preorder once per tree (forward and reversed
CSR, 32-bit indices), so the affected nodes' rows are contiguous too: a
repair copies a few slices of rows instead of gathering edges node by node,
takes the seeds as segmented minima (``numpy.minimum.reduceat``) over the
forward rows, and hands the reversed rows to
:func:`scipy.sparse.csgraph.dijkstra` in their order, renumbered by one
gather through a node-sized table: the affected nodes ``1..A``, every
unaffected node one sink ``0`` without a row (reaching one goes no further),
a blocked node's edges at infinite weight (nothing is reached through it).
Nothing is sorted per repair, and the Dijkstra, which allocates and
initialises per node, runs on ``A + 2`` nodes instead of the whole graph's:
a repair of a few nodes no longer pays for the other hundreds of thousands.
On large affected sets the Dijkstra is most of a repair's time.

On a junction graph (:class:`~ballbotnav.graph.policy_graph.JunctionGraph`)
the repair runs on its search graph, instances and junction states, whose
edges go through the states (an instance to its target states at its cost, a
state to its members at no cost): about a tenth of the explicit graph's
edges, so a large repair's Dijkstra has that much less to relax. The base
tree over instances *and* states comes from one Dijkstra on that graph when
the repairer is built (the plan's tree holds instances only, and its ties may
be broken through other states); a repaired instance's next instance is found
by following the new pointers through its states.

The repaired costs equal a fresh multi-source Dijkstra on the graph without
the blocked nodes (tested on random blocked sets, explicit and junction
graphs, with the next pointers checked to realise those costs). Blocked goal
nodes leave the goal set; with every goal blocked nothing reaches the goal.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.sparse
from scipy.sparse.csgraph import depth_first_order, dijkstra

from ballbotnav.graph.policy_graph import concatenated_ranges
from ballbotnav.library.templates import IntArray
from ballbotnav.planning.planner import Planner, PlanTree, through_states
from ballbotnav.types import FloatArray


@dataclasses.dataclass(frozen=True, eq=False)
class Repair:
    """The outcome of one repair.

    Attributes
    ----------
    tree : PlanTree or None
        The repaired tree; None if every goal node is blocked.
    blocked : ndarray (K,) bool
        The nodes that were removed.
    affected : int
        Instances whose cost had to be recomputed (those in the blocked nodes' subtrees).
    seconds : float
        Wall time of the repair (s).
    """

    tree: PlanTree | None
    blocked: np.ndarray
    affected: int
    seconds: float


ENTRIES_PER_SLICE_MIN = 256
"""The affected preorder ranges' rows are copied slice by slice (a memory copy each, about a microsecond of
Python per range) when they hold this many entries per range on average; otherwise by one vectorised gather
(a few nanoseconds per entry)."""


class _Scratch:
    """Arrays a repair fills, kept between repairs and grown when one needs more entries.

    A large repair's temporaries are tens of megabytes; fresh arrays of
    that size are new pages the kernel maps on first touch, which cost a
    large repair a fifth of its time (and vary with the allocator's state).
    Reused, they are touched once per repairer.
    """

    def __init__(self) -> None:
        self._arrays: dict[str, np.ndarray] = {}

    def get(self, name: str, size: int, dtype: type) -> np.ndarray:
        """The first ``size`` entries of the buffer ``name`` (uninitialised), grown if it is smaller."""
        array = self._arrays.get(name)
        if array is None or array.size < size or array.dtype != dtype:
            array = self._arrays[name] = np.empty(max(size, 1), dtype=dtype)
        return array[:size]


SINK = 0
"""Number of the node that stands for every unaffected node in a repair's Dijkstra (it has no edges out)."""


@dataclasses.dataclass(frozen=True, eq=False)
class _Layout:
    """The graph renumbered in preorder of the base tree, so that every subtree's rows are contiguous.

    Node ``k`` is row ``position[k]``; ``forward_*`` are its successors and
    ``reversed_*`` its predecessors (with their costs ``reversed_weight``),
    all as preorder positions (int32).
    """

    forward_indptr: IntArray
    forward_indices: IntArray
    reversed_indptr: IntArray
    reversed_indices: IntArray
    reversed_weight: FloatArray
    weight: FloatArray  # (K,) node cost, in preorder
    cost: FloatArray  # (K,) base cost-to-go, in preorder
    free_cost: FloatArray  # (K,) buffer: the base cost, inf at the affected nodes while a repair runs
    local: IntArray  # (K,) int32 buffer: an affected node's number in the repair's Dijkstra while it runs, else SINK
    scratch: _Scratch  # the repair's temporaries, reused

    @classmethod
    def build(cls, indptr: IntArray, indices: IntArray, weight: FloatArray, cost: FloatArray,
              preorder: IntArray, position: IntArray) -> _Layout:
        count = preorder.size
        degree = np.diff(indptr)[preorder]
        forward_indptr = np.zeros(count + 1, dtype=np.int64)
        np.cumsum(degree, out=forward_indptr[1:])
        forward_indices = position[indices[concatenated_ranges(indptr[preorder], degree)]].astype(np.int32)
        weight_p = np.asarray(weight, dtype=float)[preorder]
        # transposed by scipy's counting sort: row = successor, entries = its predecessors with their costs
        forward = scipy.sparse.csr_matrix(
            (np.repeat(weight_p, degree), forward_indices, forward_indptr), shape=(count, count)
        )
        backward = forward.transpose().tocsr()
        cost_p = np.asarray(cost, dtype=float)[preorder]
        return cls(
            forward_indptr=forward_indptr, forward_indices=forward_indices,
            reversed_indptr=np.asarray(backward.indptr, dtype=np.int64),
            reversed_indices=np.asarray(backward.indices, dtype=np.int32),
            reversed_weight=np.asarray(backward.data, dtype=float), weight=weight_p, cost=cost_p,
            free_cost=cost_p.copy(), local=np.full(count, SINK, dtype=np.int32), scratch=_Scratch(),
        )


@dataclasses.dataclass(frozen=True, eq=False)
class TreeRepairer:
    """Repairs one base tree for any set of blocked nodes (module docstring).

    Build it once per tree (:meth:`build`: one depth-first pass, and the
    graph renumbered in that preorder, forward and reversed, with 32-bit
    indices); each :meth:`repair` then costs time in proportion to the
    affected nodes and their edges: the affected subtrees are contiguous
    ranges of rows, copied as slices, and the repair's Dijkstra runs on
    them renumbered by one gather (no sorting of edges). A repairer keeps
    its buffers between repairs (as large as its largest repair needed) and
    is not to be shared between threads; the trees it returns own their arrays.

    The preorder, positions and subtree sizes are over the search graph's
    nodes: the instances, and on a junction graph its states after them.
    """

    planner: Planner
    base: PlanTree
    preorder: IntArray
    position: IntArray
    subtree_size: IntArray
    _layout: _Layout = dataclasses.field(repr=False)
    _search_next: IntArray = dataclasses.field(repr=False)  # (N,) base next over the search graph's nodes
    _instance_next: IntArray = dataclasses.field(repr=False)  # (K,) base next instance of each instance
    _reachable: np.ndarray = dataclasses.field(repr=False)  # (N,) bool: finite base cost

    @classmethod
    def build(cls, planner: Planner, tree: PlanTree) -> TreeRepairer:
        """Precompute the preorder and subtree sizes of ``tree`` and the graph renumbered in that preorder.

        Parameters
        ----------
        planner
            The planner ``tree`` was planned with (its ``search_graph``, an explicit policy graph or a
            junction graph's instances and states, and its ``node_cost``).
        tree
            The base tree, without obstacles.

        Returns
        -------
        TreeRepairer
        """
        graph = planner.search_graph
        if graph.nodes == tree.nodes:
            search_cost, search_next, instance_next = tree.cost_to_go, tree.next, tree.next
        else:  # a junction graph: the tree through its states as well, from one Dijkstra on the search graph
            search_cost, predecessor, _ = dijkstra(
                planner.reversed_graph, directed=True, indices=tree.goal_nodes, return_predecessors=True,
                min_only=True,
            )
            search_next = np.maximum(predecessor.astype(np.int64), -1)
            search_next[tree.goal_nodes] = -1
            search_cost[tree.goal_nodes] = 0.0
            instance_next = through_states(search_next, tree.nodes)
        count = graph.nodes
        reachable = np.isfinite(search_cost)
        root = count  # a virtual root above every goal node
        inside = np.flatnonzero(reachable)
        parent = np.where(search_next[inside] >= 0, search_next[inside], root)
        links = scipy.sparse.csr_matrix(
            (np.ones(inside.size, dtype=np.int8), (parent, inside)), shape=(count + 1, count + 1)
        )
        # scipy's depth-first search scans a node's children again each time it returns to it, so a root with
        # a million children (the nodes that cannot reach the goal, on a building's library) took hours: those
        # nodes are left out of the search (no repair touches them) and placed after the tree, one range each
        order = depth_first_order(links, root, directed=True, return_predecessors=False)
        preorder = np.concatenate([np.asarray(order[1:], dtype=np.int64), np.flatnonzero(~reachable)])
        position = np.empty(count, dtype=np.int64)
        position[preorder] = np.arange(count)
        size = np.ones(count, dtype=np.int64)
        depth = _depths(search_next)
        deepest_first = np.argsort(-depth, kind="stable")
        _, level_start = np.unique(-depth[deepest_first], return_index=True)
        for nodes in np.split(deepest_first, level_start[1:]):  # one vectorised step per level, not per node
            nodes = nodes[search_next[nodes] >= 0]
            np.add.at(size, search_next[nodes], size[nodes])
        layout = _Layout.build(
            np.asarray(graph.indptr, dtype=np.int64), np.asarray(graph.indices), planner.node_cost,
            search_cost, preorder, position,
        )
        for made in (search_next, instance_next, reachable):
            made.setflags(write=False)
        return cls(planner=planner, base=tree, preorder=preorder, position=position, subtree_size=size,
                   _layout=layout, _search_next=search_next, _instance_next=instance_next, _reachable=reachable)

    @property
    def route_next(self) -> IntArray:
        """(K,) read-only: each instance's next instance on the base routes whose subtrees a repair re-plans.

        The base tree's own ``next`` on an explicit graph. On a junction graph
        the routes of the repairer's Dijkstra through the states: the same
        costs as the base tree's, with ties possibly broken another way.
        """
        return self._instance_next

    def _search_blocked(self, blocked: np.ndarray) -> np.ndarray:
        """(N,) bool over the search graph's nodes: the blocked instances (a junction state is never blocked)."""
        if self.position.size == blocked.size:
            return blocked
        every = np.zeros(self.position.size, dtype=bool)
        every[: blocked.size] = blocked
        return every

    def _ranges(self, blocked: np.ndarray) -> tuple[IntArray, IntArray]:
        """Disjoint, increasing preorder ranges ``[start, end)`` covering the subtrees of the ``blocked`` nodes."""
        roots = np.flatnonzero(blocked)
        start = self.position[roots]
        end = start + self.subtree_size[roots]
        order = np.argsort(start)
        start, end = start[order], end[order]
        covered = np.concatenate([[-1], np.maximum.accumulate(end)[:-1]])
        keep = start >= covered  # drop ranges inside an earlier one
        return start[keep], end[keep]

    def affected(self, blocked: np.ndarray) -> IntArray:
        """Nodes whose base route passes through a blocked node (the blocked ones included).

        Parameters
        ----------
        blocked
            (K,) bool, the blocked nodes.

        Returns
        -------
        ndarray (A,) int64
            The affected instances, increasing.
        """
        start, end = self._ranges(self._search_blocked(np.asarray(blocked, dtype=bool).reshape(-1)))
        nodes = np.sort(self.preorder[concatenated_ranges(start, end - start)])
        return nodes[nodes < self.base.nodes]

    def repair(self, blocked: np.ndarray) -> Repair:
        """The tree with the ``blocked`` nodes removed: equal to a fresh Dijkstra on the reduced graph.

        Parameters
        ----------
        blocked
            (K,) bool, the nodes to remove.

        Returns
        -------
        Repair
            The repaired tree (None when every goal node is blocked), the affected count and the wall time.

        Raises
        ------
        ValueError
            If ``blocked`` does not have one entry per node.
        """
        started = time.perf_counter()
        base = self.base
        blocked = np.asarray(blocked, dtype=bool).reshape(-1)
        if blocked.size != base.nodes:
            raise ValueError(f"blocked has {blocked.size} entries for a tree of {base.nodes} nodes")
        goals = base.goal_nodes[~blocked[base.goal_nodes]]
        if goals.size == 0:
            return Repair(None, blocked, base.nodes, time.perf_counter() - started)
        every = self._search_blocked(blocked)
        start, end = self._ranges(every & self._reachable)
        cost = np.array(base.cost_to_go, dtype=float)
        count = base.nodes
        affected = 0
        if start.size == 0:
            nxt = np.array(base.next, dtype=np.int64)
        else:
            nxt = np.array(self._instance_next, dtype=np.int64)
            rows = concatenated_ranges(start, end - start)  # preorder positions of the affected nodes
            nodes = self.preorder[rows]
            new_cost, new_next = self._dijkstra(start, end, rows, every[nodes])
            instances = nodes < count
            affected = int(np.count_nonzero(instances))
            if every.size == count:
                cost[nodes], nxt[nodes] = new_cost, new_next
            else:  # through the states: the new pointers over the whole search graph, followed to an instance
                search_next = np.array(self._search_next, dtype=np.int64)
                search_next[nodes] = new_next
                cost[nodes[instances]] = new_cost[instances]
                nxt[nodes[instances]] = through_states(search_next, count, nodes[instances])
        cost[blocked] = np.inf
        nxt[blocked] = -1
        goal_node = base.goal_node if not blocked[base.goal_node] else int(goals[0])
        for made in (cost, nxt):  # this repair's own arrays: read-only, the tree takes them without a copy
            made.setflags(write=False)
        tree = PlanTree(
            goal_node=goal_node, goal_state=base.goal_state, criterion=base.criterion, next=nxt, cost_to_go=cost,
            relation=base.relation, goal_nodes=goals,
        )
        return Repair(tree, blocked, affected, time.perf_counter() - started)

    def _dijkstra(
        self, start: IntArray, end: IntArray, rows: IntArray, removed: np.ndarray
    ) -> tuple[FloatArray, IntArray]:
        """New costs and next nodes of the affected preorder ``rows`` (ranges ``[start, end)``), ``removed`` blocked.

        The Dijkstra runs over the reversed edges of the affected rows from a
        virtual source joined to every affected node with a free successor
        by its seed cost ``w + min cost(successor)``, on ``A + 2`` nodes: a
        sink ``SINK`` that stands for every unaffected node (it has no row,
        so reaching one goes no further), the affected nodes in the order of
        ``rows``, and the source. A blocked node's edges get an infinite
        weight, so nothing is reached through it.
        """
        layout = self._layout
        free_cost = layout.free_cost
        free_cost[rows] = np.inf
        try:
            (successor,) = _rows_of(
                (layout.forward_indices,), layout.forward_indptr, start, end, scratch=layout.scratch, names=("successor",)
            )
            outward = np.take(free_cost, successor, out=layout.scratch.get("outward", successor.size, float), mode="clip")
        finally:
            free_cost[rows] = layout.cost[rows]
        forward_degree = layout.forward_indptr[rows + 1] - layout.forward_indptr[rows]
        forward_first = np.cumsum(forward_degree) - forward_degree
        least = np.full(rows.size, np.inf)
        some = forward_degree > 0
        if outward.size:
            least[some] = np.minimum.reduceat(outward, forward_first[some])
        seed = layout.weight[rows] + least
        seed[removed] = np.inf
        seeded = np.flatnonzero(np.isfinite(seed))
        # the source's row (the seeds) goes last, so the entries are copied once, into arrays with room for it
        predecessor, weight = _rows_of(
            (layout.reversed_indices, layout.reversed_weight), layout.reversed_indptr, start, end, extra=seeded.size,
            scratch=layout.scratch, names=("predecessor", "weight"),
        )
        predecessor[predecessor.size - seeded.size :] = rows[seeded]  # renumbered with the rest: seeded + 1
        weight[weight.size - seeded.size :] = seed[seeded]
        reversed_degree = (layout.reversed_indptr[rows + 1] - layout.reversed_indptr[rows]).astype(np.int32)
        if np.any(removed):
            gone = np.flatnonzero(removed)
            weight[concatenated_ranges((np.cumsum(reversed_degree) - reversed_degree)[gone],
                                        reversed_degree[gone])] = np.inf
        # numbered compactly: the sink 0 (every unaffected node: reaching one goes no further), the affected
        # nodes 1..A in the order of ``rows``, the source A + 1 -- scipy's Dijkstra allocates per node
        size = rows.size
        local = layout.local
        local[rows] = np.arange(1, size + 1, dtype=np.int32)
        try:
            # one gather (mode "clip": with "raise", numpy buffers ``out``; every entry is in range)
            indices = np.take(local, predecessor, out=layout.scratch.get("indices", predecessor.size, np.int32), mode="clip")
        finally:
            local[rows] = SINK
        source = size + 1
        indptr = np.zeros(size + 3, dtype=np.int32)  # int32 throughout: a cast in the cumulative sum costs ms
        indptr[2 : size + 2] = reversed_degree
        indptr[size + 2] = seeded.size
        np.cumsum(indptr, out=indptr)
        # one edge per (node, successor) pair and one seed per node (several edges to the sink are harmless:
        # it has no row); zero weights stay edges
        reduced = scipy.sparse.csr_matrix((weight, indices, indptr), shape=(size + 2, size + 2))
        distance, came_from = dijkstra(reduced, directed=True, indices=source, return_predecessors=True)
        distance = np.asarray(distance[1 : size + 1], dtype=float)
        came_from = np.asarray(came_from[1 : size + 1], dtype=np.int64)
        nxt = np.full(rows.size, -1, dtype=np.int64)
        inner = (came_from >= 1) & (came_from < source)
        nxt[inner] = self.preorder[rows[came_from[inner] - 1]]
        from_seed = np.flatnonzero(came_from == source)
        if from_seed.size:  # the cheapest free successor, the lowest node id on ties
            entries = concatenated_ranges(forward_first[from_seed], forward_degree[from_seed])
            lengths_seed = forward_degree[from_seed]
            best = outward[entries] == np.repeat(least[from_seed], lengths_seed)
            candidate = np.where(best, self.preorder[successor[entries]], np.iinfo(np.int64).max)
            nxt[from_seed] = np.minimum.reduceat(candidate, np.cumsum(lengths_seed) - lengths_seed)
        nxt[~np.isfinite(distance)] = -1
        return distance, nxt


def _rows_of(
    arrays: tuple[np.ndarray, ...], indptr: IntArray, start: IntArray, end: IntArray, extra: int = 0,
    *, scratch: _Scratch | None = None, names: tuple[str, ...] = (),
) -> list[np.ndarray]:
    """The entries of rows ``[start, end)`` (disjoint, increasing ranges) of CSR ``arrays``, concatenated.

    Each result has ``extra`` more entries at its end, left uninitialised.
    With ``scratch``, the results are its buffers ``names`` (one per array), else new arrays.
    """
    first, last = indptr[start], indptr[end]
    total = int((last - first).sum())
    if scratch is None:
        out = [np.empty(total + extra, dtype=array.dtype) for array in arrays]
    else:
        out = [scratch.get(name, total + extra, array.dtype.type) for name, array in zip(names, arrays, strict=True)]
    if total >= ENTRIES_PER_SLICE_MIN * start.size:
        bounds = list(zip(first.tolist(), last.tolist(), strict=True))
        for array, result in zip(arrays, out, strict=True):
            np.concatenate([array[f:l] for f, l in bounds], out=result[:total])
    else:
        entries = concatenated_ranges(first, last - first)
        for array, result in zip(arrays, out, strict=True):
            np.take(array, entries, out=result[:total], mode="clip")
    return out


def _depths(nxt: IntArray) -> IntArray:
    """(K,) number of next-steps from each node to the end of its route (0 at goals and dead ends), by pointer doubling."""
    count = nxt.size
    depth = (nxt >= 0).astype(np.int64)
    jump = np.where(nxt >= 0, nxt, np.arange(count))
    done = nxt < 0
    while not np.all(done[jump]):
        depth = depth + np.where(done[jump], 0, depth[jump])
        jump = jump[jump]
    return depth
