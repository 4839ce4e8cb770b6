"""Dynamic obstacles: discs and boxes that appear, move at constant velocity and disappear.

An :class:`Obstacle` is a disc (radius ``r``) or an axis-aligned box (half
sizes ``[hx, hy]``) that appears at ``appear_s`` at ``center``, moves at a
constant ``velocity`` and disappears at ``disappear_s``. The text form
(``--obstacle``, :meth:`Obstacle.parse`) is ``T0:X,Y:SIZE[:VX,VY[:T1]]``
with SIZE a radius ``R`` or a box ``WxH`` (full width and height, m). What
an obstacle blocks in a library is :mod:`ballbotnav.planning.blocking`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Sequence

import numpy as np

from ballbotnav.types import FloatArray

_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
_PAIR = rf"({_NUMBER}),({_NUMBER})"
_SPEC = re.compile(
    rf"^({_NUMBER}):{_PAIR}:(?:({_NUMBER})x({_NUMBER})|({_NUMBER}))(?::{_PAIR}(?::({_NUMBER}))?)?$"
)


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """A disc or axis-aligned box that appears, moves at constant velocity and disappears.

    Attributes
    ----------
    center : tuple[float, float]
        Centre at ``appear_s`` (m).
    half_size : tuple[float, float]
        ``(r, r)`` for a disc, ``(hx, hy)`` for a box (m, > 0).
    box : bool
        True for a box, False for a disc.
    appear_s, disappear_s : float
        When it is there (s, ``appear_s < disappear_s``; ``disappear_s`` may be inf).
    velocity : tuple[float, float]
        Constant velocity while it is there (m/s).
    """

    center: tuple[float, float]
    half_size: tuple[float, float]
    box: bool = False
    appear_s: float = 0.0
    disappear_s: float = math.inf
    velocity: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        center = tuple(float(v) for v in self.center)
        half = tuple(float(v) for v in self.half_size)
        velocity = tuple(float(v) for v in self.velocity)
        if len(center) != 2 or len(half) != 2 or len(velocity) != 2:
            raise ValueError("an obstacle's centre, size and velocity need two entries each")
        if not all(math.isfinite(v) for v in (*center, *velocity)):
            raise ValueError(f"obstacle centre {list(center)} and velocity {list(velocity)} must be finite")
        if not all(math.isfinite(v) and v > 0.0 for v in half):
            raise ValueError(f"obstacle size must be finite and > 0, got {list(half)}")
        if not self.box and half[0] != half[1]:
            raise ValueError("a disc obstacle has one radius")
        appear, disappear = float(self.appear_s), float(self.disappear_s)
        if not math.isfinite(appear) or appear < 0.0 or math.isnan(disappear) or not disappear > appear:
            raise ValueError(f"obstacle times must satisfy 0 <= appear ({appear:g}) < disappear ({disappear:g})")
        for name, value in (("center", center), ("half_size", half), ("velocity", velocity)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "appear_s", appear)
        object.__setattr__(self, "disappear_s", disappear)

    @classmethod
    def disc(cls, center: tuple[float, float], radius: float, **kwargs: object) -> Obstacle:
        """A disc of ``radius`` (m)."""
        return cls(center=center, half_size=(radius, radius), box=False, **kwargs)  # type: ignore[arg-type]

    @classmethod
    def parse(cls, text: str) -> Obstacle:
        """An obstacle from ``T0:X,Y:R[:VX,VY[:T1]]`` (a disc) or ``T0:X,Y:WxH[:VX,VY[:T1]]`` (a box).

        Raises
        ------
        ValueError
            With a one-line message naming the text, if it does not match or a value is out of range.
        """
        match = _SPEC.match(str(text).strip())
        if match is None:
            raise ValueError(f"obstacle {text!r}: expected T0:X,Y:R or T0:X,Y:WxH, then optionally :VX,VY and :T1")
        t0, x, y, width, height, radius, vx, vy, t1 = match.groups()
        try:
            if radius is not None:
                half, box = (float(radius), float(radius)), False
            else:
                half, box = (float(width) / 2.0, float(height) / 2.0), True
            return cls(
                center=(float(x), float(y)),
                half_size=half,
                box=box,
                appear_s=float(t0),
                disappear_s=math.inf if t1 is None else float(t1),
                velocity=(0.0, 0.0) if vx is None else (float(vx), float(vy)),
            )
        except ValueError as exc:
            raise ValueError(f"obstacle {text!r}: {exc}") from None

    @property
    def radius_m(self) -> float:
        """Radius of the smallest disc about the centre that holds the obstacle (m)."""
        return float(np.hypot(*self.half_size)) if self.box else float(self.half_size[0])

    def active(self, t: float) -> bool:
        """Whether the obstacle is there at time ``t``."""
        return self.appear_s <= t < self.disappear_s

    def center_at(self, t: float | FloatArray) -> FloatArray:
        """Centre (…, 2) at time(s) ``t`` (extrapolated outside its window)."""
        dt = np.asarray(t, dtype=float)[..., None] - self.appear_s
        return np.asarray(self.center) + dt * np.asarray(self.velocity)

    def window(self, start_s: float, duration_s: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """Time windows ``[a, b]`` (K,) of ``[start_s, start_s + duration_s] ∩ [appear, disappear)``, and which are non-empty."""
        a = np.maximum(start_s, self.appear_s)
        b = np.minimum(start_s + np.asarray(duration_s, dtype=float), self.disappear_s)
        a = np.broadcast_to(a, np.shape(b)).astype(float)
        return a, b, (a <= b) & (a < self.disappear_s)


@dataclasses.dataclass(frozen=True, eq=False)
class ObstacleLog:
    """The obstacles a robot perceived during a run: one row per perceived obstacle per tick.

    Attributes
    ----------
    time_s : ndarray (n,)
        Robot clock of the tick (s), non-decreasing.
    center : ndarray (n, 2)
        Centre then (m).
    half_size : ndarray (n, 2)
        ``(r, r)`` for a disc, ``(hx, hy)`` for a box (m).
    box : ndarray (n,) of bool
    velocity : ndarray (n, 2)
        Perceived velocity (m/s).
    """

    time_s: FloatArray
    center: FloatArray
    half_size: FloatArray
    box: np.ndarray
    velocity: FloatArray

    def __post_init__(self) -> None:
        count = np.asarray(self.time_s).size
        for name, tail, dtype in (("time_s", (), float), ("center", (2,), float), ("half_size", (2,), float),
                                  ("box", (), bool), ("velocity", (2,), float)):
            value = np.array(getattr(self, name), dtype=dtype).reshape((count, *tail))
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if np.any(np.diff(self.time_s) < 0.0):
            raise ValueError("obstacle log rows must be in time order")
        times, first = np.unique(self.time_s, return_index=True)  # rows in tick order: one block per tick
        object.__setattr__(self, "_times", times)
        object.__setattr__(self, "_block", np.append(first, count))

    @classmethod
    def collect(cls, ticks: Sequence[tuple[float, Sequence[Obstacle]]]) -> ObstacleLog:
        """The log of ``(time_s, obstacles perceived then)`` per tick."""
        rows = [(t, o) for t, seen in ticks for o in seen]
        return cls(
            time_s=[t for t, _ in rows],
            center=[o.center for _, o in rows],
            half_size=[o.half_size for _, o in rows],
            box=[o.box for _, o in rows],
            velocity=[o.velocity for _, o in rows],
        )

    def __len__(self) -> int:
        return int(self.time_s.size)

    def times(self) -> FloatArray:
        """The distinct tick times with at least one obstacle (s)."""
        return self._times  # type: ignore[attr-defined,no-any-return]

    def at(self, time_s: float) -> list[Obstacle]:
        """The obstacles perceived at the last logged tick at or before ``time_s`` (empty if none)."""
        times = self.times()
        index = int(np.searchsorted(times, time_s, side="right")) - 1
        if index < 0:
            return []
        rows = range(int(self._block[index]), int(self._block[index + 1]))  # type: ignore[attr-defined]
        return [
            Obstacle(center=tuple(self.center[k]), half_size=tuple(self.half_size[k]), box=bool(self.box[k]),
                     appear_s=max(float(times[index]), 0.0), velocity=tuple(self.velocity[k]))
            for k in rows
        ]


def perceive(
    script: Sequence[Obstacle], time_s: float, xy: FloatArray, range_m: float | None = None
) -> list[tuple[int, Obstacle]]:
    """The obstacles of ``script`` a robot at ``xy`` perceives at ``time_s``, as ``(index in script, as seen)``.

    An obstacle is perceived while it is there (:meth:`Obstacle.active`) and,
    with a ``range_m``, while its nearest point is within that distance of
    ``xy``. It is seen as a perception system reports it: its centre now,
    ``appear_s = time_s`` (the time of the observation), its velocity, and no
    known end (``disappear_s`` infinite). Both the simulator and the robot
    emulator perceive with this function.
    """
    seen = []
    for index, obstacle in enumerate(script):  # a handful per run
        if not obstacle.active(time_s):
            continue
        center = obstacle.center_at(time_s)
        if range_m is not None:
            half = np.asarray(obstacle.half_size)
            if float(box_distance(np.asarray(xy, dtype=float), center - half, center + half)) > range_m:
                continue
        seen.append((index, dataclasses.replace(
            obstacle, center=(float(center[0]), float(center[1])), appear_s=float(time_s), disappear_s=math.inf
        )))
    return seen


def box_distance(points: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Euclidean distance (…) of points (…, 2) to boxes [lo, hi] (…, 2) (0 inside)."""
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.hypot(gap[..., 0], gap[..., 1])


def segment_box_distance(a: FloatArray, b: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Distance (K,) between segments ``a``–``b`` (K, 2) and boxes ``[lo, hi]`` (K, 2), exactly.

    Zero where the segment meets the box (a slab clip of the segment's
    parameter interval); otherwise the closest points of a segment and a
    convex polygon that do not meet include an end point of the segment or a
    corner of the polygon, so the distance is the least of the end points'
    distances to the box and the corners' distances to the segment.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    lo, hi = np.broadcast_to(lo, a.shape), np.broadcast_to(hi, a.shape)
    step = b - a
    enter, leave = np.zeros(a.shape[0]), np.ones(a.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(2):
            d = step[:, axis]
            t1, t2 = (lo[:, axis] - a[:, axis]) / d, (hi[:, axis] - a[:, axis]) / d
            parallel = d == 0.0
            inside = (a[:, axis] >= lo[:, axis]) & (a[:, axis] <= hi[:, axis])
            enter = np.where(parallel, np.where(inside, enter, np.inf), np.maximum(enter, np.minimum(t1, t2)))
            leave = np.where(parallel, np.where(inside, leave, -np.inf), np.minimum(leave, np.maximum(t1, t2)))
    meets = enter <= leave
    best = np.minimum(box_distance(a, lo, hi), box_distance(b, lo, hi))
    length2 = np.einsum("ij,ij->i", step, step)
    for cx, cy in ((lo[:, 0], lo[:, 1]), (hi[:, 0], lo[:, 1]), (hi[:, 0], hi[:, 1]), (lo[:, 0], hi[:, 1])):
        corner = np.stack([cx, cy], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(length2 > 0.0, np.einsum("ij,ij->i", corner - a, step) / length2, 0.0)
        closest = a + np.clip(u, 0.0, 1.0)[:, None] * step
        best = np.minimum(best, np.hypot(*(corner - closest).T))
    return np.where(meets, 0.0, best)


def clearance(obstacles: Sequence[Obstacle], time_s: FloatArray, xy: FloatArray) -> FloatArray:
    """(N,) distance from points ``xy`` (N, 2) at times ``time_s`` (N,) to the nearest obstacle present then.

    Zero inside an obstacle, inf where none is present. A robot of footprint
    radius ``r`` at ``xy`` collides where the clearance is below ``r``.
    """
    t = np.asarray(time_s, dtype=float).reshape(-1)
    points = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.full(t.size, np.inf)
    for obstacle in obstacles:  # a handful; every tick at once
        present = (t >= obstacle.appear_s) & (t < obstacle.disappear_s)
        if not present.any():
            continue
        center = obstacle.center_at(t[present])
        half = np.asarray(obstacle.half_size)
        if obstacle.box:
            gap = box_distance(points[present], center - half, center + half)
        else:
            gap = np.maximum(np.hypot(*(points[present] - center).T) - half[0], 0.0)
        out[present] = np.minimum(out[present], gap)
    return out
