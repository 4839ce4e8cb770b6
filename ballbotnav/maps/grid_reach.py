"""A grid planner's answer to "can these two points be joined?": connected components of the inflated map.

The baseline the scale benchmark holds the policy library to: a grid planner
that moves a disc of the footprint radius between 8-connected free cells of
the map inflated by that radius (:func:`~ballbotnav.maps.occupancy.inflate`)
connects two points exactly when their cells are free and in the same
8-connected component. One :func:`scipy.ndimage.label` call labels them all,
so any number of pairs is then answered by two look-ups each.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ballbotnav.maps.occupancy import OccupancyMap

_EIGHT = np.ones((3, 3), dtype=bool)
"""8-connectivity of the grid planner's moves."""


@dataclasses.dataclass(frozen=True, eq=False)
class GridComponents:
    """The 8-connected components of the free cells of an (inflated) map.

    Attributes
    ----------
    occupancy : OccupancyMap
        The map whose free cells were labelled (already inflated by the footprint).
    label : ndarray (rows, cols) int32
        Component of each cell, 1..count; 0 on obstacle cells.
    count : int
        Number of components.
    """

    occupancy: OccupancyMap
    label: NDArray[np.int32]
    count: int

    @classmethod
    def of(cls, inflated: OccupancyMap) -> GridComponents:
        """Label the free cells of ``inflated`` (a map already inflated by the footprint radius)."""
        from scipy import ndimage  # noqa: PLC0415 - 0.3 s to import; only the benchmark needs it

        label, count = ndimage.label(~inflated.occupied, structure=_EIGHT)
        return cls(occupancy=inflated, label=label.astype(np.int32, copy=False), count=int(count))

    def component(self, xy: ArrayLike) -> NDArray[np.int32]:
        """(n,) component of each point (n, 2) m; 0 outside the map or on an obstacle cell."""
        points = np.atleast_2d(np.asarray(xy, dtype=float))
        occupancy = self.occupancy
        cell = np.floor((points - np.asarray(occupancy.origin_xy)) / occupancy.resolution_m).astype(np.int64)
        rows, cols = occupancy.shape
        inside = (cell[:, 0] >= 0) & (cell[:, 0] < cols) & (cell[:, 1] >= 0) & (cell[:, 1] < rows)
        out = np.zeros(points.shape[0], dtype=np.int32)
        out[inside] = self.label[cell[inside, 1], cell[inside, 0]]
        return out

    def connectable(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """(n,) whether the grid planner joins each point of ``a`` (n, 2) to the same row of ``b`` (n, 2)."""
        first, second = self.component(a), self.component(b)
        return (first > 0) & (first == second)
