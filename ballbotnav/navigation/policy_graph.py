"""The policy graph itself: the library's instances linked by a relation, in CSR form.

:func:`~ballbotnav.navigation.graph.build_graph` makes it (the ``graph``
stage); planning, the artifacts and the figures only read it, and import this
module without the graph construction. :mod:`~ballbotnav.navigation.graph`
re-exports :class:`PolicyGraph`. :class:`JunctionGraph` is the same graph
factored through junction states, built by
:func:`~ballbotnav.navigation.junction_graph.build_junction_graph`.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
import scipy.sparse

from ballbotnav.navigation.templates import IntArray
from ballbotnav.types import FloatArray

Relation = Literal["gracefully_prepares", "prepares"]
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
        array = array.astype(dtype)
    view = array.view()
    view.setflags(write=False)
    return view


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
            return self.node_duration_s[self.sources()]
        if criterion == "distance":
            return self.node_length_m[self.sources()]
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
    """A library's (gracefully) prepares graph through junction states (:mod:`~ballbotnav.navigation.junction_graph`).

    Attributes
    ----------
    graph : PolicyGraph
        CSR over ``instances + states`` nodes: rows ``0..K-1`` the instances,
        ``K..K+S-1`` the junction states (cost 0).
    instances : int
        Number of library instances K.
    state_class : ndarray (S,) int64
        Start class of each state.
    state_member : ndarray (S,) int64
        One instance of each state (its start state is every member's).
    successor_template, successor_class : ndarray (M,) int64
        The template-level successors: template ``successor_template[m]``
        prepares the templates of start class ``successor_class[m]`` placed
        ``successor_offset[m]`` grid steps away (before the look-up of which
        grid points hold one).
    successor_offset : ndarray (M, 2) int64
    """

    graph: PolicyGraph
    instances: int
    state_class: IntArray
    state_member: IntArray
    successor_template: IntArray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    successor_class: IntArray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    successor_offset: IntArray = dataclasses.field(default_factory=lambda: np.zeros((0, 2), np.int64), repr=False)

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
        first = self.graph.successors(int(node)).astype(np.int64)
        direct = first[first < self.instances]
        via = first[first >= self.instances]
        members = [self.graph.successors(int(s)) for s in via]
        return np.unique(np.concatenate([direct, *members]).astype(np.int64)) if first.size else first

    def explicit(self) -> PolicyGraph:
        """The explicit graph over the K instances (what :func:`~ballbotnav.navigation.graph.build_graph` gives).

        One sparse product of the instance rows with the state-to-member
        rows; meant for small libraries (GraphML export, tests).
        """
        g = self.graph
        k = self.instances
        nodes = g.nodes
        rows = scipy.sparse.csr_matrix(
            (np.ones(int(g.indptr[k]), dtype=np.int32), g.indices[: g.indptr[k]], g.indptr[: k + 1]), shape=(k, nodes)
        )
        hop = scipy.sparse.csr_matrix(
            (np.ones(g.edges - int(g.indptr[k]), dtype=np.int32), g.indices[g.indptr[k] :],
             g.indptr[k:] - g.indptr[k]),
            shape=(nodes - k, k),
        )
        expand = scipy.sparse.vstack([scipy.sparse.identity(k, dtype=np.int32, format="csr"), hop], format="csr")
        product = (rows @ expand).tocsr()
        product.sort_indices()
        return PolicyGraph(
            indptr=product.indptr.astype(np.int64),
            indices=product.indices.astype(np.int32),
            relation=g.relation,
            node_duration_s=g.node_duration_s[:k],
            node_length_m=g.node_length_m[:k],
        )

    def explicit_edge_count(self) -> int:
        """Edges of the explicit graph: per instance, the members of its states plus its direct edges."""
        g = self.graph
        sizes = np.diff(g.indptr)
        k = self.instances
        cols = g.indices.astype(np.int64)
        via = cols >= k
        member_count = np.zeros(g.nodes, dtype=np.int64)
        member_count[k:] = sizes[k:]
        per_edge = np.where(via, member_count[cols], 1)
        return int(per_edge[: g.indptr[k]].sum())
