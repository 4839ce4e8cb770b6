"""Which library instances' start domains contain a given position state.

The supervisor needs this on every domain exit ("switch to the best policy
whose start domain contains the state") and A* needs it for its start nodes.
Scanning all K start domains would cost ``O(K)`` per query; instead the query
uses the same decomposition as the library's coverage index
(:class:`~ballbotnav.library.coverage.StartIndex`): instances are grouped
by *start kind* (distinct start centre relative to the grid point and start
shape, :class:`~ballbotnav.library.coverage.StartKinds`), and for a state
``s = (p, v)`` and a kind with shape ``[[A, B], [B^T, C]]`` and centre ``c``

    level = (e_p - p*)^T A (e_p - p*) + e_v^T (C - B^T A^{-1} B) e_v,
    e = s - c - (o, 0),  p* = -A^{-1} B e_v,

so the kind can contain ``s`` only if its velocity part is at most 1, and then
only at the few grid points ``o`` in a small box around ``p - c_p - p*``.
Those points are looked up in a sorted table of (kind, grid index) keys that
also records *which* instances sit there (the coverage index only records
that some do), and tested exactly. The cost of a query is
``O(kinds + hits · log K)``, independent of the library size.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ballbotnav.library.coverage import StartKinds
from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray
from ballbotnav.types import FloatArray

LATTICE_EPS = 1e-9
"""Outward slack (in grid steps) when listing the grid points near a state."""

LEVEL_TOL = 0.0
"""A state is in a start domain when its level is at most ``1 + LEVEL_TOL``."""

_BIAS = 1 << 20
"""Offset that makes grid indices non-negative inside a key (|index| < 2^20)."""


def _keys(kind: NDArray[np.int64], lattice: NDArray[np.int64]) -> NDArray[np.int64]:
    """One int64 key per (kind, grid index): kind in the top bits, then iy and ix."""
    return (kind.astype(np.int64) << np.int64(42)) | ((lattice[..., 1] + _BIAS) << np.int64(21)) | (
        lattice[..., 0] + _BIAS
    )


@dataclasses.dataclass(frozen=True, eq=False)
class StartLookup:
    """A spatial index of a library's start domains that names the instances.

    Build with :meth:`build`; :meth:`containing` lists the instances whose
    start domain contains a state.

    Attributes
    ----------
    kinds : StartKinds
        The distinct start domains up to translation.
    spacing_m : float
        Grid spacing ``h`` of the library (m).
    keys : ndarray (n,) int64
        Sorted distinct (kind, grid index) keys of the instances.
    first : ndarray (n + 1,) int64
        Instances of key ``i`` are ``members[first[i]:first[i + 1]]``.
    members : ndarray (K,) int64
        Instance ids ordered by key, increasing within a key.
    """

    kinds: StartKinds
    spacing_m: float
    keys: NDArray[np.int64]
    first: NDArray[np.int64]
    members: NDArray[np.int64]
    _a_inv_b: FloatArray = dataclasses.field(repr=False)
    _schur: FloatArray = dataclasses.field(repr=False)
    _a_inv_diag: FloatArray = dataclasses.field(repr=False)

    @classmethod
    def build(cls, library: Library) -> StartLookup:
        """Index every instance of ``library`` by its start kind and grid point."""
        kinds = StartKinds.from_templates(library.templates)
        instance_keys = _keys(kinds.kind[library.template], library.lattice)
        order = np.argsort(instance_keys, kind="stable").astype(np.int64)
        sorted_keys = instance_keys[order]
        keys, first = np.unique(sorted_keys, return_index=True)
        bounds = np.append(first, sorted_keys.size).astype(np.int64)
        shape = kinds.shape
        a, b, c = shape[:, :2, :2], shape[:, :2, 2:], shape[:, 2:, 2:]
        a_inv = np.linalg.inv(a) if len(kinds) else np.zeros((0, 2, 2))
        a_inv_b = a_inv @ b
        schur = c - np.swapaxes(b, 1, 2) @ a_inv_b
        for array in (keys, bounds, order):
            array.setflags(write=False)
        return cls(
            kinds=kinds,
            spacing_m=float(library.grid_spacing_m),
            keys=keys,
            first=bounds,
            members=order,
            _a_inv_b=a_inv_b,
            _schur=schur,
            _a_inv_diag=np.diagonal(a_inv, axis1=1, axis2=2).copy(),
        )

    def __len__(self) -> int:
        return int(self.members.size)

    def containing(self, state: ArrayLike) -> IntArray:
        """Instances whose start domain contains a position state.

        Parameters
        ----------
        state
            (4,) ``[x, y, x', y']`` (m, m/s).

        Returns
        -------
        ndarray (n,) int64
            Instance ids, increasing.
        """
        s = np.asarray(state, dtype=float).reshape(4)
        if self.keys.size == 0 or not np.all(np.isfinite(s)):
            return np.zeros(0, dtype=np.int64)
        center = self.kinds.center
        e_v = s[2:] - center[:, 2:]
        rho = 1.0 + LEVEL_TOL - np.einsum("ki,kij,kj->k", e_v, self._schur, e_v)
        cand = np.flatnonzero(rho >= 0.0)
        if cand.size == 0:
            return np.zeros(0, dtype=np.int64)
        h = self.spacing_m
        q = s[:2] - center[cand, :2] + np.einsum("kij,kj->ki", self._a_inv_b[cand], e_v[cand])
        half = np.sqrt(rho[cand, None] * self._a_inv_diag[cand])
        lo = np.ceil((q - half) / h - LATTICE_EPS).astype(np.int64)
        hi = np.floor((q + half) / h + LATTICE_EPS).astype(np.int64)
        span = np.maximum(hi - lo + 1, 0)
        nx, ny = int(span[:, 0].max()), int(span[:, 1].max())
        if nx == 0 or ny == 0:
            return np.zeros(0, dtype=np.int64)
        ox, oy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        grid = lo[:, None, :] + np.stack([ox.ravel(), oy.ravel()], axis=1)[None, :, :]
        valid = np.all(grid <= hi[:, None, :], axis=2)
        kind_row, slot = np.nonzero(valid)
        grid = grid[kind_row, slot]
        kind = cand[kind_row]
        keys = _keys(kind, grid)
        pos = np.minimum(np.searchsorted(self.keys, keys), self.keys.size - 1)
        present = self.keys[pos] == keys
        if not np.any(present):
            return np.zeros(0, dtype=np.int64)
        kind, grid, pos = kind[present], grid[present], pos[present]
        err = s - center[kind] - np.concatenate([grid * h, np.zeros(grid.shape)], axis=1)
        inside = np.einsum("ni,nij,nj->n", err, self.kinds.shape[kind], err) <= 1.0 + LEVEL_TOL
        pos = pos[inside]
        if pos.size == 0:
            return np.zeros(0, dtype=np.int64)
        counts = self.first[pos + 1] - self.first[pos]
        starts = np.repeat(self.first[pos] - np.cumsum(counts) + counts, counts)
        found = self.members[np.arange(int(counts.sum())) + starts]
        return np.sort(found)
