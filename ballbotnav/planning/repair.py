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

The repaired costs equal a fresh multi-source Dijkstra on the graph without
the blocked nodes (tested on random blocked sets, with the next pointers
checked to realise those costs). Blocked goal nodes leave the goal set; with
every goal blocked nothing reaches the goal.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.sparse
from scipy.sparse.csgraph import depth_first_order, dijkstra

from ballbotnav.library.templates import IntArray
from ballbotnav.planning.planner import Planner, PlanTree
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
        Nodes whose cost had to be recomputed (the blocked nodes' subtrees).
    seconds : float
        Wall time of the repair (s).
    """

    tree: PlanTree | None
    blocked: np.ndarray
    affected: int
    seconds: float


@dataclasses.dataclass(frozen=True, eq=False)
class TreeRepairer:
    """Repairs one base tree for any set of blocked nodes (module docstring).

    Build it once per tree (:meth:`build`: one depth-first pass); each
    :meth:`repair` then costs time in proportion to the affected nodes and
    their edges.
    """

    planner: Planner
    base: PlanTree
    preorder: IntArray
    position: IntArray
    subtree_size: IntArray

    @classmethod
    def build(cls, planner: Planner, tree: PlanTree) -> TreeRepairer:
        """Precompute the preorder and subtree sizes of ``tree`` (a tree of ``planner``)."""
        count = tree.nodes
        root = count  # a virtual root above every goal node (and every node that cannot reach the goal)
        parent = np.where(tree.next >= 0, tree.next, root)
        links = scipy.sparse.csr_matrix(
            (np.ones(count, dtype=np.int8), (parent, np.arange(count))), shape=(count + 1, count + 1)
        )
        order = depth_first_order(links, root, directed=True, return_predecessors=False)
        preorder = np.asarray(order[1:], dtype=np.int64)  # drop the root
        position = np.empty(count, dtype=np.int64)
        position[preorder] = np.arange(count)
        size = np.ones(count, dtype=np.int64)
        depth = _depths(tree.next)
        deepest_first = np.argsort(-depth, kind="stable")
        _, level_start = np.unique(-depth[deepest_first], return_index=True)
        for nodes in np.split(deepest_first, level_start[1:]):  # one vectorised step per level, not per node
            nodes = nodes[tree.next[nodes] >= 0]
            np.add.at(size, tree.next[nodes], size[nodes])
        return cls(planner=planner, base=tree, preorder=preorder, position=position, subtree_size=size)

    def affected(self, blocked: np.ndarray) -> IntArray:
        """Nodes whose base route passes through a blocked node (the blocked ones included), increasing."""
        roots = np.flatnonzero(blocked)
        if roots.size == 0:
            return roots
        start = self.position[roots]
        end = start + self.subtree_size[roots]
        order = np.argsort(start)
        start, end = start[order], end[order]
        covered = np.concatenate([[-1], np.maximum.accumulate(end)[:-1]])
        keep = start >= covered  # drop ranges inside an earlier one
        start, end = start[keep], end[keep]
        lengths = end - start
        offsets = np.repeat(start - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
        return np.sort(self.preorder[np.arange(int(lengths.sum())) + offsets])

    def repair(self, blocked: np.ndarray) -> Repair:
        """The tree with the nodes ``blocked`` (K,) bool removed."""
        started = time.perf_counter()
        base = self.base
        blocked = np.asarray(blocked, dtype=bool).reshape(-1)
        if blocked.size != base.nodes:
            raise ValueError(f"blocked has {blocked.size} entries for a tree of {base.nodes} nodes")
        goals = base.goal_nodes[~blocked[base.goal_nodes]]
        if goals.size == 0:
            return Repair(None, blocked, base.nodes, time.perf_counter() - started)
        affected = self.affected(blocked & np.isfinite(base.cost_to_go))
        cost = np.array(base.cost_to_go, dtype=float)
        nxt = np.array(base.next, dtype=np.int64)
        cost[blocked] = np.inf
        nxt[blocked] = -1
        open_nodes = affected[~blocked[affected]]
        if open_nodes.size:
            new_cost, new_next = self._dijkstra(open_nodes, blocked, affected)
            cost[open_nodes], nxt[open_nodes] = new_cost, new_next
        goal_node = base.goal_node if not blocked[base.goal_node] else int(goals[0])
        tree = PlanTree(
            goal_node=goal_node, goal_state=base.goal_state, criterion=base.criterion, next=nxt, cost_to_go=cost,
            relation=base.relation, goal_nodes=goals,
        )
        return Repair(tree, blocked, int(affected.size), time.perf_counter() - started)

    def _dijkstra(self, nodes: IntArray, blocked: np.ndarray, affected: IntArray) -> tuple[FloatArray, IntArray]:
        """Costs and next pointers of the affected, unblocked ``nodes`` in the reduced graph."""
        base = self.base
        graph = self.planner.graph
        weight = self.planner.node_cost
        in_affected = np.zeros(base.nodes, dtype=bool)
        in_affected[affected] = True
        first, counts = graph.indptr[nodes], graph.indptr[nodes + 1] - graph.indptr[nodes]
        row_of = np.repeat(np.arange(nodes.size), counts)
        successor = graph.indices[np.arange(int(counts.sum())) + np.repeat(first - np.cumsum(counts) + counts, counts)]
        outside = ~in_affected[successor] & ~blocked[successor]
        seed = np.full(nodes.size, np.inf)
        seed_next = np.full(nodes.size, -1, dtype=np.int64)
        if np.any(outside):
            value = weight[nodes[row_of[outside]]] + base.cost_to_go[successor[outside]]
            first = np.lexsort((successor[outside], value, row_of[outside]))  # cheapest, lowest id on ties
            best_row = row_of[outside][first]
            take = np.concatenate([[True], best_row[1:] != best_row[:-1]])
            seed[best_row[take]] = value[first][take]
            seed_next[best_row[take]] = successor[outside][first][take]
        local = np.full(base.nodes, -1, dtype=np.int64)
        local[nodes] = np.arange(nodes.size)
        inside = local[successor] >= 0
        source = nodes.size  # the virtual source
        # reversed edges among the open nodes: successor -> node, weight = the node's cost
        sub_from = np.concatenate([local[successor[inside]], np.full(np.count_nonzero(np.isfinite(seed)), source)])
        sub_to = np.concatenate([row_of[inside], np.flatnonzero(np.isfinite(seed))])
        sub_weight = np.concatenate([weight[nodes[row_of[inside]]], seed[np.isfinite(seed)]])
        # one edge per (node, successor) pair and one seed per node: no duplicates to merge; zero weights stay edges
        reduced = scipy.sparse.csr_matrix((sub_weight, (sub_from, sub_to)), shape=(source + 1, source + 1))
        distance, predecessor = dijkstra(reduced, directed=True, indices=source, return_predecessors=True)
        distance = np.asarray(distance[:source], dtype=float)
        predecessor = np.asarray(predecessor[:source], dtype=np.int64)
        inner = (predecessor >= 0) & (predecessor < source)
        nxt = np.where(predecessor == source, seed_next, -1)
        nxt[inner] = nodes[predecessor[inner]]
        nxt[~np.isfinite(distance)] = -1
        return distance, nxt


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
