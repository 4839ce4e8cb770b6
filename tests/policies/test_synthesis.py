"""Stage synthesize-policies: gains pinned to the trims, Riccati definiteness, nested domains at every junction."""

from __future__ import annotations

import dataclasses
import itertools

import control
import numpy as np
import pytest

from ballbotnav.config import parse_section
from ballbotnav.control.settings import TrackingConfig
from ballbotnav.control.tracking import trim_jacobians
from ballbotnav.errors import ConfigError
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.policies.composition import check_junction
from ballbotnav.policies.ellipsoid import containment
from ballbotnav.policies.policy import PolicySet, turn_gains, turn_states
from ballbotnav.policies.settings import DomainConfig, JunctionTolerance, PolicyConfig
from ballbotnav.policies.synthesis import level_schedule, synthesize_policies
from ballbotnav.policies.trim_domain import (
    is_quarter_turn_invariant,
    planar_quarter_turn,
)

GAIN_JOIN_TOL = 1e-9  # the K1(t_f) = K2(0) tolerance
ARE_RTOL = 1e-9
SYMMETRY_RTOL = 1e-12
VELOCITY_MATCH = 1e-9
TOL = JunctionTolerance()


def _trim_lqr(params, config: TrackingConfig) -> np.ndarray:  # noqa: ANN001
    a, b = trim_jacobians(Ballbot3D(params))
    gain, _, _ = control.lqr(a, b, config.Q, config.R)
    return np.asarray(gain)


def test_gains_equal_the_trim_are_gain_at_both_ends(small_policies: PolicySet, params) -> None:  # noqa: ANN001
    reference = _trim_lqr(params, PolicyConfig().tracking)
    for policy in small_policies:
        np.testing.assert_allclose(policy.gain[0], reference, rtol=ARE_RTOL, atol=1e-12, err_msg=policy.name)
        np.testing.assert_allclose(policy.gain[-1], reference, rtol=ARE_RTOL, atol=1e-12, err_msg=policy.name)
    # a trim keeps the ARE gain throughout; a maneuver's gain really varies in between
    np.testing.assert_allclose(small_policies["rest"].gain, np.broadcast_to(reference, (small_policies["rest"].samples, 2, 4)),
                               rtol=ARE_RTOL, atol=1e-12)
    move = small_policies["move_x1"]
    assert np.abs(move.gain - reference).max() > 1e-5


def test_trim_gain_is_invariant_under_quarter_turns(small_policies: PolicySet) -> None:
    gain = small_policies["rest"].gain[0]
    for k in range(4):
        np.testing.assert_allclose(turn_gains(gain, k), gain, atol=1e-15)


def _junctions(policies: PolicySet):  # noqa: ANN202
    """Every (first, k1, second, k2) whose end and start trims match after the turns."""
    for first, second in itertools.product(policies, repeat=2):
        for k1, k2 in itertools.product(range(4), repeat=2):
            v1 = planar_quarter_turn(k1) @ first.end_state[2:]
            v2 = planar_quarter_turn(k2) @ second.start_state[2:]
            if np.allclose(v1, v2, atol=VELOCITY_MATCH, rtol=0.0):
                yield first, k1, second, k2


def _check_all_junctions(policies: PolicySet) -> int:
    count = 0
    for first, k1, second, k2 in _junctions(policies):
        placed_first = first.placed(k1, origin=(0.3, -0.7))
        placed_second = second.placed(k2, origin=placed_first.end_state[:2])
        check = check_junction(placed_first.junction_data(), placed_second.junction_data(), TOL)
        what = f"{first.name}@{90 * k1} -> {second.name}@{90 * k2}"
        assert check.gain_mismatch <= GAIN_JOIN_TOL, what
        assert check.goal_in_start, what
        assert check.primitives_join, f"{what}: {check.mismatch}"
        # exact containment with the expected margin: G1 = γ T inside S2 = T (same centre)
        margin = containment(placed_second.start_domain, placed_first.goal_domain).margin
        assert margin == pytest.approx(1.0 - policies.goal_ratio**2, rel=1e-9), what
        count += 1
    return count


def test_every_junction_nests_and_joins_in_all_orientations(small_policies: PolicySet) -> None:
    count = _check_all_junctions(small_policies)
    # rest joins every rest start in all 16 turn pairs; moving trims in 4 of them
    assert count >= 16 * 3


def test_mismatched_junctions_are_refused(small_policies: PolicySet) -> None:
    rest, cruise = small_policies["rest"], small_policies["cruise_x_slow"]
    check = check_junction(rest.junction_data(), cruise.placed(0, rest.end_state[:2]).junction_data(), TOL)
    assert not check.primitives_join  # different velocities
    assert not check.gracefully_prepares
    far = cruise.placed(0, rest.end_state[:2] + 3.0)
    assert not check_junction(rest.junction_data(), far.junction_data(), TOL).goal_in_start


@pytest.mark.slow
def test_default_palette_junctions_nest_and_join(default_policies: PolicySet) -> None:
    assert len(default_policies) >= 39
    assert _check_all_junctions(default_policies) > 200


def test_domains_are_symmetric_positive_definite_and_nested(small_policies: PolicySet) -> None:
    for policy in small_policies:
        for name in ("domain_P", "outer_P"):
            p = getattr(policy, name)
            np.testing.assert_allclose(p, np.swapaxes(p, 1, 2), rtol=SYMMETRY_RTOL, atol=0.0)
            assert np.all(np.linalg.eigvalsh(p)[:, 0] > 0.0), (policy.name, name)
        # D(t) inside D'(t) at every sample, exactly
        for index in range(0, policy.samples, max(1, policy.samples // 10)):
            assert containment(policy.outer_domain(index), policy.domain(index)).margin > 0.0


def test_start_and_goal_domains_are_the_trim_domains(small_policies: PolicySet) -> None:
    trim_shape = small_policies.trim_shape
    assert is_quarter_turn_invariant(trim_shape)
    np.testing.assert_allclose(small_policies.trim_domain(np.zeros(4)).project([0, 1]).radii,
                               [small_policies.domain_scale_m] * 2, rtol=1e-12)
    for policy in small_policies:
        start = small_policies.trim_domain(policy.start_state)
        np.testing.assert_allclose(policy.start_domain.shape, start.shape, rtol=1e-12)
        goal = small_policies.trim_domain(policy.end_state).scaled(small_policies.goal_ratio)
        np.testing.assert_allclose(policy.goal_domain.shape, goal.shape, rtol=1e-12)
        margin = containment(small_policies.trim_domain(policy.end_state), policy.goal_domain).margin
        assert margin > 0.0  # strictly smaller


def test_level_schedule_runs_from_one_to_the_goal_ratio_squared() -> None:
    t = np.linspace(0.0, 2.0, 5)
    rho = level_schedule(t, 0.8)
    assert rho[0] == 1.0 and rho[-1] == pytest.approx(0.64)
    assert np.all(np.diff(rho) < 0.0)


def test_inverse_feedforward_differs_from_the_planned_lean(
    small_primitives, small_policies, params, balancing  # noqa: ANN001
) -> None:
    plan = PolicyConfig(tracking=TrackingConfig(feedforward="plan"))
    planned = synthesize_policies(small_primitives, plan, params, balancing)
    inverse = small_policies
    np.testing.assert_array_equal(planned["move_x1"].lean, small_primitives["move_x1"].shape[:, :2])
    np.testing.assert_array_equal(inverse["rest"].lean, 0.0)
    lead = inverse["move_x1"].lean - small_primitives["move_x1"].shape[:, :2]
    assert np.abs(lead).max() > np.radians(0.5)  # the inverse leads the lag of the inner loop
    np.testing.assert_allclose(inverse["move_x1"].lean[[0, -1]], 0.0, atol=np.radians(1.0))


def test_progress_is_reported(small_primitives, params, balancing) -> None:  # noqa: ANN001
    calls = []
    synthesize_policies(small_primitives, PolicyConfig(), params, balancing, progress=lambda *a: calls.append(a))
    assert calls[-1] == ("synthesize", len(small_primitives), len(small_primitives))


def test_policy_config_parses_and_rejects() -> None:
    config = parse_section(PolicyConfig, {"domains": {"goal_ratio": 0.7}, "tracking": {"start_blend_s": 0.2}},
                           source="c.yaml", path="policies")
    assert config.domains == dataclasses.replace(DomainConfig(), goal_ratio=0.7)
    with pytest.raises(ConfigError, match="policies.domains.goal_ratio"):
        parse_section(PolicyConfig, {"domains": {"goal_ratio": 1.0}}, source="c.yaml", path="policies")
    with pytest.raises(ConfigError, match="policies.domains.outer_ratio"):
        parse_section(PolicyConfig, {"domains": {"outer_ratio": 0.9}}, source="c.yaml", path="policies")
    with pytest.raises(ConfigError, match="unknown key 'policies.domains.size'"):
        parse_section(PolicyConfig, {"domains": {"size": 1}}, source="c.yaml", path="policies")


def test_placed_start_centres_follow_the_turn(small_policies: PolicySet) -> None:
    cruise = small_policies["cruise_x_slow"]
    np.testing.assert_allclose(cruise.placed(1).start_state, turn_states(cruise.start_state, 1))
    np.testing.assert_allclose(cruise.placed(1).start_state[2:], [0.0, 0.25], atol=1e-15)
