"""The single-goal tree on a junction graph, with a Dijkstra over its junction states only.

In a :class:`~ballbotnav.navigation.policy_graph.JunctionGraph` without direct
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

from ballbotnav.navigation.policy_graph import JunctionGraph
from ballbotnav.navigation.templates import IntArray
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
        state_of = np.empty(k, dtype=np.int32)
        sizes = np.diff(g.indptr[k:])
        state_of[g.indices[g.indptr[k] :]] = np.repeat(np.arange(s, dtype=np.int32), sizes)
        edges = int(g.indptr[k])
        # transpose the instance rows (instance -> target state) with a counting sort: row = target, column = instance
        instance_rows = scipy.sparse.csr_matrix(
            (np.ones(edges, dtype=np.int8), g.indices[:edges] - np.int32(k), g.indptr[: k + 1]), shape=(k, s)
        )
        by_target = instance_rows.tocsc()
        del instance_rows
        instance = by_target.indices
        weight = np.asarray(node_cost, dtype=float)[instance]
        matrix = scipy.sparse.csr_matrix((weight, state_of[instance], by_target.indptr), shape=(s, s))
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
        degree = np.diff(g.indptr[: k + 1])
        target = g.indices[: g.indptr[k]]
        edge_cost = state_cost[target - k]
        has = degree > 0
        starts = g.indptr[:k][has]
        best = np.full(k, np.inf)
        best[has] = np.minimum.reduceat(edge_cost, starts) if starts.size else best[has]
        cost = self.node_cost + best
        cost[sources] = 0.0
        # the first target edge of each row that attains the row's minimum
        row = np.repeat(np.arange(k, dtype=np.int32), degree)
        attains = (edge_cost == best[row]) & np.isfinite(edge_cost)
        first_edge = np.full(k, -1, dtype=np.int64)
        hits = np.flatnonzero(attains)
        first_edge[row[hits[::-1]]] = hits[::-1]
        # the cheapest member (lowest id on ties) of every state
        member = g.indices[g.indptr[k] :]  # grouped by state, increasing within each
        member_cost = cost[member]
        state_starts = g.indptr[k:-1] - g.indptr[k]
        lowest = np.minimum.reduceat(member_cost, state_starts) if member.size else np.zeros(0)
        member_state = np.repeat(np.arange(self.junction.states), np.diff(g.indptr[k:]))
        first = np.flatnonzero(member_cost == lowest[member_state])[::-1]
        leader = np.full(self.junction.states, -1, dtype=np.int64)
        leader[member_state[first]] = member[first]
        nxt = np.full(k, -1, dtype=np.int64)
        reach = first_edge >= 0
        nxt[reach] = leader[target[first_edge[reach]] - k]
        nxt[sources] = -1
        cost[~np.isfinite(cost)] = np.inf
        nxt[~np.isfinite(cost)] = -1
        return cost, nxt
