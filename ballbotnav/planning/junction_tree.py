"""The single-goal tree on a junction graph, with a Dijkstra over its junction states only.

In a :class:`~ballbotnav.graph.policy_graph.JunctionGraph` without direct
instance edges, an instance ``j`` is entered only from its own junction state
``V(j)`` and leaves only to its target states, at its cost ``w_j``. So the
instances can be contracted into edges ``V(j) → T`` of weight ``w_j``, one per
target ``T`` of ``j``: the *state graph*, with one node per junction state (a
tenth of the instances on a nine-rung ladder) and one edge per (instance,
target). A multi-source Dijkstra over its reversed edges, from the states of
the goal instances, gives every state's cost-to-go; then, for every instance,

* ``cost(j) = w_j + min_T cost(T)`` over its targets (0 at a goal instance),
* ``next(j)`` = the cheapest member of its cheapest target (lowest id on ties),

each a vectorised gather. A state's cost is the least cost of its members,
computed with the same float additions, so ``cost(j) = w_j + cost(next(j))``
holds exactly and the costs equal those of a Dijkstra on the instance graph
(tested). :class:`StateTree` keeps the reversed state graph, built once per
library, for any number of goals.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse
from scipy.sparse.csgraph import dijkstra

from ballbotnav.graph.policy_graph import JunctionGraph
from ballbotnav.library.templates import IntArray
from ballbotnav.types import FloatArray


@dataclasses.dataclass(frozen=True, eq=False)
class StateTree:
    """The reversed state graph of a junction graph and what turns state costs into instance trees.

    Attributes
    ----------
    junction : JunctionGraph
        The graph (without direct instance edges).
    node_cost : ndarray (K,)
        Cost of each instance (s or m).
    state_of : ndarray (K,) int32
        Junction state (0..S-1) each instance belongs to.
    reversed_graph : scipy.sparse.csr_matrix (S, S)
        Row = target state, column = the state of an instance that targets it, weight that instance's cost.
    """

    junction: JunctionGraph
    node_cost: FloatArray
    state_of: IntArray
    reversed_graph: scipy.sparse.csr_matrix

    @staticmethod
    def applies(junction: JunctionGraph) -> bool:
        """Whether every instance edge goes to a junction state (no direct instance edges)."""
        g, k = junction.graph, junction.instances
        return bool(np.all(g.indices[: g.indptr[k]] >= k))

    @classmethod
    def build(cls, junction: JunctionGraph, node_cost: FloatArray) -> StateTree:
        """The state graph of ``junction`` weighted by the instance costs ``node_cost`` (K,).

        Raises
        ------
        ValueError
            If the graph has direct instance edges (:meth:`applies` is False).
        """
        if not cls.applies(junction):
            raise ValueError("the junction graph has direct instance edges; plan on its instance graph")
        g, k, s = junction.graph, junction.instances, junction.states
        v = junction.member_states
        state_of = np.empty(k, dtype=np.int32)
        sizes = np.diff(g.indptr[k : k + v + 1])
        state_of[g.indices[g.indptr[k] : g.indptr[k + v]]] = np.repeat(np.arange(v, dtype=np.int32), sizes)
        # source rows: the instances (cost w_j, from their member state) and the chain states (cost 0)
        inst_edges = int(g.indptr[k])
        chain_ptr = g.indptr[k + v :] - g.indptr[k + v] + inst_edges
        indptr = np.concatenate([g.indptr[:k], chain_ptr])
        targets = np.concatenate([g.indices[:inst_edges], g.indices[g.indptr[k + v] :]]) - np.int32(k)
        edges = int(targets.size)
        index = np.int32 if edges < 2**31 else np.int64  # int32 index arrays keep scipy from copying to int64
        sources = scipy.sparse.csr_matrix(
            (np.ones(edges, dtype=np.int8), targets, indptr.astype(index)), shape=(k + s - v, s)
        )
        del targets
        by_target = sources.tocsc()  # a counting sort: row = target state, column = source row
        del sources
        row = by_target.indices
        is_instance = row < k
        weight = np.where(is_instance, np.asarray(node_cost, dtype=float)[np.minimum(row, k - 1)], 0.0)
        column = np.where(is_instance, state_of[np.minimum(row, k - 1)], row - np.int32(k) + np.int32(v))
        matrix = scipy.sparse.csr_matrix((weight, column.astype(index), by_target.indptr), shape=(s, s))
        state_of.setflags(write=False)
        return cls(junction=junction, node_cost=np.asarray(node_cost[:k], dtype=float), state_of=state_of,
                   reversed_graph=matrix)

    def tree(self, sources: IntArray) -> tuple[FloatArray, IntArray]:
        """Cost-to-go (K,) and next instance (K,) towards the goal instances ``sources`` (-1: goal or unreachable)."""
        g, k = self.junction.graph, self.junction.instances
        sources = np.unique(np.asarray(sources, dtype=np.int64))
        state_cost = np.asarray(
            dijkstra(self.reversed_graph, directed=True, indices=np.unique(self.state_of[sources]), min_only=True),
            dtype=float,
        )
        indices = g.indices
        # per instance: its cheapest target (first on ties), in passes over the row slots (no E-sized temporaries)
        target_cost = lambda at: state_cost[indices[at] - k]  # noqa: E731
        cost, first_edge = row_minimum(g.indptr[:k], g.indptr[1 : k + 1], target_cost)
        cost += self.node_cost  # w_j + its cheapest target's cost (in place: one K-sized array less)
        cost[sources] = 0.0
        # per member state: its cheapest member (lowest id on ties)
        v, s = self.junction.member_states, self.junction.states
        member_cost = lambda at: cost[indices[at]]  # noqa: E731
        _, first_member = row_minimum(g.indptr[k : k + v], g.indptr[k + 1 : k + v + 1], member_cost)
        leader = np.full(s, -1, dtype=np.int64)
        leader[:v] = np.where(first_member >= 0, indices[np.maximum(first_member, 0)], -1)
        leader[v:] = leader[_resolve_chains(g, k, v, s, state_cost)]
        nxt = np.full(k, -1, dtype=np.int64)
        reach = np.flatnonzero(first_edge >= 0)
        nxt[reach] = leader[indices[first_edge[reach]] - k]
        del reach, first_edge, leader
        nxt[sources] = -1
        unreachable = ~np.isfinite(cost)
        cost[unreachable] = np.inf
        nxt[unreachable] = -1
        return cost, nxt


def _resolve_chains(graph, k: int, v: int, s: int, state_cost: FloatArray) -> IntArray:  # noqa: ANN001
    """(S - V,) the member state each chain state's cost comes from (its first successor of equal cost, followed)."""
    chain = np.arange(v, s)
    if chain.size == 0:
        return chain
    start, stop = graph.indptr[k + v : k + s], graph.indptr[k + v + 1 : k + s + 1]
    pick = np.full(chain.size, -1, dtype=np.int64)
    for slot in (1, 0):  # a chain state has at most two successors: its member state, then the next chain state
        has = stop - start > slot
        succ = graph.indices[start[has] + slot].astype(np.int64) - k
        equal = state_cost[succ] == state_cost[chain[has]]
        idx = np.flatnonzero(has)[equal]
        pick[idx] = succ[equal]
    resolved = pick.copy()
    for _ in range(s - v):  # follow chain successors until a member state: at most the ladder's rungs
        up = resolved >= v
        if not np.any(up):
            break
        resolved[up] = pick[resolved[up] - v]
    return np.where(resolved >= 0, resolved, 0)


ROW_CHUNK = 1 << 21
"""Rows of a CSR block handled at once by :func:`row_minimum` (bounds its temporaries)."""


def row_minimum(start: IntArray, stop: IntArray, value) -> tuple[FloatArray, IntArray]:  # noqa: ANN001
    """Per row ``start..stop`` of a CSR: the least ``value(position)`` (inf if empty) and its first position (-1).

    The rows are consecutive (``stop[i] == start[i + 1]``); they are done in
    chunks of :data:`ROW_CHUNK` rows, each one gather and one
    ``minimum.reduceat``, so nothing as large as the edge list is allocated.
    A row whose values are all inf has position -1, as an empty row.
    """
    rows = start.size
    best = np.full(rows, np.inf)
    where = np.full(rows, -1, dtype=np.int64)
    for r0 in range(0, rows, ROW_CHUNK):
        r1 = min(r0 + ROW_CHUNK, rows)
        lo, hi = int(start[r0]), int(stop[r1 - 1])
        if hi <= lo:
            continue
        counts = (stop[r0:r1] - start[r0:r1]).astype(np.int64)
        some = np.flatnonzero(counts)
        begin = (start[r0:r1][some] - lo).astype(np.int64)
        got = np.asarray(value(np.arange(lo, hi)), dtype=float)
        if counts.max() == 1:  # one entry per row that has one (an instance's single target)
            least, first = got, begin
        else:
            least = np.minimum.reduceat(got, begin)
            # the first position of each row's least value: the first match at or after the row's start
            at = np.flatnonzero(got == np.repeat(least, counts[some]))
            first = at[np.searchsorted(at, begin)]
        del got
        finite = np.isfinite(least)
        rows_some = some + r0
        best[rows_some] = least
        where[rows_some[finite]] = first[finite] + lo
    return best, where
