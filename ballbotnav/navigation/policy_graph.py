"""The policy graph itself: the library's instances linked by a relation, in CSR form.

:func:`~ballbotnav.navigation.graph.build_graph` makes it (the ``graph``
stage); planning, the artifacts and the figures only read it, and import this
module without the graph construction. :mod:`~ballbotnav.navigation.graph`
re-exports :class:`PolicyGraph`.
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
