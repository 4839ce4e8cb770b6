"""Nonic desired trajectories: the ten boundary conditions and known closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.primitives.nonic import NonicTrajectory

BC_TOL = 1e-9
"""Boundary conditions hold to this (SI units, relative to O(1) values)."""

coordinate = st.floats(-2.0, 2.0, allow_nan=False)
speed = st.floats(-0.5, 0.5, allow_nan=False)
duration = st.floats(0.5, 8.0, allow_nan=False)


@given(
    p0=st.tuples(coordinate, coordinate),
    v0=st.tuples(speed, speed),
    p1=st.tuples(coordinate, coordinate),
    v1=st.tuples(speed, speed),
    T=duration,
)
def test_five_conditions_at_each_end(p0, v0, p1, v1, T) -> None:
    nonic = NonicTrajectory.between(np.array(p0), np.array(v0), np.array(p1), np.array(v1), T)
    ends = np.array([0.0, T])
    d = nonic.derivatives(ends, 5)  # (5, 2, 2)
    np.testing.assert_allclose(d[0, 0], p0, atol=BC_TOL)
    np.testing.assert_allclose(d[0, 1], p1, atol=BC_TOL)
    np.testing.assert_allclose(d[1, 0], v0, atol=BC_TOL)
    np.testing.assert_allclose(d[1, 1], v1, atol=BC_TOL)
    # zero acceleration, jerk and snap at both ends (scaled to the trajectory's size)
    scale = 1.0 + max(map(abs, p0 + p1)) + T * max(map(abs, v0 + v1))
    for k in (2, 3, 4):
        np.testing.assert_allclose(d[k] * T**k / scale, 0.0, atol=BC_TOL)


def test_rest_to_rest_is_the_textbook_nonic() -> None:
    T, D = 2.0, 0.5
    nonic = NonicTrajectory.between(np.zeros(2), np.zeros(2), np.array([D, 0.0]), np.zeros(2), T)
    t = np.linspace(0.0, T, 101)
    s = t / T
    textbook = D * (126 * s**5 - 420 * s**6 + 540 * s**7 - 315 * s**8 + 70 * s**9)
    np.testing.assert_allclose(nonic.evaluate(t)[:, 0], textbook, atol=BC_TOL)
    np.testing.assert_allclose(nonic.evaluate(t)[:, 1], 0.0, atol=BC_TOL)


def test_constant_velocity_reduces_to_a_line() -> None:
    v = np.array([0.5, 0.25])
    T = 3.0
    nonic = NonicTrajectory.between(np.zeros(2), v, v * T, v, T)
    t = np.linspace(0.0, T, 50)
    np.testing.assert_allclose(nonic.evaluate(t), t[:, None] * v, atol=BC_TOL)
    np.testing.assert_allclose(nonic.evaluate(t, 2), 0.0, atol=BC_TOL)


def test_derivatives_match_finite_differences() -> None:
    nonic = NonicTrajectory.between(np.zeros(2), np.array([0.5, 0.0]), np.array([0.5, 1.0]), np.zeros(2), 2.0)
    t = np.linspace(0.1, 1.9, 19)
    step = 1e-5
    for k in range(1, 4):
        fd = (nonic.evaluate(t + step, k - 1) - nonic.evaluate(t - step, k - 1)) / (2 * step)
        np.testing.assert_allclose(nonic.evaluate(t, k), fd, rtol=1e-6, atol=1e-6)


def test_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="duration_s"):
        NonicTrajectory.between(np.zeros(2), np.zeros(2), np.ones(2), np.zeros(2), 0.0)
    nonic = NonicTrajectory.between(np.zeros(2), np.zeros(2), np.ones(2), np.zeros(2), 1.0)
    with pytest.raises(ValueError, match="derivative"):
        nonic.evaluate(np.zeros(1), -1)
    np.testing.assert_array_equal(nonic.evaluate(np.linspace(0, 1, 3), 10), 0.0)
    with pytest.raises(ValueError):
        nonic.coefficients[0, 0] = 1.0  # read-only
