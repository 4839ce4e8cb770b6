"""Stage verify: sound policies pass, broken ones fail, sizing, re-simulation, determinism across workers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ballbotnav.config import parse_section
from ballbotnav.errors import ConfigError, InfeasibleError
from ballbotnav.policies.funnel import (
    AXIS,
    INTERIOR,
    SURFACE,
    initial_states,
    make_samples,
)
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import VerificationConfig
from ballbotnav.policies.tasks import PolicyReport
from ballbotnav.policies.verification import (
    resimulate,
    verify_at_scale,
    verify_policies,
)

SCALE_M = 0.2
"""A trim-domain scale at which the small palette verifies (its limit is above 0.5 m)."""
LEVEL_TOL = 1e-9
RESIM_ATOL = 1e-9

FAST = VerificationConfig(
    surface_samples=8, interior_samples=4, workers=1, jit=False, screening_samples=0, switch_samples=0, ladder=False
)
"""Few samples, in this process: 20 per orientation, both orientations; no ladder."""


@pytest.fixture(scope="module")
def pair(small_policies: PolicySet) -> PolicySet:
    """A trim and a maneuver at the test scale."""
    return small_policies.subset(["rest", "move_x1"]).rescaled(SCALE_M)


@pytest.fixture(scope="module")
def pair_reports(pair: PolicySet, params, balancing) -> tuple[PolicyReport, ...]:  # noqa: ANN001
    return verify_at_scale(pair, FAST, params, balancing)


def test_samples_lie_on_and_in_the_start_domain(pair: PolicySet) -> None:
    policy = pair["move_x1"]
    samples = make_samples(policy, seed=3, surface=100, interior=30, lean_offset_rad=0.01,
                           lean_rate_offset_rad_s=0.02, orientations=(0, 1))
    assert len(samples) == 2 * (8 + 100 + 30)
    x0 = initial_states(policy, samples)
    for turns in (0, 1):
        rows = samples.turns == turns
        levels = policy.placed(turns).start_domain.level(x0[rows, :4])
        kind = samples.kind[rows]
        np.testing.assert_allclose(levels[kind != INTERIOR], 1.0, atol=LEVEL_TOL)
        assert np.all(levels[kind == INTERIOR] < 1.0)
        assert np.count_nonzero(kind == AXIS) == 8 and np.count_nonzero(kind == SURFACE) == 100
    assert np.all(np.abs(samples.shape_offset[:, :2]) <= 0.01)
    assert len(np.unique(samples.noise_seed)) == len(samples)
    again = make_samples(policy, seed=3, surface=100, interior=30, lean_offset_rad=0.01,
                         lean_rate_offset_rad_s=0.02, orientations=(0, 1))
    np.testing.assert_array_equal(again.unit, samples.unit)
    other = make_samples(policy, seed=4, surface=100, interior=30, lean_offset_rad=0.01,
                         lean_rate_offset_rad_s=0.02)
    assert not np.allclose(other.unit[8:], samples.unit[8:138])


def test_tracking_initial_lean_is_the_law_correction(pair: PolicySet) -> None:
    policy = pair["rest"]
    samples = make_samples(policy, seed=0, surface=5, interior=0, lean_offset_rad=0.0, lean_rate_offset_rad_s=0.0)
    x0 = initial_states(policy, samples, tracking_lean=True)
    np.testing.assert_allclose(x0[:, 4:6], policy.lean_reference(0.0, x0[:, :4]), atol=1e-15)  # zero feed-forward
    np.testing.assert_array_equal(initial_states(policy, samples, tracking_lean=False)[:, 4:], 0.0)


def test_sound_policies_pass(pair_reports: tuple[PolicyReport, ...]) -> None:
    for report in pair_reports:
        assert report.passed, report.summary()
        assert report.sample_count == FAST.samples_per_policy
        assert report.outcome.completed
        assert report.worst_margin >= 0.0
        assert report.failing_sample is None
        assert np.all(report.outcome.goal_radius < 1.0)
        assert np.all(report.outcome.peak_lean_rad < math.radians(10.0))


def test_weak_gain_fails(pair: PolicySet, params, balancing) -> None:  # noqa: ANN001
    weak = pair["move_x1"].with_gain(0.1 * pair["move_x1"].gain)
    (report,) = verify_at_scale(dataclasses.replace(pair, policies=(weak,)), FAST, params, balancing)
    assert not report.passed
    assert report.failures > report.sample_count // 2
    index = report.failing_sample
    assert index is not None and report.outcome.margin[index] == report.worst_margin < 0.0
    assert "failed" in report.summary() and f"sample {index}" in report.summary()


def test_oversized_start_domain_fails(pair: PolicySet, params, balancing) -> None:  # noqa: ANN001
    policy = pair["move_x1"]
    domain_p = np.array(policy.domain_P)
    domain_p[0] /= 25.0  # S five times larger than the D(t), D'(t) it must stay in
    grown = dataclasses.replace(policy, domain_P=domain_p)
    (report,) = verify_at_scale(dataclasses.replace(pair, policies=(grown,)), FAST, params, balancing)
    assert not report.passed
    assert report.outcome.outer_radius.max() > 1.0


def test_domains_five_times_larger_fail(pair: PolicySet, params, balancing) -> None:  # noqa: ANN001
    big = pair.rescaled(5.0 * SCALE_M).subset(["move_x1"])
    (report,) = verify_at_scale(big, FAST, params, balancing)
    assert not report.passed
    assert report.outcome.peak_lean_rad.max() > math.radians(10.0) or report.outcome.outer_radius.max() > 1.0


def test_resimulation_reproduces_stored_samples(pair: PolicySet, pair_reports, params, balancing) -> None:  # noqa: ANN001
    report = pair_reports[1]
    indices = np.random.default_rng(1).choice(report.sample_count, size=7, replace=False)
    again = resimulate(pair["move_x1"], report, FAST, params, balancing, pair.outer_period_s, indices)
    stored = report.outcome.subset(indices)
    assert again.matches(stored, atol=RESIM_ATOL)
    np.testing.assert_allclose(again.outer_radius, stored.outer_radius, atol=RESIM_ATOL)
    # a different policy does not reproduce them
    other = resimulate(pair["move_x1"].scaled(0.7), report, FAST, params, balancing, pair.outer_period_s, indices)
    assert not other.matches(stored, atol=RESIM_ATOL)


def test_sizing_finds_a_verified_scale(small_policies: PolicySet, params, balancing) -> None:  # noqa: ANN001
    config = dataclasses.replace(FAST, min_scale_m=0.05, max_scale_m=0.3, bisection_steps=1, screening_samples=8)
    calls = []
    result = verify_policies(small_policies.subset(["rest", "move_x1"]), config, params, balancing,
                             progress=lambda *a: calls.append(a))
    assert result.verified
    assert result.scale_m == pytest.approx(0.3)  # the small palette verifies well above this
    assert result.policies.domain_scale_m == result.scale_m
    assert result.trials[-1].scale_m == result.scale_m and not result.trials[-1].screening
    assert any(t.screening for t in result.trials)
    assert [r.name for r in result.reports] == ["rest", "move_x1"]
    assert all(r.sample_count == config.samples_per_policy for r in result.reports)
    assert calls and calls[-1][1] == calls[-1][2]
    assert "trim-domain scale 0.3000 m" in result.summary()


def test_infeasible_policy_is_named(pair: PolicySet, params, balancing) -> None:  # noqa: ANN001
    weak = pair["move_x1"].with_gain(0.1 * pair["move_x1"].gain)
    broken = dataclasses.replace(pair, policies=(pair["rest"], weak))
    config = dataclasses.replace(FAST, min_scale_m=0.1, max_scale_m=0.2, bisection_steps=0)
    with pytest.raises(InfeasibleError, match=r"fail at the minimum trim-domain scale 0\.1000 m: move_x1 "):
        verify_policies(broken, config, params, balancing)
    fixed = dataclasses.replace(config, size_domains=False)
    with pytest.raises(InfeasibleError, match="the given trim-domain scale"):
        verify_policies(broken, fixed, params, balancing)


def test_results_identical_for_one_and_two_workers(pair: PolicySet, params, balancing) -> None:  # noqa: ANN001
    config = dataclasses.replace(FAST, size_domains=False, jit=True)
    one = verify_policies(pair, config, params, balancing)
    two = verify_policies(pair, dataclasses.replace(config, workers=2), params, balancing)
    _assert_same(one.reports, two.reports)


def _assert_same(first, second) -> None:  # noqa: ANN001
    assert [r.name for r in first] == [r.name for r in second]
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a.initial_state, b.initial_state)
        np.testing.assert_array_equal(a.samples.noise_seed, b.samples.noise_seed)
        for field in ("outer_radius", "goal_radius", "peak_lean_rad"):
            np.testing.assert_array_equal(getattr(a.outcome, field), getattr(b.outcome, field))


def test_runs_on_a_dask_cluster(pair: PolicySet, pair_reports, params, balancing) -> None:  # noqa: ANN001
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            on_executor = verify_at_scale(pair, FAST, params, balancing, executor=client.get_executor())
            on_client = verify_at_scale(pair, FAST, params, balancing, executor=client)
    _assert_same(on_executor, pair_reports)
    _assert_same(on_client, pair_reports)


def test_verification_config_parses_and_rejects() -> None:
    config = parse_section(VerificationConfig, {"surface_samples": 50, "noise": {"position_std": [0, 0, 0.01, 0.01]}},
                           source="v.yaml", path="verification")
    assert config.samples_per_orientation == 8 + 50 + 20 + 8 + config.switch_samples
    assert config.samples_per_policy == 2 * config.samples_per_orientation
    assert VerificationConfig().samples_per_orientation >= 100
    with pytest.raises(ConfigError, match="min_scale_m"):
        parse_section(VerificationConfig, {"min_scale_m": 0.8, "max_scale_m": 0.5}, source="v.yaml",
                      path="verification")
    with pytest.raises(ConfigError, match="verification.bracket_factor"):
        parse_section(VerificationConfig, {"bracket_factor": 1.0}, source="v.yaml", path="verification")


@pytest.mark.slow
def test_the_whole_default_palette_verifies(default_policies, params, balancing) -> None:
    """Acceptance: every policy of the default palette passes with the default verification config.

    At the chosen scale only: the ladder above it (the default) is measured by ``bench --suite verify``.
    """
    result = verify_policies(default_policies, VerificationConfig(ladder=False), params, balancing)
    assert result.verified, result.summary()
    assert len(result.reports) == len(default_policies)
    assert all(report.sample_count >= 100 for report in result.reports)
