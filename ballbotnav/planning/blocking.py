"""Which library instances a dynamic obstacle blocks, for all instances at once.

**Blocking.** A library instance executed from time ``t`` occupies, as far as
the verification guarantees, its swept outer domain ``D'(t)`` grown by the
robot's footprint. :class:`BlockingIndex` bounds that region by an
axis-aligned box per instance (the XY extent of every sampled ``D'(t)``, one
box per template, translated to the instance's grid point, grown by the
footprint radius) and calls the instance *blocked* at time ``t`` when an
:class:`~ballbotnav.maps.obstacles.Obstacle` comes within reach of that
box while the instance would run: during ``[t, t + T_k]`` a moving disc
sweeps a capsule, so the test is the distance from the box to the segment
the obstacle's centre travels in that window against the disc's radius (for
a box obstacle, the instance box grown by the obstacle's half sizes against
the segment). The box bound is conservative: it blocks every instance whose
true sweep meets the obstacle, and some whose sweep only comes near it. A
*standstill* time extends the window past the instance's end, for a robot
that balances where the instance leaves it (its successor blocked).

**Index.** Instances are bucketed by grid point into square cells of
:data:`BUCKET_M`; a query visits only the buckets an obstacle's sweep can
reach and tests the instances there with array operations (no loop over
instances).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray
from ballbotnav.maps.obstacles import Obstacle, clearance, segment_box_distance
from ballbotnav.policies.trim_domain import planar_quarter_turn
from ballbotnav.types import FloatArray

BUCKET_M = 1.0
"""Side of the square buckets of the blocking index (m)."""


def template_boxes(library: Library) -> tuple[FloatArray, FloatArray]:
    """XY bounding boxes ``lo, hi`` (T, 2) of every template's swept ``D'(t)``, relative to its grid point."""
    count = len(library.policies)
    lo, hi = np.empty((count, 2)), np.empty((count, 2))
    for k, policy in enumerate(library.policies.policies):  # once per palette policy, not per instance
        half = np.sqrt(np.diagonal(np.linalg.inv(policy.outer_P), axis1=1, axis2=2)[:, :2])
        lo[k] = np.min(policy.center[:, :2] - half, axis=0)
        hi[k] = np.max(policy.center[:, :2] + half, axis=0)
    corners = np.stack(
        [lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi, np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1
    )  # (P, 4, 2)
    turned = np.stack([corners @ planar_quarter_turn(k).T for k in range(4)], axis=1)  # (P, 4 turns, 4, 2)
    return turned.min(axis=2).reshape(-1, 2), turned.max(axis=2).reshape(-1, 2)


@dataclasses.dataclass(frozen=True, eq=False)
class BlockingIndex:
    """Which library instances an obstacle blocks (module docstring), for all instances at once.

    Attributes
    ----------
    lo, hi : ndarray (K, 2)
        Each instance's box: its swept ``D'(t)`` grown by ``footprint_radius_m`` (m).
    duration_s : ndarray (K,)
        Each instance's duration (s).
    order : ndarray (K,) int64
        Instances sorted by bucket.
    bucket_start : ndarray (B + 1,) int64
        ``order[bucket_start[b]:bucket_start[b + 1]]`` are the instances of bucket ``b``.
    """

    lo: FloatArray
    hi: FloatArray
    duration_s: FloatArray
    footprint_radius_m: float
    origin_xy: tuple[float, float]
    shape: tuple[int, int]
    order: IntArray
    bucket_start: IntArray
    reach_m: FloatArray

    @classmethod
    def build(cls, library: Library, footprint_radius_m: float) -> BlockingIndex:
        """The index of ``library``'s instances with the robot's footprint radius (m)."""
        tlo, thi = template_boxes(library)
        template = library.template
        origin = library.origin
        radius = float(footprint_radius_m)
        lo = origin + tlo[template] - radius
        hi = origin + thi[template] + radius
        first = np.floor(origin.min(axis=0, initial=0.0) / BUCKET_M) if len(library) else np.zeros(2)
        cell = np.floor(origin / BUCKET_M).astype(np.int64) - first.astype(np.int64)
        shape = tuple(int(v) for v in (cell.max(axis=0, initial=0) + 1)) if len(library) else (1, 1)
        key = cell[:, 1] * shape[0] + cell[:, 0]
        order = np.argsort(key, kind="stable").astype(np.int64)
        bucket_start = np.searchsorted(key[order], np.arange(shape[0] * shape[1] + 1)).astype(np.int64)
        reach = np.maximum(np.max(-tlo, axis=0, initial=0.0), np.max(thi, axis=0, initial=0.0)) + radius
        return cls(
            lo=lo, hi=hi, duration_s=np.asarray(library.duration_s, dtype=float), footprint_radius_m=radius,
            origin_xy=(float(first[0]) * BUCKET_M, float(first[1]) * BUCKET_M), shape=(shape[0], shape[1]),
            order=order, bucket_start=bucket_start, reach_m=reach,
        )

    def _candidates(self, lo: FloatArray, hi: FloatArray) -> IntArray:
        """Instances whose grid point lies in a bucket that a box [lo, hi] grown by the largest reach meets."""
        first = np.floor((lo - self.reach_m - np.asarray(self.origin_xy)) / BUCKET_M).astype(np.int64)
        last = np.floor((hi + self.reach_m - np.asarray(self.origin_xy)) / BUCKET_M).astype(np.int64)
        first = np.maximum(first, 0)
        last = np.minimum(last, np.asarray(self.shape) - 1)
        if np.any(last < first):
            return np.zeros(0, dtype=np.int64)
        rows = np.arange(first[1], last[1] + 1)
        starts = self.bucket_start[rows * self.shape[0] + first[0]]
        ends = self.bucket_start[rows * self.shape[0] + last[0] + 1]
        counts = ends - starts
        if counts.sum() == 0:
            return np.zeros(0, dtype=np.int64)
        # the buckets of one row are contiguous in the order: one slice per row
        offsets = np.repeat(starts - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
        return self.order[np.arange(counts.sum()) + offsets]

    def blocked_by(self, obstacle: Obstacle, time_s: float, standstill_s: float = 0.0) -> IntArray:
        """Instances (increasing ids) that ``obstacle`` blocks if started at ``time_s``.

        With ``standstill_s`` the window of each instance runs that much past
        its end: a robot whose next instance is blocked balances where this one
        left it, and must not stand in a moving obstacle's way meanwhile.
        """
        extra = max(float(standstill_s), 0.0)
        horizon = float(np.max(self.duration_s, initial=0.0)) + extra
        a_all, b_all, present = obstacle.window(time_s, horizon)
        if not present:
            return np.zeros(0, dtype=np.int64)
        ends = obstacle.center_at(np.array([float(a_all), float(b_all)]))
        half = np.asarray(obstacle.half_size)
        candidates = self._candidates(ends.min(axis=0) - half, ends.max(axis=0) + half)
        if candidates.size == 0:
            return candidates
        a, b, live = obstacle.window(time_s, self.duration_s[candidates] + extra)
        candidates, a, b = candidates[live], a[live], b[live]
        p, q = obstacle.center_at(a), obstacle.center_at(b)
        lo, hi = self.lo[candidates], self.hi[candidates]
        if obstacle.box:
            hit = segment_box_distance(p, q, lo - half, hi + half) <= 0.0
        else:
            hit = segment_box_distance(p, q, lo, hi) <= half[0]
        return np.sort(candidates[hit])

    def blocked(self, obstacles: Sequence[Obstacle], time_s: float, standstill_s: float = 0.0) -> np.ndarray:
        """(K,) bool: the instances any of ``obstacles`` blocks if started at ``time_s`` (see :meth:`blocked_by`)."""
        mask = np.zeros(self.duration_s.size, dtype=bool)
        for obstacle in obstacles:  # a handful of obstacles; every instance test is vectorised
            mask[self.blocked_by(obstacle, time_s, standstill_s)] = True
        return mask

    def footprint_hits(self, obstacles: Sequence[Obstacle], xy: FloatArray, time_s: float) -> bool:
        """Whether the robot's footprint at ``xy`` overlaps any obstacle present at ``time_s``."""
        return bool(clearance(obstacles, np.array([time_s]), np.asarray(xy, dtype=float))[0] < self.footprint_radius_m)
