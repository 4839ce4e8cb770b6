"""The single-goal tree on an explicit policy graph, with a Dijkstra over its successor sets only.

In a gracefully-prepares graph many instances have the same successors: every
instance that ends at one trim state of one grid point leads to exactly the
instances that start there. The graph's edge weight is the from-node's cost
``w_i``, so an instance's cost-to-go is ``cost(i) = w_i + C(g(i))``, where
``g(i)`` is its *successor set* (its CSR row, shared by all instances with
the same row) and ``C(g) = min over j in g of cost(j)`` — 0 when ``g`` holds a
goal node. Substituting gives a graph over the successor sets alone, with one
edge ``g → g(j)`` of weight ``w_j`` per member ``j`` of ``g``: on the
multi-scale lab 2.9 k sets and 79 k edges instead of 33 k instances and
723 k edges. A multi-source Dijkstra over its reversed edges, from the sets
that hold a goal node, gives every ``C``; then, for every instance,

* ``cost(i) = w_i + C(g(i))`` (0 at a goal node),
* ``next(i)`` = the cheapest member of ``g(i)`` (the lowest id on ties),

each a vectorised gather. Dijkstra adds the same floats in the same order as
on the instance graph (``C(g) = C(g(j)) + w_j`` along the same path), so the
costs are equal to those of a Dijkstra on the instance graph and
``cost(i) = w_i + cost(next(i))`` holds exactly (tested).

The sets are found by hashing each row (a 64-bit sum of per-node random
keys) and then *checked*, entry by entry, against the row of
their first member: a hash collision can therefore never merge two different
rows; :meth:`RowGroupTree.build` returns None then, and the planner runs
Dijkstra on the instance graph as before.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse
from scipy.sparse.csgraph import dijkstra

from ballbotnav.graph.policy_graph import PolicyGraph
from ballbotnav.library.templates import IntArray
from ballbotnav.planning.junction_tree import row_minimum
from ballbotnav.types import FloatArray

HASH_SEED = 0x5EED
"""Seed of the per-node keys of the row hash (any value: collisions are caught by the check)."""

MAX_GROUP_FRACTION = 0.5
"""Rows are grouped only if there are at most this many distinct ones per node; else the instance graph is as small."""


@dataclasses.dataclass(frozen=True, eq=False)
class RowGroupTree:
    """The successor sets of an explicit policy graph, and their reversed weighted graph.

    Attributes
    ----------
    graph : PolicyGraph
        The instance graph (row = from-node).
    node_cost : ndarray (K,)
        Cost of each instance (s or m): the weight of its out-edges.
    group_of : ndarray (K,) int32
        Successor set (0..G-1) of each instance.
    leader_rows : ndarray (G,) int64
        An instance of each set (its first): the set's members are that instance's CSR row.
    members : ndarray (M,) int64
        The members of every set, set after set (increasing within a set).
    member_ptr : ndarray (G + 1,) int64
        Set ``g``'s members are ``members[member_ptr[g]:member_ptr[g + 1]]``.
    member_groups : scipy.sparse.csr_matrix (K, G)
        Row = instance, columns = the sets it is a member of (for the sets that hold a goal node).
    reversed_graph : scipy.sparse.csr_matrix (G, G)
        Row = ``g(j)``, column = a set ``g`` holding ``j``, weight ``w_j`` (the least over such ``j``).
    """

    graph: PolicyGraph
    node_cost: FloatArray
    group_of: IntArray
    leader_rows: IntArray
    members: IntArray
    member_ptr: IntArray
    member_groups: scipy.sparse.csr_matrix
    reversed_graph: scipy.sparse.csr_matrix

    @property
    def groups(self) -> int:
        """Number of distinct successor sets G."""
        return int(self.leader_rows.size)

    @classmethod
    def build(cls, graph: PolicyGraph, node_cost: FloatArray) -> RowGroupTree | None:
        """The successor sets of ``graph`` weighted by ``node_cost`` (K,), or None if grouping does not pay.

        None when more than :data:`MAX_GROUP_FRACTION` of the rows are
        distinct, or when two different rows hashed alike (never seen; the
        instance graph then serves, exactly as without this).
        """
        k = graph.nodes
        indptr, indices = graph.indptr, graph.indices
        if k == 0 or graph.edges == 0:
            return None
        length = np.diff(indptr)
        group_of, leader = _group_rows(indptr, indices, length, k)
        groups = leader.size
        if groups > MAX_GROUP_FRACTION * k or not _rows_equal(indptr, indices, length, leader[group_of]):
            return None
        index = np.int32 if graph.edges < 2**31 else np.int64
        # the set graph: for each set g (its leader's row) and member j, an edge g -> g(j) of weight w_j
        start, stop = indptr[leader], indptr[leader + 1]
        sizes = stop - start
        slots = np.repeat(start - np.cumsum(sizes) + sizes, sizes) + np.arange(int(sizes.sum()))
        members = indices[slots].astype(np.int64)
        owner = np.repeat(np.arange(groups, dtype=np.int64), sizes)
        weight = np.asarray(node_cost, dtype=float)[members]
        target = group_of[members].astype(np.int64)
        # several members of g may lead to one set: keep the cheapest edge (scipy would add duplicates up)
        pair = target * groups + owner
        order = np.argsort(pair, kind="stable")
        pair = pair[order]
        first = np.flatnonzero(np.concatenate([[True], pair[1:] != pair[:-1]]))
        weight = np.minimum.reduceat(weight[order], first)
        target, owner = pair[first] // groups, pair[first] % groups
        row_ptr = np.concatenate([[0], np.cumsum(np.bincount(target, minlength=groups))])
        reversed_graph = scipy.sparse.csr_matrix(
            (weight, owner.astype(index), row_ptr.astype(index)), shape=(groups, groups)
        )
        member_ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        incidence = scipy.sparse.csr_matrix(
            (np.ones(members.size, dtype=np.int8), members.astype(index), member_ptr.astype(index)), shape=(groups, k)
        )
        member_groups = incidence.T.tocsr()  # row = instance, columns = the sets holding it
        for array in (group_of, leader, members, member_ptr):
            array.setflags(write=False)
        return cls(
            graph=graph, node_cost=np.asarray(node_cost, dtype=float), group_of=group_of, leader_rows=leader,
            members=members, member_ptr=member_ptr, member_groups=member_groups, reversed_graph=reversed_graph,
        )

    def tree(self, sources: IntArray) -> tuple[FloatArray, IntArray]:
        """Cost-to-go (K,) and next instance (K,) towards the goal instances ``sources`` (-1: goal or unreachable)."""
        sources = np.unique(np.asarray(sources, dtype=np.int64))
        holding = np.unique(self.member_groups[sources].indices)
        if holding.size == 0:
            set_cost = np.full(self.groups, np.inf)
        else:
            set_cost = np.asarray(
                dijkstra(self.reversed_graph, directed=True, indices=holding, min_only=True), dtype=float
            )
        cost = self.node_cost + set_cost[self.group_of]
        cost[sources] = 0.0
        members = self.members
        member_cost = lambda at: cost[members[at]]  # noqa: E731
        _, first = row_minimum(self.member_ptr[:-1], self.member_ptr[1:], member_cost)
        cheapest = np.where(first >= 0, members[np.maximum(first, 0)], -1)
        nxt = cheapest[self.group_of]
        unreachable = ~np.isfinite(cost)
        nxt[unreachable] = -1
        nxt[sources] = -1
        return cost, nxt


def _group_rows(indptr: IntArray, indices: IntArray, length: IntArray, k: int) -> tuple[IntArray, IntArray]:
    """Group id (K,) int32 of each row by a 64-bit hash, in order of first appearance, and each group's first
    row (G,). Rows of one group may still differ (a collision): :func:`_rows_equal` tells."""
    keys = np.random.default_rng(HASH_SEED).integers(0, np.iinfo(np.int64).max, size=k, dtype=np.int64)
    some = length > 0
    hashes = np.zeros(k, dtype=np.int64)
    with np.errstate(over="ignore"):  # wraps around: a sum modulo 2**64
        hashes[some] = np.add.reduceat(keys[indices], indptr[:-1][some])
    order = np.argsort(hashes, kind="stable")  # a group's rows in increasing order
    key_hash = hashes[order]
    new = np.ones(k, dtype=bool)
    new[1:] = key_hash[1:] != key_hash[:-1]
    sorted_group = np.cumsum(new) - 1
    first = order[new]  # each group's first (lowest) row, in key order
    # renumber in order of first appearance (a set's id then follows the order of its first row)
    by_first = np.argsort(first, kind="stable")
    rank = np.empty(first.size, dtype=np.int64)
    rank[by_first] = np.arange(first.size)
    group_of = np.empty(k, dtype=np.int32)
    group_of[order] = rank[sorted_group]
    return group_of, first[by_first].astype(np.int64)


def _rows_equal(indptr: IntArray, indices: IntArray, length: IntArray, leader_of: IntArray) -> bool:
    """Whether every row equals the row of its group's leader: the same length and the same entries."""
    if not np.array_equal(length, length[leader_of]):
        return False
    total = int(indptr[-1])
    index = np.int32 if total < 2**31 else np.int64  # half the memory traffic of int64 on a graph of 4 M edges
    shift = (indptr[leader_of] - indptr[:-1]).astype(index)
    partner = np.arange(total, dtype=index)
    partner += np.repeat(shift, length)
    return bool(np.array_equal(indices[:total], indices[partner]))
