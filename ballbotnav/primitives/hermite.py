"""Piecewise quintic Hermite trajectories: the representation of the shape planner.

Each configuration variable (x, y, roll, pitch) is a piecewise quintic in time
that is fixed on every mesh interval by its value, first and second derivative
at the two ends of the interval. Sharing the knot values between neighbouring
intervals makes the trajectory C² by construction: position, velocity and
acceleration (and lean, lean rate, lean acceleration) are continuous.

The same quintic restricted to any sub-interval is again the quintic Hermite
interpolant of its own end values, so a dense sampling of (q, q', q'') that
contains the knots reproduces the planner's trajectory *exactly* everywhere by
:func:`interpolate`; this is how stored primitives are re-checked on grids
finer than the solver's.
"""

from __future__ import annotations

import numpy as np

from ballbotnav.types import FloatArray

_POWERS = np.arange(6)


def _hermite_coefficients() -> FloatArray:
    """(6, 6) matrix ``C``: basis function ``i`` is ``sum_n C[i, n] s^n`` on [0, 1].

    Basis order: value, derivative, second derivative at s = 0, then the same
    at s = 1 (derivatives in normalised time).
    """
    conditions = np.zeros((6, 6))
    for end, s in enumerate((0.0, 1.0)):
        for k in range(3):
            row = np.zeros(6)
            for n in range(k, 6):
                factor = float(np.prod(np.arange(n - k + 1, n + 1))) if k else 1.0
                row[n] = factor * s ** (n - k)
            conditions[3 * end + k] = row
    # conditions @ c = e_i  ->  c_i = inv(conditions)[:, i]
    return np.linalg.inv(conditions).T


_C = _hermite_coefficients()


def basis(s: FloatArray, derivative: int = 0) -> FloatArray:
    """Values of the six quintic Hermite basis functions (or a derivative) at ``s``.

    Parameters
    ----------
    s
        (M,) normalised times in [0, 1].
    derivative
        Order of the derivative with respect to ``s`` (0, 1, 2 or 3).

    Returns
    -------
    FloatArray
        (M, 6) matrix; column order as in :func:`_hermite_coefficients`.
    """
    s = np.asarray(s, dtype=float).reshape(-1, 1)
    coefficients = _C.copy()
    powers = _POWERS.copy()
    for _ in range(derivative):
        coefficients = coefficients[:, 1:] * powers[1:]
        powers = powers[:-1]
    return (s**powers) @ coefficients.T


def radau_iia() -> tuple[FloatArray, FloatArray]:
    """The 3-point Radau IIA nodes and weights on [0, 1] (the last node is s = 1).

    Collocating a C² quintic at these nodes is stable: the spurious third root
    of the recursion is zero. (At the 3 Gauss-Legendre points it would be -1,
    a zig-zag in the second derivative that no constraint sees.) The rule
    integrates polynomials up to degree 4 exactly.
    """
    root6 = np.sqrt(6.0)
    nodes = np.array([(4.0 - root6) / 10.0, (4.0 + root6) / 10.0, 1.0])
    weights = np.array([(16.0 - root6) / 36.0, (16.0 + root6) / 36.0, 1.0 / 9.0])
    return nodes, weights


def interpolate(
    t_knots: FloatArray,
    value: FloatArray,
    rate: FloatArray,
    acceleration: FloatArray,
    t: FloatArray,
    derivative: int = 0,
) -> FloatArray:
    """Evaluate the piecewise quintic Hermite interpolant of sampled data.

    Parameters
    ----------
    t_knots
        (K,) strictly increasing sample times (s).
    value, rate, acceleration
        (K, D) values, first and second time derivatives at ``t_knots``.
    t
        (M,) times inside ``[t_knots[0], t_knots[-1]]``.
    derivative
        0, 1, 2 or 3: which time derivative of the interpolant to return.

    Returns
    -------
    FloatArray
        (M, D) interpolated values.
    """
    t_knots = np.asarray(t_knots, dtype=float)
    t = np.asarray(t, dtype=float)
    index = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, t_knots.size - 2)
    h = np.diff(t_knots)[index]
    s = (t - t_knots[index]) / h
    weights = basis(s, derivative)  # (M, 6)
    hh = h.reshape(-1, 1)
    left = (
        np.asarray(value)[index],
        np.asarray(rate)[index] * hh,
        np.asarray(acceleration)[index] * hh**2,
    )
    right = (
        np.asarray(value)[index + 1],
        np.asarray(rate)[index + 1] * hh,
        np.asarray(acceleration)[index + 1] * hh**2,
    )
    terms = left + right
    out = sum(weights[:, [i]] * terms[i] for i in range(6))
    return out / hh**derivative
