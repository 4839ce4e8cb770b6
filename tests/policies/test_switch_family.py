"""The switch family: states a policy is entered from discretely (balancing, after a push), sampled and verified."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ballbotnav.policies.funnel import (
    SWITCH,
    SWITCH_CORNERS,
    initial_states,
    make_samples,
)
from ballbotnav.policies.policy import PolicySet, SwitchRegion
from ballbotnav.policies.settings import SwitchSampling, VerificationConfig
from ballbotnav.policies.verification import verify_at_scale, verify_policies

SCALE_M = 0.15
LEVEL_TOL = 1e-9
SAMPLING = SwitchSampling(count=24, ratio=0.3, lean_rad=math.radians(0.25), lean_rate_rad_s=math.radians(1.0))
ONLY_SWITCH = VerificationConfig(
    surface_samples=0, interior_samples=0, workers=1, jit=False, screening_samples=0,
    switch_samples=24, quarter_turn=False,
)


@pytest.fixture(scope="module")
def pair(small_policies: PolicySet) -> PolicySet:
    return small_policies.subset(["rest", "move_x1"]).rescaled(SCALE_M)


def test_switch_samples_lie_in_the_shrunk_domain_with_box_corners(pair: PolicySet) -> None:
    policy = pair["move_x1"]
    samples = make_samples(policy, seed=1, surface=6, interior=2, lean_offset_rad=0.0, lean_rate_offset_rad_s=0.0,
                           orientations=(0, 1), switch=SAMPLING)
    switch = samples.kind == SWITCH
    assert np.count_nonzero(switch) == 2 * (8 + SAMPLING.count)
    x0 = initial_states(policy, samples, tracking_lean=True)
    for turns in (0, 1):
        rows = (samples.turns == turns) & switch
        placed = policy.placed(turns)
        levels = placed.start_domain.level(x0[rows, :4])
        assert np.all(levels <= SAMPLING.ratio**2 + LEVEL_TOL)
        assert np.any(levels >= SAMPLING.ratio**2 - LEVEL_TOL)  # axis points and half the rest on its surface
        # the lean starts at the plan's, not at the tracking law's correction
        offset = x0[rows, 4:] - placed.shape[0]
        np.testing.assert_allclose(offset, samples.shape_offset[rows], atol=1e-15)
        corners = samples.shape_offset[rows][:SWITCH_CORNERS]
        box = np.array([SAMPLING.lean_rad, SAMPLING.lean_rad, SAMPLING.lean_rate_rad_s, SAMPLING.lean_rate_rad_s])
        np.testing.assert_allclose(np.abs(corners), np.broadcast_to(box, corners.shape))
        assert len({tuple(np.sign(c)) for c in corners}) == SWITCH_CORNERS


def test_screening_takes_both_families(pair: PolicySet) -> None:
    samples = make_samples(pair["rest"], seed=0, surface=30, interior=5, lean_offset_rad=0.0,
                           lean_rate_offset_rad_s=0.0, switch=SAMPLING)
    head = samples.head(4)
    assert np.count_nonzero(head.kind == SWITCH) == 4 and np.count_nonzero(head.kind != SWITCH) == 4


def test_the_switch_family_passes_where_the_region_is_small(pair: PolicySet, params, balancing) -> None:  # noqa: ANN001
    reports = verify_at_scale(pair, ONLY_SWITCH, params, balancing)
    assert all(r.passed for r in reports), [r.summary() for r in reports]
    assert all(r.switch_failures == 0 and r.sample_count == 8 + 8 + 24 for r in reports)


def test_entering_at_the_plan_lean_from_the_domain_edge_fails(pair: PolicySet, params, balancing) -> None:  # noqa: ANN001
    """The reason for the family: from rest at the edge of S, the lean step of K(0)(c - s) leaves D'(t)."""
    whole = dataclasses.replace(ONLY_SWITCH, switch_ratio=1.0, switch_lean_deg=0.5, switch_lean_rate_deg_s=1.5)
    reports = verify_at_scale(pair, whole, params, balancing)
    assert not all(r.passed for r in reports)
    assert sum(r.switch_failures for r in reports) == sum(r.failures for r in reports) > 0


@pytest.mark.slow
def test_a_passing_verification_records_the_region(pair: PolicySet, params, balancing) -> None:  # noqa: ANN001
    config = dataclasses.replace(ONLY_SWITCH, size_domains=False)
    result = verify_policies(pair, config, params, balancing)
    region = result.policies.switch_region
    assert region == SwitchRegion(
        ratio=config.switch_ratio, lean_rad=math.radians(config.switch_lean_deg),
        lean_rate_rad_s=math.radians(config.switch_lean_rate_deg_s),
    )


def test_region_shape_test() -> None:
    region = SwitchRegion(ratio=0.5, lean_rad=0.01, lean_rate_rad_s=0.02)
    planned = np.array([0.001, 0.0, 0.0, 0.0])
    shapes = np.array([[0.0105, 0.0, 0.0, 0.0], [0.0115, 0.0, 0.0, 0.0], [0.0, -0.01, 0.02, -0.02], [0, 0, 0, 0.021]])
    np.testing.assert_array_equal(region.shape_holds(planned, shapes), [True, False, True, False])
    with pytest.raises(ValueError):
        SwitchRegion(ratio=0.0, lean_rad=0.0, lean_rate_rad_s=0.0)
