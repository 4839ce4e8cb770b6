"""Geometry of n-D ellipsoids: construction, levels, sampling, maps and exact shadows."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.policies.ellipsoid import Ellipsoid

LEVEL_TOL = 1e-10
"""Absolute error allowed on a level that should be exactly 1 (surface points)."""
SUPPORT_RTOL = 1e-10
"""Relative error allowed between support functions computed two ways."""
SAMPLED_SUPPORT_GAP = 0.05
"""Dense surface sampling must reach the support within this fraction of the width."""
FRACTION_TOL = 0.008
"""Monte-Carlo tolerance on a volume fraction from 20000 samples (> 4 sigma)."""


def random_ellipsoid(seed: int, dim: int, radius_range: tuple[float, float] = (0.1, 3.0)) -> Ellipsoid:
    """A random rotated ellipsoid (centre in [-1, 1]^n, radii in ``radius_range``)."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((dim, dim)))
    radii = rng.uniform(*radius_range, size=dim)
    return Ellipsoid(rng.uniform(-1.0, 1.0, dim), (q / radii**2) @ q.T)


ellipsoids = st.builds(
    random_ellipsoid, st.integers(0, 2**32 - 1), st.integers(1, 5)
)


# ---------------------------------------------------------------------- construction
def test_ball_has_given_radii_and_level() -> None:
    e = Ellipsoid.ball([1.0, 2.0, 0.0, 0.0], [0.5, 0.25, 2.0, 1.0])
    np.testing.assert_allclose(e.radii, [2.0, 1.0, 0.5, 0.25])
    assert e.level([1.5, 2.0, 0.0, 0.0]) == pytest.approx(1.0)
    assert e.level([1.0, 2.0, 0.0, 0.0]) == 0.0
    round_ball = Ellipsoid.ball(np.zeros(3), 2.0)
    np.testing.assert_allclose(round_ball.shape, np.eye(3) / 4.0)


def test_from_shape_symmetrises_and_freezes() -> None:
    p = np.array([[2.0, 0.5], [0.5 + 1e-12, 1.0]])
    e = Ellipsoid.from_shape([0.0, 0.0], p)
    np.testing.assert_array_equal(e.shape, e.shape.T)
    with pytest.raises(ValueError):
        e.shape[0, 0] = 3.0
    with pytest.raises(AttributeError):
        e.center = np.ones(2)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("center", "shape", "message"),
    [
        ([0.0, 0.0], [[1.0, 0.3], [0.0, 1.0]], "not symmetric"),
        ([0.0, 0.0], [[1.0, 2.0], [2.0, 1.0]], "not positive definite"),
        ([0.0, 0.0], [[0.0, 0.0], [0.0, 1.0]], "not positive definite"),
        ([0.0, 0.0], [[np.nan, 0.0], [0.0, 1.0]], "non-finite"),
        ([0.0, np.inf], np.eye(2), "non-finite"),
        ([0.0, 0.0, 0.0], np.eye(2), "centre has 3 entries"),
        ([0.0, 0.0], np.ones((2, 3)), "square"),
        ([], np.eye(0), "non-empty"),
    ],
)
def test_invalid_ellipsoids_raise(center, shape, message) -> None:
    with pytest.raises(ValueError, match=message):
        Ellipsoid.from_shape(center, shape)


def test_invalid_radii_raise() -> None:
    with pytest.raises(ValueError, match="radii"):
        Ellipsoid.ball([0.0, 0.0], [1.0, 0.0])


def test_from_inverse_shape_round_trip() -> None:
    e = random_ellipsoid(3, 4)
    back = Ellipsoid.from_inverse_shape(e.center, e.inverse_shape)
    np.testing.assert_allclose(back.shape, e.shape, rtol=1e-10, atol=1e-12)


# ---------------------------------------------------------------------- point queries
def test_level_and_contains_points_are_vectorised() -> None:
    e = Ellipsoid.ball(np.zeros(4), 1.0)
    points = np.zeros((3, 5, 4))
    points[..., 0] = np.linspace(0.0, 2.0, 5)
    levels = e.level(points)
    assert levels.shape == (3, 5)
    np.testing.assert_allclose(levels[0], np.linspace(0.0, 2.0, 5) ** 2)
    inside = e.contains_points(points)
    assert inside.shape == (3, 5) and inside.dtype == bool
    np.testing.assert_array_equal(inside[1], [True, True, True, False, False])


@given(ellipsoids)
def test_axis_points_are_on_surface_at_radius(e: Ellipsoid) -> None:
    points = e.axis_points()
    n = e.dim
    assert points.shape == (2 * n, n)
    np.testing.assert_allclose(e.level(points), 1.0, atol=LEVEL_TOL)
    np.testing.assert_allclose(0.5 * (points[:n] + points[n:]), np.tile(e.center, (n, 1)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(points[:n] - e.center, axis=1), e.radii, rtol=1e-12)


@given(ellipsoids, st.integers(0, 1000))
def test_surface_samples_have_level_one(e: Ellipsoid, seed: int) -> None:
    points = e.sample_surface(200, seed)
    assert points.shape == (200, e.dim)
    np.testing.assert_allclose(e.level(points), 1.0, atol=LEVEL_TOL)
    np.testing.assert_array_equal(points, e.sample_surface(200, np.random.default_rng(seed)))


@given(ellipsoids, st.integers(0, 1000))
def test_interior_samples_are_inside(e: Ellipsoid, seed: int) -> None:
    assert np.all(e.level(e.sample_interior(300, seed)) <= 1.0 + LEVEL_TOL)


@pytest.mark.parametrize("dim", [1, 2, 4])
def test_interior_samples_are_uniform_in_volume(dim: int) -> None:
    e = random_ellipsoid(11, dim)
    levels = e.level(e.sample_interior(20000, 5))
    # A fraction k^n of the volume lies inside the copy scaled by k.
    for k in (0.5, 0.8):
        assert np.mean(levels <= k**2) == pytest.approx(k**dim, abs=FRACTION_TOL)


def test_volume_known_values() -> None:
    assert Ellipsoid.ball([0.0, 0.0], [2.0, 3.0]).volume == pytest.approx(6.0 * math.pi)
    assert Ellipsoid.ball(np.zeros(3), 2.0).volume == pytest.approx(4.0 / 3.0 * math.pi * 8.0)
    assert Ellipsoid.ball(np.zeros(4), [1.0, 2.0, 0.5, 1.5]).volume == pytest.approx(math.pi**2 / 2 * 1.5)
    e = random_ellipsoid(4, 4)
    assert e.volume == pytest.approx(math.pi**2 / 2 / math.sqrt(np.linalg.det(e.shape)))


@given(ellipsoids)
def test_bounding_box_is_tight(e: Ellipsoid) -> None:
    lower, upper = e.bounding_box()
    eye = np.eye(e.dim)
    np.testing.assert_allclose(upper, e.support(eye), rtol=SUPPORT_RTOL, atol=1e-12)
    np.testing.assert_allclose(lower, -e.support(-eye), rtol=SUPPORT_RTOL, atol=1e-12)
    points = e.sample_surface(2000, 0)
    assert np.all(points >= lower - 1e-12) and np.all(points <= upper + 1e-12)


# ---------------------------------------------------------------------- new ellipsoids
@given(ellipsoids, st.floats(0.1, 10.0))
def test_scaled_multiplies_radii(e: Ellipsoid, k: float) -> None:
    s = e.scaled(k)
    np.testing.assert_allclose(s.radii, k * e.radii, rtol=1e-10)
    np.testing.assert_allclose(s.center, e.center)
    assert s.volume == pytest.approx(k**e.dim * e.volume, rel=1e-10)


def test_scaled_rejects_bad_factor() -> None:
    with pytest.raises(ValueError, match="scale factor"):
        Ellipsoid.ball([0.0], 1.0).scaled(0.0)


@given(ellipsoids)
def test_translated_moves_centre_only(e: Ellipsoid) -> None:
    offset = np.arange(e.dim, dtype=float)
    t = e.translated(offset)
    points = e.sample_surface(50, 1)
    np.testing.assert_allclose(t.level(points + offset), e.level(points), rtol=1e-10)
    with pytest.raises(ValueError, match="offset"):
        e.translated(np.zeros(e.dim + 1))


@given(ellipsoids, st.integers(0, 1000))
def test_transformed_maps_levels(e: Ellipsoid, seed: int) -> None:
    rng = np.random.default_rng(seed)
    matrix = rng.standard_normal((e.dim, e.dim)) + 2.0 * np.eye(e.dim)
    if abs(np.linalg.det(matrix)) < 1e-3:
        return
    image = e.transformed(matrix)
    points = e.sample_interior(50, rng)
    np.testing.assert_allclose(image.level(points @ matrix.T), e.level(points), rtol=1e-8, atol=1e-10)


def test_transformed_quarter_turn_rotates_position_and_velocity() -> None:
    e = Ellipsoid.ball([1.0, 0.0, 0.5, 0.0], [0.2, 0.1, 0.4, 0.3])
    r90 = np.array([[0.0, -1.0], [1.0, 0.0]])
    turn = np.kron(np.eye(2), r90)
    image = e.transformed(turn)
    np.testing.assert_allclose(image.center, [0.0, 1.0, 0.0, 0.5], atol=1e-15)
    # The x semi-axis 0.2 becomes the y semi-axis, the x' one (0.4) the y' one.
    np.testing.assert_allclose(np.sqrt(np.diag(image.inverse_shape)), [0.1, 0.2, 0.3, 0.4], rtol=1e-12)


def test_transformed_rejects_rank_deficient_map() -> None:
    e = Ellipsoid.ball(np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="full row rank"):
        e.transformed(np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="shape"):
        e.transformed(np.eye(2))


# ---------------------------------------------------------------------- shadows
def test_projection_known_answer() -> None:
    # [[a, c], [c, b]] in 2D: the shadow on x has half-width sqrt(b / (a b - c²)).
    a, b, c = 4.0, 1.0, 1.5
    e = Ellipsoid.from_shape([0.3, -0.2], [[a, c], [c, b]])
    shadow = e.project([0])
    np.testing.assert_allclose(shadow.center, [0.3])
    np.testing.assert_allclose(shadow.radii, [math.sqrt(b / (a * b - c * c))], rtol=1e-12)
    # The section through the centre (x' = 0) is narrower than the shadow.
    assert 1.0 / math.sqrt(a) < shadow.radii[0]


@given(st.integers(0, 2**32 - 1), st.sampled_from([[0, 1], [2, 3], [1, 3], [0], [3, 0, 2]]))
def test_projection_support_matches_full_support(seed: int, dims: list[int]) -> None:
    e = random_ellipsoid(seed, 4)
    shadow = e.project(dims)
    rng = np.random.default_rng(seed)
    v_sub = rng.standard_normal((20, len(dims)))
    v_full = np.zeros((20, 4))
    v_full[:, dims] = v_sub
    np.testing.assert_allclose(shadow.support(v_sub), e.support(v_full), rtol=SUPPORT_RTOL, atol=1e-12)
    np.testing.assert_allclose(
        shadow.project(range(len(dims))).shape, shadow.shape, rtol=1e-10
    )


@given(st.integers(0, 2**32 - 1))
def test_xy_footprint_by_brute_force(seed: int) -> None:
    e = random_ellipsoid(seed, 4)
    footprint = e.project([0, 1])
    points = e.sample_surface(20000, seed)
    # Every projected point lies in the footprint ...
    assert np.all(footprint.level(points[:, :2]) <= 1.0 + LEVEL_TOL)
    # ... and the projected cloud reaches the footprint's support in every direction.
    angles = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
    v = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    reached = np.max(points[:, :2] @ v.T, axis=0)
    width = footprint.support(v) + footprint.support(-v)
    assert np.all(reached <= footprint.support(v) + 1e-12)
    assert np.all(footprint.support(v) - reached <= SAMPLED_SUPPORT_GAP * width)
    # The 4D support points in those directions project onto the footprint's surface.
    v4 = np.concatenate([v, np.zeros((16, 2))], axis=1)
    pv = v4 @ e.inverse_shape
    support_points = e.center + pv / np.sqrt(np.sum(pv * v4, axis=1, keepdims=True))
    np.testing.assert_allclose(footprint.level(support_points[:, :2]), 1.0, atol=LEVEL_TOL)


def test_projection_equals_selection_transform() -> None:
    e = random_ellipsoid(8, 4)
    selection = np.eye(4)[[0, 1]]
    np.testing.assert_allclose(e.project([0, 1]).shape, e.transformed(selection).shape, rtol=1e-10)


@pytest.mark.parametrize("dims", [[], [0, 0], [4], [-1]])
def test_projection_rejects_bad_dims(dims: list[int]) -> None:
    with pytest.raises(ValueError, match="projection dims"):
        Ellipsoid.ball(np.zeros(4), 1.0).project(dims)
