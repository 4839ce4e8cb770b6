"""The prepares / gracefully-prepares conditions, one failure at a time, scalar and batched."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballbotnav.config import parse_section
from ballbotnav.errors import ConfigError
from ballbotnav.policies.composition import (
    JUNCTION_COLUMNS,
    JunctionArrays,
    JunctionData,
    check_junction,
    gains_join,
    gains_match,
    goal_in_start,
    goals_in_starts,
    gracefully_prepares,
    gracefully_prepares_pairs,
    junction_match,
    prepares,
    prepares_pairs,
    primitives_join,
)
from ballbotnav.policies.ellipsoid import Ellipsoid
from ballbotnav.policies.settings import JunctionTolerance
from ballbotnav.policies.trim_domain import trim_domain

TOL = JunctionTolerance()
STATE_STEP = 1e-4
"""A junction mismatch far above the default state tolerances (1e-6)."""
GAIN_STEP = 1e-8
"""A gain mismatch above the default gain tolerance (1e-9)."""

TRIM_A = np.array([0.0, 0.0, 0.0, 0.0])
TRIM_B = np.array([1.0, 0.0, 0.5, 0.0])
ACCEL = np.array([0.0, 0.0])
SHAPE_B = np.array([0.0, 0.02, 0.0, 0.0])
GAIN_A = np.arange(8.0).reshape(2, 4) * 0.1
GAIN_B = GAIN_A + 0.05


def policy(
    start: np.ndarray, end: np.ndarray, *, start_gain=GAIN_A, end_gain=GAIN_B, goal_scale: float = 0.8, **overrides
) -> JunctionData:
    """A policy from trim ``start`` to trim ``end`` whose goal domain is a shrunk trim domain."""
    start_domain = trim_domain(start, 0.3, 0.2, 0.3)
    goal_domain = trim_domain(end, 0.3, 0.2, 0.3).scaled(goal_scale)
    fields = dict(
        start_state=start, end_state=end,
        start_acceleration=ACCEL, end_acceleration=ACCEL,
        start_shape=np.zeros(4), end_shape=SHAPE_B,
        start_gain=start_gain, end_gain=end_gain,
        start_domain=start_domain, goal_domain=goal_domain,
    )
    fields.update(overrides)
    return JunctionData(**fields)


def nudged(array: np.ndarray, index, step: float) -> np.ndarray:
    out = np.array(array, dtype=float)
    out[index] += step
    return out


FIRST = policy(TRIM_A, TRIM_B)
SECOND = policy(TRIM_B, TRIM_B, start_gain=GAIN_B, end_gain=GAIN_B)
SECOND = dataclasses.replace(SECOND, start_shape=SHAPE_B)

# (name, second policy, expected goal_in_start, primitives_join, gains_join)
VARIANTS = [
    ("all hold", SECOND, True, True, True),
    ("goal too big", None, False, True, True),
    ("goal offset", None, False, True, True),
    ("position x", dataclasses.replace(SECOND, start_state=nudged(TRIM_B, 0, STATE_STEP)), True, False, True),
    ("position y", dataclasses.replace(SECOND, start_state=nudged(TRIM_B, 1, -STATE_STEP)), True, False, True),
    ("velocity", dataclasses.replace(SECOND, start_state=nudged(TRIM_B, 2, STATE_STEP)), True, False, True),
    ("acceleration", dataclasses.replace(SECOND, start_acceleration=nudged(ACCEL, 1, STATE_STEP)), True, False, True),
    ("shape angle", dataclasses.replace(SECOND, start_shape=nudged(SHAPE_B, 1, STATE_STEP)), True, False, True),
    ("shape rate", dataclasses.replace(SECOND, start_shape=nudged(SHAPE_B, 2, STATE_STEP)), True, False, True),
    ("gain", dataclasses.replace(SECOND, start_gain=nudged(GAIN_B, (1, 3), GAIN_STEP)), True, True, False),
]


def _first_for(name: str) -> JunctionData:
    if name == "goal too big":
        return policy(TRIM_A, TRIM_B, goal_scale=1.01)
    if name == "goal offset":
        # Same size as the start domain's inner copy but shifted out of it (only
        # the domain moves: the primitive still ends on the trim).
        goal = FIRST.goal_domain.translated([0.1, 0.0, 0.0, 0.0])
        return dataclasses.replace(FIRST, goal_domain=goal)
    return FIRST


def _pair(name: str, second: JunctionData | None) -> tuple[JunctionData, JunctionData]:
    return _first_for(name), SECOND if second is None else second


@pytest.mark.parametrize(("name", "second", "g_in_s", "prims", "gains"), VARIANTS, ids=[v[0] for v in VARIANTS])
def test_each_condition_fails_alone(name, second, g_in_s, prims, gains) -> None:
    first, second = _pair(name, second)
    assert goal_in_start(first, second) is g_in_s
    assert primitives_join(first, second) is prims
    assert gains_join(first, second) is gains
    assert prepares(first, second) is g_in_s
    assert gracefully_prepares(first, second) is (g_in_s and prims and gains)
    check = check_junction(first, second)
    assert (check.goal_in_start, check.primitives_join, check.gains_join) == (g_in_s, prims, gains)
    assert check.prepares is g_in_s
    assert check.gracefully_prepares is (g_in_s and prims and gains)
    expected_failures = tuple(
        label for label, ok in (("goal_in_start", g_in_s), ("primitives_join", prims), ("gains_join", gains)) if not ok
    )
    assert check.failures() == expected_failures


def test_check_reports_measured_mismatches() -> None:
    first, second = _pair("velocity", VARIANTS[5][1])
    check = check_junction(first, second)
    expected = np.zeros(10)
    expected[JUNCTION_COLUMNS.index("vx")] = STATE_STEP
    np.testing.assert_allclose(check.mismatch, expected, atol=1e-15)
    assert check.gain_mismatch == 0.0
    # G1 = 0.8 T_B and S2 = T_B are concentric: the margin is 1 - 0.8².
    assert check.containment_margin == pytest.approx(1.0 - 0.8**2, rel=1e-9)


def test_mismatch_at_the_tolerance_passes_and_just_above_fails() -> None:
    tol = JunctionTolerance(acceleration=1e-3, gain=1e-6)
    ok = dataclasses.replace(SECOND, start_acceleration=nudged(ACCEL, 0, 0.9e-3), start_gain=GAIN_B + 0.9e-6)
    bad = dataclasses.replace(SECOND, start_acceleration=nudged(ACCEL, 0, 1.1e-3))
    bad_gain = dataclasses.replace(SECOND, start_gain=GAIN_B + 1.1e-6)
    assert gracefully_prepares(FIRST, ok, tol)
    assert not primitives_join(FIRST, bad, tol)
    assert not gains_join(FIRST, bad_gain, tol)
    assert not gracefully_prepares(FIRST, ok)  # the defaults are tighter


def test_containment_is_exact_not_a_centre_test() -> None:
    # The goal centre is inside S2 but a thin goal domain sticks out along x'.
    needle = Ellipsoid.ball(TRIM_B, [0.01, 0.01, 0.5, 0.01])
    first = dataclasses.replace(FIRST, goal_domain=needle)
    assert SECOND.start_domain.contains_points(needle.center)
    assert not goal_in_start(first, SECOND)
    assert check_junction(first, SECOND).failures() == ("goal_in_start",)


def test_junction_data_validates_fields() -> None:
    with pytest.raises(ValueError, match=r"start_state must have shape \(4,\)"):
        dataclasses.replace(FIRST, start_state=np.zeros(3))
    with pytest.raises(ValueError, match="end_gain must have shape"):
        dataclasses.replace(FIRST, end_gain=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        dataclasses.replace(FIRST, end_acceleration=[np.nan, 0.0])
    with pytest.raises(ValueError, match="goal_domain must be a 4D Ellipsoid"):
        dataclasses.replace(FIRST, goal_domain=Ellipsoid.ball([0.0, 0.0], 1.0))
    with pytest.raises(ValueError):
        FIRST.start_state[0] = 1.0


def test_junction_vectors_follow_the_column_order() -> None:
    assert len(JUNCTION_COLUMNS) == 10
    np.testing.assert_array_equal(SECOND.start_vector, np.concatenate([TRIM_B, ACCEL, SHAPE_B]))
    np.testing.assert_array_equal(TOL.vector(), np.repeat([1e-6, 1e-6, 1e-6, 1e-6, 1e-6], 2))


def test_tolerance_is_a_config_section() -> None:
    tol = parse_section(JunctionTolerance, {"position": 1e-5, "gain": 1e-8}, source="graph.yaml")
    assert tol.position == 1e-5 and tol.gain == 1e-8 and tol.velocity == 1e-6
    with pytest.raises(ConfigError, match="graph.yaml"):
        parse_section(JunctionTolerance, {"velocity": -1.0}, source="graph.yaml")


# ---------------------------------------------------------------------- array versions
def _all_policies() -> list[JunctionData]:
    seconds = [SECOND if v[1] is None else v[1] for v in VARIANTS]
    firsts = [FIRST, _first_for("goal too big"), _first_for("goal offset")]
    return firsts + seconds


def test_pairwise_versions_equal_scalar_versions() -> None:
    policies = _all_policies()
    data = JunctionArrays.from_junctions(policies)
    assert len(data) == len(policies)
    i, j = np.meshgrid(np.arange(len(policies)), np.arange(len(policies)), indexing="ij")
    i, j = i.ravel(), j.ravel()
    graceful = gracefully_prepares_pairs(data, i, j)
    plain = prepares_pairs(data, i, j)
    np.testing.assert_array_equal(graceful, [gracefully_prepares(policies[a], policies[b]) for a, b in zip(i, j)])
    np.testing.assert_array_equal(plain, [prepares(policies[a], policies[b]) for a, b in zip(i, j)])
    assert 0 < graceful.sum() < plain.sum() < len(i)


def test_array_predicates_on_variants() -> None:
    pairs = [_pair(v[0], v[1]) for v in VARIANTS]
    ends = np.array([a.end_vector for a, _ in pairs])
    starts = np.array([b.start_vector for _, b in pairs])
    np.testing.assert_array_equal(junction_match(ends, starts, TOL.vector()), [v[3] for v in VARIANTS])
    gains = gains_match(np.array([a.end_gain for a, _ in pairs]), np.array([b.start_gain for _, b in pairs]))
    np.testing.assert_array_equal(gains, [v[4] for v in VARIANTS])
    contained = goals_in_starts(
        np.array([a.goal_domain.shape for a, _ in pairs]), np.array([a.goal_domain.center for a, _ in pairs]),
        np.array([b.start_domain.shape for _, b in pairs]), np.array([b.start_domain.center for _, b in pairs]),
    )
    np.testing.assert_array_equal(contained, [v[2] for v in VARIANTS])


def test_junction_match_per_component_tolerance_and_shapes() -> None:
    end = np.array([[0.0, 0.0], [0.0, 0.0]])
    start = np.array([[0.5, 0.0], [0.0, 0.5]])
    np.testing.assert_array_equal(junction_match(end, start, [1.0, 0.1]), [True, False])
    with pytest.raises(ValueError, match=r"\(m, k\)"):
        junction_match(end, start[:1], 0.1)
    with pytest.raises(ValueError, match=r"\(m, 2, 4\)"):
        gains_match(np.zeros((2, 4)), np.zeros((2, 4)))


def test_pair_indices_are_checked() -> None:
    data = JunctionArrays.from_junctions([FIRST, SECOND])
    with pytest.raises(ValueError, match="0..1"):
        gracefully_prepares_pairs(data, [0], [2])
    with pytest.raises(ValueError, match=r"\(m,\)"):
        prepares_pairs(data, [0, 1], [1])
    assert gracefully_prepares_pairs(data, [], []).shape == (0,)
    assert len(JunctionArrays.from_junctions([])) == 0
