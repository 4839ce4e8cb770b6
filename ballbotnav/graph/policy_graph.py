"""The policy graph itself: the library's instances linked by a relation, in CSR form.

:func:`~ballbotnav.graph.build.build_graph` makes it (the ``graph``
stage); planning, the artifacts and the figures only read it, and import this
module without the graph construction. :mod:`~ballbotnav.graph.build`
re-exports :class:`PolicyGraph`. :class:`JunctionGraph` is the same graph
factored through junction states, built by
:func:`~ballbotnav.graph.junction.build_junction_graph`.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
import scipy.sparse

from ballbotnav.graph.settings import Relation
from ballbotnav.library.templates import IntArray
from ballbotnav.types import FloatArray, frozen_array

Criterion = Literal["duration", "distance"]


def _readonly_view(values: np.ndarray, dtype: type) -> np.ndarray:
    """A read-only view of ``values`` as ``dtype`` (copied only if the dtype differs)."""
    array = np.asarray(values)
    if array.dtype != dtype:
        if (
            array.size
            and np.issubdtype(dtype, np.integer)
            and np.issubdtype(array.dtype, np.integer)
        ):
            info = np.iinfo(dtype)
            if array.min() < info.min or array.max() > info.max:
                raise ValueError(
                    f"graph array values do not fit in {np.dtype(dtype).name}"
                )
    return frozen_array(array, dtype, copy=False)


@dataclasses.dataclass(frozen=True, eq=False)
class PolicyGraph:
    """A directed graph over the K library instances, in CSR form.

    Attributes
    ----------
    indptr : ndarray (K + 1,) int64
        Edges of node ``i`` are ``indices[indptr[i]:indptr[i + 1]]``.
    indices : ndarray (E,) int32
        To-node of each edge, increasing within a row.
    relation : {"gracefully_prepares", "prepares"}
    node_duration_s : ndarray (K,)
        Duration of each node's policy (s): the edge weight of the time criterion.
    node_length_m : ndarray (K,)
        XY path length of each node's primitive (m): the weight of the distance criterion.
    """

    indptr: IntArray
    indices: IntArray
    relation: Relation
    node_duration_s: FloatArray
    node_length_m: FloatArray

    def __post_init__(self) -> None:
        indptr = _readonly_view(self.indptr, np.int64)
        indices = _readonly_view(self.indices, np.int32)
        count = indptr.size - 1
        if (
            indptr.ndim != 1
            or count < 0
            or indptr[0] != 0
            or np.any(np.diff(indptr) < 0)
        ):
            raise ValueError("graph indptr must start at 0 and never decrease")
        if indptr[-1] != indices.size:
            raise ValueError(
                f"graph indptr ends at {indptr[-1]} but there are {indices.size} edges"
            )
        if indices.size and (indices.min() < 0 or indices.max() >= count):
            raise ValueError(f"graph edge targets must lie in 0..{count - 1}")
        if self.relation not in ("gracefully_prepares", "prepares"):
            raise ValueError(
                f"graph relation must be gracefully_prepares or prepares, got {self.relation!r}"
            )
        if count >= 2**31:
            raise ValueError(f"graph has {count} nodes; at most 2^31 - 1 are supported")
        for name in ("node_duration_s", "node_length_m"):
            values = _readonly_view(getattr(self, name), np.float64)
            if values.shape != (count,):
                raise ValueError(
                    f"graph {name} must have shape ({count},), got {values.shape}"
                )
            object.__setattr__(self, name, values)
        object.__setattr__(self, "indptr", indptr)
        object.__setattr__(self, "indices", indices)

    @property
    def nodes(self) -> int:
        """Number of nodes K."""
        return int(self.indptr.size - 1)

    @property
    def edges(self) -> int:
        """Number of edges E."""
        return int(self.indices.size)

    def sources(self) -> IntArray:
        """(E,) from-node of each edge."""
        return np.repeat(np.arange(self.nodes, dtype=np.int32), np.diff(self.indptr))

    def successors(self, node: int) -> IntArray:
        """To-nodes of the edges leaving ``node``."""
        return self.indices[self.indptr[node] : self.indptr[node + 1]]

    def edge_weights(self, criterion: Criterion = "duration") -> FloatArray:
        """(E,) weight of each edge: the from-node's duration (s) or path length (m)."""
        if criterion == "duration":
            return np.repeat(self.node_duration_s, np.diff(self.indptr))
        if criterion == "distance":
            return np.repeat(self.node_length_m, np.diff(self.indptr))
        raise ValueError(
            f"criterion must be 'duration' or 'distance', got {criterion!r}"
        )

    def csr(self, criterion: Criterion | None = None) -> scipy.sparse.csr_matrix:
        """The adjacency as a ``scipy.sparse.csr_matrix`` (K, K).

        With a criterion the entries are :meth:`edge_weights` (explicit zeros
        are kept: a rest trim has length 0); without one they are 1.
        """
        data = (
            np.ones(self.edges) if criterion is None else self.edge_weights(criterion)
        )
        return scipy.sparse.csr_matrix(
            (data, self.indices, self.indptr), shape=(self.nodes, self.nodes)
        )

    def edge_array(self) -> IntArray:
        """(E, 2) ``[from, to]`` of every edge, in CSR order."""
        return np.stack([self.sources(), self.indices], axis=1)


@dataclasses.dataclass(frozen=True, eq=False)
class JunctionGraph:
    """A library's (gracefully) prepares graph through junction states (:mod:`~ballbotnav.graph.junction`).

    Attributes
    ----------
    graph : PolicyGraph
        CSR over ``instances + states`` nodes: rows ``0..K-1`` the instances,
        ``K..K+S-1`` the junction states (cost 0).
    instances : int
        Number of library instances K.
    state_class : ndarray (S,) int64
        Start class of each state (of a chain state: its largest rung's).
    state_member : ndarray (S,) int64
        One instance of each state (its start state is every member's).
    successor_template, successor_class : ndarray (M,) int64
        The template-level successors: template ``successor_template[m]``
        prepares the templates of start class ``successor_class[m]`` placed
        ``successor_offset[m]`` grid steps away (before the look-up of which
        grid points hold one).
    successor_offset : ndarray (M, 2) int64
    member_states : int
        States ``0 .. member_states - 1`` lead to their member instances;
        the others are chain states, leading to states (all of them when not given).
    """

    graph: PolicyGraph
    instances: int
    state_class: IntArray
    state_member: IntArray
    successor_template: IntArray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    successor_class: IntArray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    successor_offset: IntArray = dataclasses.field(default_factory=lambda: np.zeros((0, 2), np.int64), repr=False)
    member_states: int = -1

    def __post_init__(self) -> None:
        if self.member_states < 0:
            object.__setattr__(self, "member_states", int(self.state_class.size))
        states = int(np.asarray(self.state_class).size)
        if self.graph.nodes != self.instances + states:
            raise ValueError(
                f"the junction graph has {self.graph.nodes} nodes, but its {self.instances} instances and "
                f"{states} states make {self.instances + states}"
            )
        if np.asarray(self.state_member).shape != (states,):
            raise ValueError(f"state_member has {np.asarray(self.state_member).size} entries for {states} states")
        member = np.asarray(self.state_member)
        if member.size and (member.min() < 0 or member.max() >= self.instances):
            raise ValueError(f"state_member holds instances outside 0..{self.instances - 1}")
        if not 0 <= self.member_states <= states:
            raise ValueError(f"member_states {self.member_states} is not within 0..{states}")

    @property
    def states(self) -> int:
        """Number of junction states S."""
        return int(self.state_class.size)

    @property
    def nodes(self) -> int:
        """Number of policy nodes: the library's instances K (the states are not policies)."""
        return self.instances

    @property
    def edges(self) -> int:
        """Edges stored (instance → state, state → instance, and direct instance edges)."""
        return self.graph.edges

    @property
    def relation(self) -> str:
        """The relation of the factored graph."""
        return self.graph.relation

    def instance_successors(self, node: int) -> IntArray:
        """Instances that instance ``node`` prepares (the explicit graph's row), increasing."""
        out: list[np.ndarray] = []
        frontier = self.graph.successors(int(node)).astype(np.int64)
        while frontier.size:
            out.append(frontier[frontier < self.instances])
            states = frontier[frontier >= self.instances]
            frontier = (
                np.concatenate([self.graph.successors(int(s)) for s in states]).astype(np.int64)
                if states.size else states
            )
        return np.unique(np.concatenate(out)) if out else np.zeros(0, dtype=np.int64)

    def has_edges(self, sources: IntArray, targets: IntArray) -> np.ndarray:
        """(n,) bool: whether instance ``sources[i]`` prepares instance ``targets[i]`` (an explicit edge).

        Without expanding the graph: a pair is an edge when the target is a
        direct successor of the source, or a successor of a state that the
        source's state successors lead to (through chain states). Each step
        is a binary search in the sorted CSR keys ``row * N + column``,
        so a building's graph, whose explicit form would not fit in memory,
        can be checked edge by edge (``ballbotnav check tree.h5``).
        """
        g, k = self.graph, self.instances
        sources = np.asarray(sources, dtype=np.int64).reshape(-1)
        targets = np.asarray(targets, dtype=np.int64).reshape(-1)
        if sources.shape != targets.shape:
            raise ValueError(f"{sources.size} sources but {targets.size} targets")
        indptr, indices = np.asarray(g.indptr, dtype=np.int64), np.asarray(g.indices, dtype=np.int64)
        width = np.int64(g.nodes)
        keys = g.sources().astype(np.int64) * width + indices  # sorted: rows ascending, columns sorted in a row

        def stored(rows: IntArray, columns: IntArray) -> np.ndarray:
            query = rows * width + columns
            at = np.minimum(np.searchsorted(keys, query), max(keys.size - 1, 0))
            return (keys[at] == query) if keys.size else np.zeros(query.size, dtype=bool)

        def expand(pair: IntArray, node: IntArray) -> tuple[IntArray, IntArray]:
            counts = indptr[node + 1] - indptr[node]
            return np.repeat(pair, counts), indices[concatenated_ranges(indptr[node], counts)]

        found = stored(sources, targets)  # direct instance edges
        pair, node = expand(np.arange(sources.size, dtype=np.int64), sources)
        for _ in range(self.states + 1):  # chains of states are as deep as the ladder's rungs
            keep = (node >= k) & ~found[pair]  # the states reached, for the pairs not yet found
            pair, node = pair[keep], node[keep]
            if pair.size == 0:
                break
            found[pair[stored(node, targets[pair])]] = True  # the target among the state's successors
            pair, node = expand(pair, node)
        return found

    def _blocks(self) -> tuple[scipy.sparse.csr_matrix, scipy.sparse.csr_matrix, scipy.sparse.csr_matrix]:
        """The CSR split into (instance rows, state rows to instances, state rows to states), 0/1 entries."""
        g, k = self.graph, self.instances
        full = scipy.sparse.csr_matrix(
            (np.ones(g.edges, dtype=np.int64), g.indices, g.indptr), shape=(g.nodes, g.nodes)
        )
        return full[:k], full[k:, :k], full[k:, k:]

    def _state_reach(self) -> scipy.sparse.csr_matrix:
        """(S, K) 0/1: the instances each state leads to (through chain states)."""
        _, members, chain = self._blocks()
        reach = members.copy()
        for _ in range(self.states + 1):  # a DAG: stable after its depth (the ladder's rungs)
            grown = (members + chain @ reach).tocsr()
            grown.data[:] = 1
            if grown.nnz == reach.nnz:
                break
            reach = grown
        return reach

    def explicit(self) -> PolicyGraph:
        """The explicit graph over the K instances (what :func:`~ballbotnav.graph.build.build_graph` gives).

        Sparse products of the instance rows with the states' reach; meant for
        small libraries (GraphML export, figures, tests).
        """
        g, k = self.graph, self.instances
        rows, _, _ = self._blocks()
        product = (rows[:, :k] + rows[:, k:] @ self._state_reach()).tocsr()
        product.sort_indices()
        return PolicyGraph(
            indptr=product.indptr.astype(np.int64),
            indices=product.indices.astype(np.int32),
            relation=g.relation,
            node_duration_s=g.node_duration_s[:k],
            node_length_m=g.node_length_m[:k],
        )

    def explicit_edge_count(self) -> int:
        """Edges of the explicit graph, without building it: per instance edge, the instances its target leads to."""
        return int(self.explicit_out_degree().sum())

    def explicit_out_degree(self) -> IntArray:
        """(K,) each instance's edges in the explicit graph, without building it."""
        g, k = self.graph, self.instances
        _, members, chain = self._blocks()
        own = np.asarray(members.sum(axis=1)).reshape(-1)
        count = own.copy()
        for _ in range(self.states + 1):
            grown = own + chain @ count
            if np.array_equal(grown, count):
                break
            count = grown
        targets = g.indices[: g.indptr[k]].astype(np.int64)
        per_edge = np.where(targets >= k, count[np.maximum(targets - k, 0)], 1)
        rows = g.sources()[: g.indptr[k]]
        return np.bincount(rows, weights=per_edge, minlength=k).astype(np.int64)


def concatenated_ranges(first: IntArray, counts: IntArray) -> IntArray:
    """``concatenate([arange(f, f + c) for f, c in zip(first, counts)])``, vectorised (CSR rows' entry positions)."""
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    shift = np.asarray(first, dtype=np.int64) - (np.cumsum(counts) - counts)
    return np.arange(total, dtype=np.int64) + np.repeat(shift, counts)
