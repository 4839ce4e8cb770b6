"""The prepares and gracefully-prepares relations between motion policies.

docs/method.md §5.4: policy Φ1 *gracefully prepares* Φ2 (Φ1 ≽g Φ2) when

(i)   the goal domain of Φ1 lies in the start domain of Φ2, ``G1 ⊂ S2``;
(ii)  the primitives join gracefully: at the junction the position state
      ``[x, y, x', y']``, the acceleration ``[x'', y'']`` and the shape state
      ``[roll, pitch, roll', pitch']`` of σ1's end equal those of σ2's start;
(iii) the tracking laws join: ``K1(t_f) = K2(0)``.

(i) alone is the ordinary *prepares* relation of sequential composition.

A policy contributes what these tests need through a :class:`JunctionData`.
The scalar predicates take two of them; the array versions
(:func:`junction_match`, :func:`gains_match`, :func:`goals_in_starts`, and the
pairwise :func:`gracefully_prepares_pairs` on a :class:`JunctionArrays` stack)
evaluate the same conditions for many candidate pairs at once, for the graph
builder.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.policies.ellipsoid import Ellipsoid, containment, containment_batch
from ballbotnav.policies.settings import JunctionTolerance
from ballbotnav.types import FloatArray, frozen_array

JUNCTION_COLUMNS = (
    "x", "y", "vx", "vy", "ax", "ay", "roll", "pitch", "roll_rate", "pitch_rate",
)
"""Ordering of a junction vector: position state, acceleration, shape state."""

GAIN_SHAPE = (2, 4)


def _vector(value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    return frozen_array(value, shape=shape, name=f"junction {name}", finite=True)


@dataclasses.dataclass(frozen=True, eq=False)
class JunctionData:
    """What a policy contributes at its two ends to the composition tests.

    Attributes
    ----------
    start_state, end_state : ndarray, shape (4,)
        Primitive position state ``[x, y, x', y']`` at t = 0 and t = t_f (m, m/s).
    start_acceleration, end_acceleration : ndarray, shape (2,)
        ``[x'', y'']`` at t = 0 and t = t_f (m/s²).
    start_shape, end_shape : ndarray, shape (4,)
        Shape state ``[roll, pitch, roll', pitch']`` at t = 0 and t = t_f (rad, rad/s).
    start_gain, end_gain : ndarray, shape (2, 4)
        Tracking gain ``K(0)`` and ``K(t_f)``.
    start_domain, goal_domain : Ellipsoid
        4D start domain ``S = D(0)`` and goal domain ``G = D(t_f)``.
    """

    start_state: FloatArray
    end_state: FloatArray
    start_acceleration: FloatArray
    end_acceleration: FloatArray
    start_shape: FloatArray
    end_shape: FloatArray
    start_gain: FloatArray
    end_gain: FloatArray
    start_domain: Ellipsoid
    goal_domain: Ellipsoid

    def __post_init__(self) -> None:
        for name, shape in (
            ("start_state", (4,)), ("end_state", (4,)),
            ("start_acceleration", (2,)), ("end_acceleration", (2,)),
            ("start_shape", (4,)), ("end_shape", (4,)),
            ("start_gain", GAIN_SHAPE), ("end_gain", GAIN_SHAPE),
        ):
            object.__setattr__(self, name, _vector(getattr(self, name), shape, name))
        for name in ("start_domain", "goal_domain"):
            domain = getattr(self, name)
            if not isinstance(domain, Ellipsoid) or domain.dim != 4:
                raise ValueError(f"junction {name} must be a 4D Ellipsoid, got {domain!r}")

    @property
    def start_vector(self) -> FloatArray:
        """(10,) start junction vector in the order of :data:`JUNCTION_COLUMNS`."""
        return np.concatenate([self.start_state, self.start_acceleration, self.start_shape])

    @property
    def end_vector(self) -> FloatArray:
        """(10,) end junction vector in the order of :data:`JUNCTION_COLUMNS`."""
        return np.concatenate([self.end_state, self.end_acceleration, self.end_shape])


@dataclasses.dataclass(frozen=True, eq=False)
class JunctionCheck:
    """The three conditions for one ordered pair, with the measured mismatches.

    Attributes
    ----------
    containment_margin : float
        ``1 - max level of S2 over G1`` (>= -tol: condition (i) holds).
    mismatch : ndarray, shape (10,)
        ``|end_vector(Φ1) - start_vector(Φ2)|`` per :data:`JUNCTION_COLUMNS`.
    gain_mismatch : float
        ``max |K1(t_f) - K2(0)|``.
    goal_in_start, primitives_join, gains_join : bool
        Conditions (i), (ii), (iii).
    """

    containment_margin: float
    mismatch: FloatArray
    gain_mismatch: float
    goal_in_start: bool
    primitives_join: bool
    gains_join: bool

    @property
    def prepares(self) -> bool:
        """Condition (i): Φ1 prepares Φ2."""
        return self.goal_in_start

    @property
    def gracefully_prepares(self) -> bool:
        """All three conditions: Φ1 gracefully prepares Φ2."""
        return self.goal_in_start and self.primitives_join and self.gains_join

    def failures(self) -> tuple[str, ...]:
        """Names of the failed conditions (empty when Φ1 ≽g Φ2)."""
        names = ("goal_in_start", "primitives_join", "gains_join")
        return tuple(name for name in names if not getattr(self, name))


def check_junction(
    first: JunctionData, second: JunctionData, tolerance: JunctionTolerance | None = None
) -> JunctionCheck:
    """Evaluate all three composition conditions for Φ1 = ``first`` → Φ2 = ``second``."""
    tol = tolerance or JunctionTolerance()
    margin = containment(second.start_domain, first.goal_domain).margin
    mismatch = np.abs(first.end_vector - second.start_vector)
    gain_mismatch = float(np.max(np.abs(first.end_gain - second.start_gain)))
    return JunctionCheck(
        containment_margin=margin,
        mismatch=mismatch,
        gain_mismatch=gain_mismatch,
        goal_in_start=bool(margin >= -tol.containment),
        primitives_join=bool(np.all(mismatch <= tol.vector())),
        gains_join=bool(gain_mismatch <= tol.gain),
    )


def goal_in_start(first: JunctionData, second: JunctionData, tolerance: JunctionTolerance | None = None) -> bool:
    """Condition (i): ``G1 ⊂ S2``, by the exact containment test."""
    tol = tolerance or JunctionTolerance()
    return containment(second.start_domain, first.goal_domain).holds(tol.containment)


def primitives_join(first: JunctionData, second: JunctionData, tolerance: JunctionTolerance | None = None) -> bool:
    """Condition (ii): position, velocity, acceleration and shape state continuous at the junction."""
    tol = tolerance or JunctionTolerance()
    return bool(np.all(np.abs(first.end_vector - second.start_vector) <= tol.vector()))


def gains_join(first: JunctionData, second: JunctionData, tolerance: JunctionTolerance | None = None) -> bool:
    """Condition (iii): ``K1(t_f) = K2(0)`` entry by entry."""
    tol = tolerance or JunctionTolerance()
    return bool(np.max(np.abs(first.end_gain - second.start_gain)) <= tol.gain)


def prepares(first: JunctionData, second: JunctionData, tolerance: JunctionTolerance | None = None) -> bool:
    """Φ1 prepares Φ2: condition (i) only."""
    return goal_in_start(first, second, tolerance)


def gracefully_prepares(
    first: JunctionData, second: JunctionData, tolerance: JunctionTolerance | None = None
) -> bool:
    """Φ1 ≽g Φ2: conditions (i), (ii) and (iii). Cheap tests first."""
    return (
        primitives_join(first, second, tolerance)
        and gains_join(first, second, tolerance)
        and goal_in_start(first, second, tolerance)
    )


# ====================================================================== array versions
def junction_match(end_states: ArrayLike, start_states: ArrayLike, tol: ArrayLike) -> np.ndarray:
    """(m,) whether ``|end - start| <= tol`` in every component.

    Parameters
    ----------
    end_states, start_states : array_like, shape (m, k)
        Junction quantities of the first and second policy of each pair (e.g.
        junction vectors in :data:`JUNCTION_COLUMNS` order, or any sub-block).
    tol : float or array_like, shape (k,)
        Tolerance per component (see :meth:`JunctionTolerance.vector`).
    """
    end = np.asarray(end_states, dtype=float)
    start = np.asarray(start_states, dtype=float)
    if end.shape != start.shape or end.ndim != 2:
        raise ValueError(f"junction states must both be (m, k), got {end.shape} and {start.shape}")
    return np.all(np.abs(end - start) <= np.asarray(tol, dtype=float), axis=1)


def gains_match(end_gains: ArrayLike, start_gains: ArrayLike, tol: float = 1e-9) -> np.ndarray:
    """(m,) whether ``max |K1(t_f) - K2(0)| <= tol`` for gains of shape (m, 2, 4)."""
    end = np.asarray(end_gains, dtype=float)
    start = np.asarray(start_gains, dtype=float)
    if end.shape != start.shape or end.shape[1:] != GAIN_SHAPE:
        raise ValueError(f"gains must both be (m, 2, 4), got {end.shape} and {start.shape}")
    return np.all(np.abs(end - start) <= tol, axis=(1, 2))


def goals_in_starts(
    goal_shapes: ArrayLike,
    goal_centers: ArrayLike,
    start_shapes: ArrayLike,
    start_centers: ArrayLike,
    tol: float = 1e-9,
) -> np.ndarray:
    """(m,) condition (i) for m pairs: goal ellipsoid (m, 4, 4)/(m, 4) inside start ellipsoid."""
    batch = containment_batch(start_shapes, start_centers, goal_shapes, goal_centers)
    return batch.holds(tol)


@dataclasses.dataclass(frozen=True, eq=False)
class JunctionArrays:
    """:class:`JunctionData` of N policies stacked into arrays, for pairwise tests.

    Attributes
    ----------
    start_vectors, end_vectors : ndarray, shape (N, 10)
        Junction vectors (:data:`JUNCTION_COLUMNS`) at t = 0 and t = t_f.
    start_gains, end_gains : ndarray, shape (N, 2, 4)
    start_shapes, goal_shapes : ndarray, shape (N, 4, 4)
        Shape matrices of the start and goal domains.
    start_centers, goal_centers : ndarray, shape (N, 4)
        Their centres.
    """

    start_vectors: FloatArray
    end_vectors: FloatArray
    start_gains: FloatArray
    end_gains: FloatArray
    start_shapes: FloatArray
    start_centers: FloatArray
    goal_shapes: FloatArray
    goal_centers: FloatArray

    def __post_init__(self) -> None:
        count = np.asarray(self.start_vectors).shape[0]
        expected = {
            "start_vectors": (count, 10), "end_vectors": (count, 10),
            "start_gains": (count,) + GAIN_SHAPE, "end_gains": (count,) + GAIN_SHAPE,
            "start_shapes": (count, 4, 4), "goal_shapes": (count, 4, 4),
            "start_centers": (count, 4), "goal_centers": (count, 4),
        }
        for name, shape in expected.items():
            array = np.array(getattr(self, name), dtype=float)
            if array.shape != shape:
                raise ValueError(f"JunctionArrays.{name} must have shape {shape}, got {array.shape}")
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return int(self.start_vectors.shape[0])

    @classmethod
    def from_junctions(cls, junctions: Sequence[JunctionData]) -> JunctionArrays:
        """Stack the junction data of a sequence of policies (in that order)."""
        items = list(junctions)

        def stack(getter: Callable[[JunctionData], FloatArray], shape: tuple[int, ...]) -> FloatArray:
            return np.array([getter(j) for j in items], dtype=float).reshape((len(items),) + shape)

        return cls(
            start_vectors=stack(lambda j: j.start_vector, (10,)),
            end_vectors=stack(lambda j: j.end_vector, (10,)),
            start_gains=stack(lambda j: j.start_gain, GAIN_SHAPE),
            end_gains=stack(lambda j: j.end_gain, GAIN_SHAPE),
            start_shapes=stack(lambda j: j.start_domain.shape, (4, 4)),
            start_centers=stack(lambda j: j.start_domain.center, (4,)),
            goal_shapes=stack(lambda j: j.goal_domain.shape, (4, 4)),
            goal_centers=stack(lambda j: j.goal_domain.center, (4,)),
        )


def _pair_indices(data: JunctionArrays, first: ArrayLike, second: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    i = np.asarray(first, dtype=np.intp)
    j = np.asarray(second, dtype=np.intp)
    if i.shape != j.shape or i.ndim != 1:
        raise ValueError(f"pair indices must be two (m,) arrays, got {i.shape} and {j.shape}")
    n = len(data)
    if i.size and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n):
        raise ValueError(f"pair indices must lie in 0..{n - 1}")
    return i, j


def prepares_pairs(
    data: JunctionArrays, first: ArrayLike, second: ArrayLike, tolerance: JunctionTolerance | None = None
) -> np.ndarray:
    """(m,) whether policy ``first[k]`` prepares policy ``second[k]`` (condition (i))."""
    tol = tolerance or JunctionTolerance()
    i, j = _pair_indices(data, first, second)
    return goals_in_starts(
        data.goal_shapes[i], data.goal_centers[i], data.start_shapes[j], data.start_centers[j], tol.containment
    )


def gracefully_prepares_pairs(
    data: JunctionArrays, first: ArrayLike, second: ArrayLike, tolerance: JunctionTolerance | None = None
) -> np.ndarray:
    """(m,) whether policy ``first[k]`` gracefully prepares policy ``second[k]``.

    The junction and gain tests run on all pairs; the containment test only on
    the pairs that pass them.
    """
    tol = tolerance or JunctionTolerance()
    i, j = _pair_indices(data, first, second)
    ok = junction_match(data.end_vectors[i], data.start_vectors[j], tol.vector())
    ok &= gains_match(data.end_gains[i], data.start_gains[j], tol.gain)
    k = np.flatnonzero(ok)
    if k.size:
        ok[k] = goals_in_starts(
            data.goal_shapes[i[k]], data.goal_centers[i[k]],
            data.start_shapes[j[k]], data.start_centers[j[k]], tol.containment,
        )
    return ok
