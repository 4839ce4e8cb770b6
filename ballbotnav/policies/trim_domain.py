"""Rotation-invariant trim domains and the 90° turns of the position state.

A trim domain (docs/method.md §5.3) is a 4D ellipsoid around a trim state whose shape
does not change when the xy-plane is turned by a multiple of 90°, so one
domain serves all four orientations of a palette policy. The canonical form
couples each position coordinate only with its own velocity:

    P = [[a I, c I],
         [c I, b I]]      on (position (x, y), velocity (x', y')),

positive definite iff ``a > 0``, ``b > 0`` and ``a b > c²``. Turning the
position state ``[x, y, x', y']`` rotates position and velocity together,
``R = blockdiag(R90^k, R90^k)``, and ``R^T P R = P`` for this form.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.policies.ellipsoid import Ellipsoid
from ballbotnav.types import FloatArray, frozen_array

INVARIANCE_RTOL = 1e-12
"""Default relative tolerance of :func:`is_quarter_turn_invariant`."""


def planar_quarter_turn(turns: int) -> FloatArray:
    """(2, 2) rotation of the plane by ``turns`` × 90° counter-clockwise, with exact 0/±1 entries."""
    c, s = ((1, 0), (0, 1), (-1, 0), (0, -1))[int(turns) % 4]
    return np.array([[c, -s], [s, c]], dtype=float)


def quarter_turn(turns: int) -> FloatArray:
    """(4, 4) map of the position state ``[x, y, x', y']`` for a turn of ``turns`` × 90°.

    Position and velocity rotate together: ``blockdiag(R, R)`` with ``R`` from
    :func:`planar_quarter_turn`. Use with :meth:`Ellipsoid.transformed`. The
    four matrices are made once and returned read-only (templates turn every
    policy many times).
    """
    return _QUARTER_TURNS[int(turns) % 4]


_QUARTER_TURNS = tuple(frozen_array(np.kron(np.eye(2), planar_quarter_turn(k)), copy=False) for k in range(4))


def trim_shape(a: float, b: float, c: float) -> FloatArray:
    """(4, 4) shape matrix ``[[a I, c I], [c I, b I]]`` of a rotation-invariant trim domain.

    Parameters
    ----------
    a : float
        Position weight (1/m²).
    b : float
        Velocity weight (s²/m²).
    c : float
        Position-velocity coupling (s/m²).

    Raises
    ------
    ValueError
        Unless ``a > 0``, ``b > 0`` and ``a b > c²`` (positive definite).
    """
    a, b, c = float(a), float(b), float(c)
    if not all(math.isfinite(v) for v in (a, b, c)):
        raise ValueError(f"trim domain coefficients must be finite, got a={a}, b={b}, c={c}")
    if not (a > 0.0 and b > 0.0 and a * b > c * c):
        raise ValueError(
            f"trim domain [[aI, cI], [cI, bI]] is not positive definite: a={a}, b={b}, c={c} "
            "(need a > 0, b > 0, a*b > c^2)"
        )
    return np.kron(np.array([[a, c], [c, b]]), np.eye(2))


def trim_coefficients(
    position_radius: float, velocity_radius: float, correlation: float = 0.0
) -> tuple[float, float, float]:
    """Coefficients ``(a, b, c)`` of the trim domain with the given shadows.

    The domain's XY footprint is a disc of radius ``position_radius`` (m) and
    its velocity shadow a disc of radius ``velocity_radius`` (m/s); in each of
    x and y the position and velocity errors have correlation
    ``correlation`` in (-1, 1) (so ``P^{-1} = [[rp² I, ρ rp rv I], [ρ rp rv I, rv² I]]``).
    """
    rp, rv, rho = float(position_radius), float(velocity_radius), float(correlation)
    if not (rp > 0.0 and rv > 0.0 and math.isfinite(rp) and math.isfinite(rv)):
        raise ValueError(
            f"trim domain radii must be finite and > 0, got position {rp} m, velocity {rv} m/s"
        )
    if not -1.0 < rho < 1.0:
        raise ValueError(f"trim domain correlation must lie in (-1, 1), got {rho}")
    det = 1.0 - rho * rho
    return 1.0 / (rp * rp * det), 1.0 / (rv * rv * det), -rho / (rp * rv * det)


def trim_domain(
    trim_state: ArrayLike,
    position_radius: float,
    velocity_radius: float,
    correlation: float = 0.0,
) -> Ellipsoid:
    """Rotation-invariant 4D trim domain centred on a trim position state.

    Parameters
    ----------
    trim_state : array_like, shape (4,)
        ``[x, y, x', y']`` of the trim (m, m/s).
    position_radius, velocity_radius, correlation
        See :func:`trim_coefficients`.
    """
    centre = np.asarray(trim_state, dtype=float)
    if centre.shape != (4,):
        raise ValueError(f"trim state must be a position state of shape (4,), got {centre.shape}")
    return Ellipsoid(centre, trim_shape(*trim_coefficients(position_radius, velocity_radius, correlation)))


def is_quarter_turn_invariant(shape: ArrayLike, rtol: float = INVARIANCE_RTOL) -> bool:
    """Whether a (4, 4) shape matrix satisfies ``R^T P R = P`` for all four 90° turns.

    ``rtol`` is relative to ``max|P|``.
    """
    p = np.asarray(shape, dtype=float)
    if p.shape != (4, 4):
        raise ValueError(f"position-state shape matrix must be (4, 4), got {p.shape}")
    scale = float(np.max(np.abs(p), initial=0.0))
    return all(
        np.max(np.abs(quarter_turn(k).T @ p @ quarter_turn(k) - p)) <= rtol * scale for k in range(4)
    )
