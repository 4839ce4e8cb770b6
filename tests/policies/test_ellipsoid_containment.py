"""Exact containment of ellipsoids: known answers, brute force, hard cases, batches."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.policies import ellipsoid as ellipsoid_module
from ballbotnav.policies.ellipsoid import (
    CONTAINMENT_TOL,
    Ellipsoid,
    containment,
    containment_batch,
    containment_margin,
    contains,
    contains_batch,
)

LEVEL_RTOL = 1e-9
"""Relative agreement of a computed maximum level with the known one."""
SURFACE_TOL = 1e-9
"""How far from level 1 a witness may be on the inner surface."""
BRUTE_SAMPLES = 4000
"""Inner-surface samples for the brute-force comparison."""


def rotation(seed: int, dim: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((dim, dim)))
    return q


def rotated(center, radii, q) -> Ellipsoid:
    radii = np.asarray(radii, dtype=float)
    return Ellipsoid(np.asarray(center, dtype=float), (q / radii**2) @ q.T)


def rotate_2d(angle: float) -> np.ndarray:
    return np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])


@st.composite
def ellipsoid_pairs(draw, near_boundary: bool = False):
    """(outer, inner) pairs in 2..4 D; ``near_boundary`` makes the answer close to 1."""
    dim = draw(st.integers(2, 4))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    outer_radii = rng.uniform(0.05, 3.0, dim)
    outer = rotated(rng.uniform(-1, 1, dim), outer_radii, rotation(seed, dim))
    if near_boundary:
        k = draw(st.floats(0.3, 1.1))
        offset = draw(st.floats(0.0, 0.3)) * outer_radii.min() * rng.standard_normal(dim)
        inner_radii = k * outer_radii * rng.uniform(0.7, 1.0, dim)
        q = rotation(seed, dim) @ _small_rotation(rng, dim, draw(st.floats(0.0, 0.3)))
        inner = rotated(outer.center + offset, inner_radii, q)
    else:
        inner_radii = rng.uniform(0.02, 2.0, dim)
        inner = rotated(outer.center + rng.uniform(-1, 1, dim), inner_radii, rotation(seed + 1, dim))
    return outer, inner


def _small_rotation(rng: np.random.Generator, dim: int, size: float) -> np.ndarray:
    skew = rng.standard_normal((dim, dim)) * size
    skew = skew - skew.T
    q, r = np.linalg.qr(np.eye(dim) + skew)
    return q * np.sign(np.diag(r))


# ---------------------------------------------------------------------- known answers
@pytest.mark.parametrize("k", [0.3, 0.99, 1.0, 1.01, 2.0])
def test_concentric_scaled_copy(k: float) -> None:
    outer = rotated(np.ones(4), [0.5, 1.0, 2.0, 0.1], rotation(1, 4))
    result = containment(outer, outer.scaled(k))
    assert result.max_level == pytest.approx(k**2, rel=LEVEL_RTOL)
    assert contains(outer, outer.scaled(k)) == (k <= 1.0)
    assert result.margin == pytest.approx(1.0 - k**2, abs=1e-12)


def test_concentric_axis_aligned_is_largest_radius_ratio() -> None:
    outer = Ellipsoid.ball(np.zeros(4), [1.0, 2.0, 3.0, 4.0])
    inner = Ellipsoid.ball(np.zeros(4), [0.9, 0.5, 2.4, 3.9])
    assert containment(outer, inner).max_level == pytest.approx((3.9 / 4.0) ** 2, rel=LEVEL_RTOL)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize(
    ("r_outer", "r_inner", "slack", "expected"),
    [
        (1.0, 0.3, 0.0, True),  # touching from inside: r_i + |c| = r_o
        (1.0, 0.3, 1e-12, True),  # beyond by far less than the tolerance
        (1.0, 0.3, 1e-7, False),
        (1.0, 0.3, -1e-7, True),
        (2.5, 2.5, 0.0, True),  # equal balls
        (0.2, 0.05, 0.01, False),
    ],
)
def test_offset_balls(seed: int, r_outer: float, r_inner: float, slack: float, expected: bool) -> None:
    direction = np.random.default_rng(seed).standard_normal(4)
    direction /= np.linalg.norm(direction)
    distance = r_outer - r_inner + slack
    outer = Ellipsoid.ball(np.full(4, 0.7), r_outer)
    inner = Ellipsoid.ball(outer.center + distance * direction, r_inner)
    result = containment(outer, inner)
    assert result.max_level == pytest.approx(((distance + r_inner) / r_outer) ** 2, rel=LEVEL_RTOL)
    assert contains(outer, inner) is expected
    # The witness is the far point of the inner ball, on the line of centres
    # (for concentric balls every surface point is one).
    if distance == 0.0:
        assert inner.level(result.witness) == pytest.approx(1.0, abs=SURFACE_TOL)
        return
    far = outer.center + (distance + r_inner) * direction
    np.testing.assert_allclose(result.witness, far, atol=1e-6 * r_outer)


def test_thin_outer_where_bounding_box_test_is_wrong() -> None:
    # Outer: a needle along the diagonal; inner: a small ball beside it, well
    # inside the needle's bounding box but far outside the needle.
    outer = rotated([0.0, 0.0], [2.0, 0.1], rotate_2d(math.pi / 4))
    inner = Ellipsoid.ball([0.5, -0.5], 0.05)
    lower, upper = outer.bounding_box()
    inner_lower, inner_upper = inner.bounding_box()
    assert np.all(inner_lower >= lower) and np.all(inner_upper <= upper)
    result = containment(outer, inner)
    assert not contains(outer, inner)
    assert result.max_level == pytest.approx(((math.sqrt(0.5) + 0.05) / 0.1) ** 2, rel=LEVEL_RTOL)
    assert outer.level(result.witness) > 1.0


def test_thin_inner_with_centre_inside_sticks_out() -> None:
    outer = Ellipsoid.ball(np.zeros(4), 1.0)
    q = rotation(2, 4)
    inner = rotated(np.zeros(4), [1.2, 0.01, 0.01, 0.01], q)
    assert outer.contains_points(inner.center)
    assert np.all(outer.contains_points(inner.axis_points()[[1, 2, 3, 5, 6, 7]]))
    assert containment(outer, inner).max_level == pytest.approx(1.44, rel=LEVEL_RTOL)
    assert not contains(outer, inner)


def test_thin_inner_along_thin_outer_is_contained_although_its_box_is_not() -> None:
    turn = rotate_2d(math.pi / 4)
    outer = rotated([0.0, 0.0], [2.0, 0.1], turn)
    inner = rotated([0.0, 0.0], [1.9, 0.05], turn)
    lower, upper = inner.bounding_box()
    assert not outer.contains_points([upper[0], lower[1]])  # a box-corner test would reject it
    assert containment(outer, inner).max_level == pytest.approx(max(0.95**2, 0.5**2), rel=LEVEL_RTOL)
    assert contains(outer, inner)


def test_hard_case_offset_across_the_top_axis() -> None:
    # Outer unit disc, inner ellipse (0.5, 0.1) shifted by 0.05 along its minor
    # axis: the maximum lies off the axes (the trust-region "hard case").
    outer = Ellipsoid.ball([0.0, 0.0], 1.0)
    inner = Ellipsoid.ball([0.0, 0.05], [0.5, 0.1])
    # level(θ) = 0.2525 + 0.01 sinθ - 0.24 sin²θ, largest at sinθ = 1/48.
    expected = 0.2525 + 0.01**2 / (4 * 0.24)
    result = containment(outer, inner)
    assert result.max_level == pytest.approx(expected, rel=LEVEL_RTOL)
    assert result.witness_level == pytest.approx(expected, rel=LEVEL_RTOL)
    assert result.witness[1] == pytest.approx(0.05 + 0.1 / 48, rel=1e-6)


@pytest.mark.parametrize("eps", [0.0, 1e-14, 1e-10, 1e-6])
def test_near_hard_case_is_continuous(eps: float) -> None:
    outer = Ellipsoid.ball(np.zeros(3), 1.0)
    inner = Ellipsoid.ball([eps, 0.05, 0.0], [0.5, 0.1, 0.1])
    expected = 0.2525 + 0.01**2 / (4 * 0.24)
    assert containment(outer, inner).max_level == pytest.approx(expected, rel=1e-5)


def test_margin_and_witness_of_identical_ellipsoids() -> None:
    e = rotated(np.zeros(4), [0.3, 0.6, 0.9, 1.2], rotation(7, 4))
    result = containment(e, e)
    assert abs(result.margin) < 1e-12
    assert containment_margin(e, e) == pytest.approx(0.0, abs=1e-12)
    assert e.level(result.witness) == pytest.approx(1.0, abs=SURFACE_TOL)


def test_containment_rejects_dimension_mismatch() -> None:
    with pytest.raises(ValueError, match="dimension"):
        containment(Ellipsoid.ball(np.zeros(4), 1.0), Ellipsoid.ball(np.zeros(2), 1.0))


# ---------------------------------------------------------------------- brute force
def _check_against_brute_force(outer: Ellipsoid, inner: Ellipsoid) -> None:
    result = containment(outer, inner)
    scale = max(1.0, result.max_level)
    samples = np.concatenate([inner.sample_surface(BRUTE_SAMPLES, 0), inner.axis_points()])
    sampled_max = float(np.max(outer.level(samples)))
    # No sampled point beats the computed maximum ...
    assert sampled_max <= result.max_level + LEVEL_RTOL * scale
    # ... and the witness, a point on the inner surface, attains it.
    assert inner.level(result.witness) == pytest.approx(1.0, abs=SURFACE_TOL)
    assert outer.level(result.witness) == pytest.approx(result.witness_level, rel=1e-12)
    assert result.witness_level == pytest.approx(result.max_level, rel=LEVEL_RTOL)
    if contains(outer, inner):
        assert sampled_max <= 1.0 + CONTAINMENT_TOL
    else:
        assert outer.level(result.witness) > 1.0


@given(ellipsoid_pairs())
def test_containment_matches_brute_force(pair) -> None:
    _check_against_brute_force(*pair)


@given(ellipsoid_pairs(near_boundary=True))
def test_containment_matches_brute_force_near_boundary(pair) -> None:
    _check_against_brute_force(*pair)


@given(ellipsoid_pairs(near_boundary=True), st.floats(0.5, 2.0))
def test_containment_invariant_under_common_affine_map(pair, stretch: float) -> None:
    outer, inner = pair
    dim = outer.dim
    matrix = rotation(dim, dim) @ np.diag(np.linspace(1.0, stretch, dim))
    mapped = containment(outer.transformed(matrix), inner.transformed(matrix))
    assert mapped.max_level == pytest.approx(containment(outer, inner).max_level, rel=1e-7)


# ---------------------------------------------------------------------- batches
def _random_pairs(count: int, dim: int, seed: int):
    rng = np.random.default_rng(seed)
    pairs = []
    for k in range(count):
        outer = rotated(rng.uniform(-1, 1, dim), rng.uniform(0.2, 2.0, dim), rotation(seed + 2 * k, dim))
        inner = rotated(
            outer.center + 0.3 * rng.standard_normal(dim),
            rng.uniform(0.05, 1.5, dim),
            rotation(seed + 2 * k + 1, dim),
        )
        pairs.append((outer, inner))
    return pairs


def _stack(pairs):
    return (
        np.array([o.shape for o, _ in pairs]),
        np.array([o.center for o, _ in pairs]),
        np.array([i.shape for _, i in pairs]),
        np.array([i.center for _, i in pairs]),
    )


@pytest.mark.parametrize("chunk", [7, 32768])
def test_batch_equals_scalar(monkeypatch: pytest.MonkeyPatch, chunk: int) -> None:
    monkeypatch.setattr(ellipsoid_module, "_CHUNK", chunk)
    pairs = _random_pairs(300, 4, 13) + [(o, o) for o, _ in _random_pairs(5, 4, 99)]
    batch = containment_batch(*_stack(pairs))
    scalar = [containment(o, i) for o, i in pairs]
    np.testing.assert_allclose(batch.max_level, [r.max_level for r in scalar], rtol=1e-12)
    np.testing.assert_allclose(batch.witness, [r.witness for r in scalar], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(contains_batch(*_stack(pairs)), [contains(o, i) for o, i in pairs])
    np.testing.assert_allclose(batch.margin, 1.0 - batch.max_level)
    got = contains_batch(*_stack(pairs))
    assert got.shape == (305,) and got.dtype == bool
    assert 0 < got.sum() < len(pairs)  # the set has both answers


def test_batch_broadcasts_one_outer_against_many_inner() -> None:
    pairs = _random_pairs(20, 3, 5)
    outer = pairs[0][0]
    po, co, pi, ci = _stack([(outer, i) for _, i in pairs])
    batch = containment_batch(outer.shape, outer.center, pi, ci)
    np.testing.assert_allclose(batch.max_level, containment_batch(po, co, pi, ci).max_level, rtol=1e-12)
    grid = containment_batch(outer.shape, outer.center, pi.reshape(4, 5, 3, 3), ci.reshape(4, 5, 3))
    assert grid.max_level.shape == (4, 5) and grid.witness.shape == (4, 5, 3)


def test_batch_reports_bad_matrix_by_index() -> None:
    po, co, pi, ci = _stack(_random_pairs(6, 4, 1))
    bad_inner = pi.copy()
    bad_inner[4] = -bad_inner[4]
    with pytest.raises(ValueError, match="inner shape matrix #4 is not positive definite"):
        contains_batch(po, co, bad_inner, ci)
    po2 = po.copy()
    po2[2, 0, 1] += 1.0
    with pytest.raises(ValueError, match="outer shape matrix #2 is not symmetric"):
        contains_batch(po2, co, pi, ci)
    po3 = po.copy()
    po3[3] = np.diag([1.0, 1.0, 1.0, -1.0])
    with pytest.raises(ValueError, match="outer shape matrix #3 is not positive definite"):
        contains_batch(po3, co, pi, ci)
    with pytest.raises(ValueError, match="broadcast"):
        contains_batch(po, co[:5], pi, ci)


def test_batch_of_zero_pairs() -> None:
    empty = contains_batch(np.zeros((0, 4, 4)), np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4)))
    assert empty.shape == (0,)


def test_batch_mixes_hard_and_regular_cases() -> None:
    disc = Ellipsoid.ball([0.0, 0.0], 1.0)
    needle = rotated([0.0, 0.0], [2.0, 0.1], rotate_2d(math.pi / 4))
    cases = [
        (disc, Ellipsoid.ball([0.0, 0.05], [0.5, 0.1]), 0.2525 + 0.01**2 / (4 * 0.24)),  # hard case
        (disc, disc, 1.0),  # g = 0: every surface point is a maximiser
        (disc, Ellipsoid.ball([0.3, 0.4], 0.5), 1.0),  # touching from inside
        (needle, Ellipsoid.ball([0.5, -0.5], 0.05), ((math.sqrt(0.5) + 0.05) / 0.1) ** 2),
        (needle, rotated([0.0, 0.0], [1.9, 0.05], rotate_2d(math.pi / 4)), 0.95**2),
    ]
    batch = containment_batch(*_stack([(o, i) for o, i, _ in cases]))
    np.testing.assert_allclose(batch.max_level, [level for *_, level in cases], rtol=LEVEL_RTOL)
    np.testing.assert_allclose(batch.witness_level, batch.max_level, rtol=LEVEL_RTOL)
    np.testing.assert_array_equal(batch.holds(), [True, True, True, False, True])
