"""Straight segments on an occupancy grid: sampled points, and whether a segment stays in free cells.

Approach moves (``planning.approach``) and the planner's legs into and out of
the library (a start or goal that no verified domain holds) test the same
segments the same way: sampled at half-cell steps on the map inflated by the
footprint, every sample in a free cell.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.types import FloatArray

IntArray = NDArray[np.int64]

SAMPLE_CELLS = 0.5
"""A segment is sampled every this many cells: a footprint-inflated obstacle (at least one cell) is never stepped over."""


def segment_samples(start: FloatArray, ends: FloatArray, spacing_m: float) -> tuple[FloatArray, IntArray]:
    """The points sampled on segments from ``start`` (2,) to each of ``ends`` (n, 2), all at once.

    Segment ``k`` gets ``max(2, ceil(length / spacing_m) + 1)`` evenly spaced
    points, computed as :func:`numpy.linspace` computes them (bit for bit:
    ``i * (delta / div) + start``, or ``(i / div) * delta + start`` when a
    step component is zero, and the end point exactly), so a batched map
    query answers as one query per segment would.

    Returns
    -------
    points : ndarray (m, 2)
        The samples, segment after segment.
    first : ndarray (n,) int64
        Index of each segment's first sample in ``points``.
    """
    origin = np.asarray(start, dtype=float).reshape(2)
    targets = np.asarray(ends, dtype=float).reshape(-1, 2)
    delta = targets - origin
    length = np.hypot(delta[:, 0], delta[:, 1])
    steps = np.maximum(2, np.ceil(length / spacing_m).astype(np.int64) + 1)
    first = np.concatenate([[0], np.cumsum(steps)[:-1]]).astype(np.int64)
    owner = np.repeat(np.arange(steps.size), steps)
    index = (np.arange(int(steps.sum())) - first[owner]).astype(float)[:, None]
    div = (steps - 1).astype(float)[:, None]
    step = delta / div
    zero = np.any(step == 0.0, axis=1)[owner, None]
    points = np.where(zero, (index / div[owner]) * delta[owner], index * step[owner]) + origin
    points[first + steps - 1] = targets  # the end point exactly, as linspace sets it
    return points, first


def segments_free(occupancy: OccupancyMap, start: FloatArray, ends: FloatArray) -> np.ndarray:
    """(n,) whether each straight segment from ``start`` (2,) to ``ends`` (n, 2) lies in free cells of ``occupancy``.

    Sampled every :data:`SAMPLE_CELLS` cells (:func:`segment_samples`), in one
    map query; cells outside the map are not free.
    """
    ends = np.asarray(ends, dtype=float).reshape(-1, 2)
    if ends.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    points, first = segment_samples(start, ends, SAMPLE_CELLS * occupancy.resolution_m)
    return np.logical_and.reduceat(occupancy.is_free(points), first)
