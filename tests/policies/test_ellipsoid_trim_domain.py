"""Rotation-invariant trim domains and the quarter turns of the position state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.policies.ellipsoid import Ellipsoid, containment, contains
from ballbotnav.policies.trim_domain import (
    is_quarter_turn_invariant,
    planar_quarter_turn,
    quarter_turn,
    trim_coefficients,
    trim_domain,
    trim_shape,
)

MATRIX_RTOL = 1e-12
"""Relative agreement of shape matrices that should be equal."""

coefficients = st.tuples(
    st.floats(0.1, 100.0), st.floats(0.1, 100.0), st.floats(-0.99, 0.99)
).map(lambda t: (t[0], t[1], t[2] * math.sqrt(t[0] * t[1])))


def test_quarter_turn_matrices() -> None:
    np.testing.assert_array_equal(planar_quarter_turn(1), [[0.0, -1.0], [1.0, 0.0]])
    np.testing.assert_array_equal(quarter_turn(1) @ [1.0, 0.0, 0.0, 1.0], [0.0, 1.0, -1.0, 0.0])
    np.testing.assert_array_equal(quarter_turn(4), np.eye(4))
    np.testing.assert_array_equal(quarter_turn(-1), quarter_turn(3))
    for k in range(4):
        np.testing.assert_array_equal(quarter_turn(k) @ quarter_turn(1), quarter_turn(k + 1))
        np.testing.assert_array_equal(quarter_turn(k).T @ quarter_turn(k), np.eye(4))


@given(coefficients)
def test_trim_shape_is_invariant_under_all_quarter_turns(abc: tuple[float, float, float]) -> None:
    p = trim_shape(*abc)
    assert is_quarter_turn_invariant(p)
    domain = Ellipsoid(np.array([0.5, -1.0, 0.3, 0.2]), p)
    for k in range(4):
        turned = domain.transformed(quarter_turn(k))
        np.testing.assert_allclose(turned.shape, p, rtol=MATRIX_RTOL, atol=MATRIX_RTOL * np.abs(p).max())
        np.testing.assert_allclose(turned.center, quarter_turn(k) @ domain.center, atol=1e-15)


@pytest.mark.parametrize(
    "shape",
    [
        np.diag([1.0, 2.0, 1.0, 1.0]),  # x and y weighted differently
        trim_shape(2.0, 1.0, 0.5) + 0.1 * np.kron(np.eye(2), [[0.0, 1.0], [1.0, 0.0]]),  # x-y coupling
    ],
)
def test_anisotropic_shapes_are_not_invariant(shape: np.ndarray) -> None:
    assert not is_quarter_turn_invariant(shape)


def test_invariance_rejects_wrong_size() -> None:
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        is_quarter_turn_invariant(np.eye(3))


@pytest.mark.parametrize(
    "abc", [(0.0, 1.0, 0.0), (1.0, -1.0, 0.0), (1.0, 1.0, 1.0), (1.0, 4.0, -2.5), (math.nan, 1.0, 0.0)]
)
def test_trim_shape_rejects_non_positive_definite(abc: tuple[float, float, float]) -> None:
    with pytest.raises(ValueError, match="trim domain"):
        trim_shape(*abc)


@given(coefficients)
def test_trim_shape_positive_definite_exactly_when_accepted(abc: tuple[float, float, float]) -> None:
    assert np.linalg.eigvalsh(trim_shape(*abc))[0] > 0.0


@pytest.mark.parametrize("rho", [-0.8, 0.0, 0.5])
def test_trim_domain_shadows_have_the_given_radii(rho: float) -> None:
    domain = trim_domain([1.0, 2.0, 0.2, 0.0], position_radius=0.3, velocity_radius=0.15, correlation=rho)
    position = domain.project([0, 1])
    velocity = domain.project([2, 3])
    np.testing.assert_allclose(position.radii, [0.3, 0.3], rtol=1e-12)
    np.testing.assert_allclose(velocity.radii, [0.15, 0.15], rtol=1e-12)
    np.testing.assert_allclose(position.center, [1.0, 2.0])
    a, b, c = trim_coefficients(0.3, 0.15, rho)
    np.testing.assert_allclose(domain.shape, trim_shape(a, b, c))
    # Correlation of the (x, x') shadow is rho.
    inv = domain.inverse_shape
    assert inv[0, 2] / math.sqrt(inv[0, 0] * inv[2, 2]) == pytest.approx(rho, abs=1e-12)


@pytest.mark.parametrize(
    ("args", "message"),
    [((0.0, 1.0, 0.0), "radii"), ((1.0, 1.0, 1.0), "correlation"), ((1.0, math.inf, 0.0), "radii")],
)
def test_trim_coefficients_reject_bad_values(args, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        trim_coefficients(*args)


def test_trim_domain_rejects_bad_state() -> None:
    with pytest.raises(ValueError, match="position state"):
        trim_domain([0.0, 0.0], 1.0, 1.0)


@given(coefficients, st.floats(0.2, 0.9), st.integers(0, 3))
def test_goal_inside_trim_domain_survives_rotation(abc, k: float, turns: int) -> None:
    # A goal domain built strictly inside a trim domain stays inside after any
    # quarter turn of the pair: containment "by construction" holds for every orientation.
    trim = Ellipsoid(np.array([1.0, 0.0, 0.5, 0.0]), trim_shape(*abc))
    rng = np.random.default_rng(turns)
    # k (T - c) + (1 - k) (T - c) = T - c, so any shift within (1 - k)(T - c) stays inside.
    offset = (1.0 - k) * (trim.sample_interior(1, rng)[0] - trim.center)
    goal = trim.scaled(k).translated(offset)
    assert contains(trim, goal)
    before = containment(trim, goal).max_level
    turn = quarter_turn(turns)
    after = containment(trim.transformed(turn), goal.transformed(turn)).max_level
    assert after == pytest.approx(before, rel=1e-9)
    assert contains(trim.transformed(turn), goal.transformed(turn)) == contains(trim, goal)
