"""Memoised footprints: shadows per policy, runs per template and phase, one :class:`Footprints` per rung.

Whatever order the templates and phases are asked for in, the memo must hold
exactly what rasterising every template at once gives.
"""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.library.footprint import (
    FootprintRuns,
    Footprints,
    ScaledFootprints,
    clear_templates,
    free_run_lengths,
    policy_shadows,
    quarter_turn_anchors,
    rasterise,
    start_xy_inverses,
    swept_shadows,
    xy_inverses,
)
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.library.templates import TURNS
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.trim_domain import planar_quarter_turn

RESOLUTION_M = 0.05
"""Cell side of the rasterisations (m)."""

PHASES = [(0.0, 0.0), (0.5, 0.0), (0.25, 0.75)]
"""Grid-point phases asked for."""

INVERSE_RTOL = 1e-12
"""Difference allowed between ``f² P^{-1}`` and ``(P / f²)^{-1}``, relative to the largest entry (rounding only)."""


@pytest.fixture(scope="module")
def policies(lab_policies: PolicySet) -> PolicySet:
    return lab_policies.subset(["rest", "cruise_x_slow", "move_x1", "turn_left_fast", "bridge_diag_quarter"])


def assert_same_runs(got: FootprintRuns, expected: FootprintRuns) -> None:
    for name in ("template_ids", "row", "col", "length", "offsets"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)
    assert got.phase == expected.phase and got.resolution_m == expected.resolution_m


def test_runs_asked_for_piecemeal_equal_all_at_once(policies: PolicySet) -> None:
    footprints = Footprints(policies, "outer")
    ids = footprints.template_ids
    first, second = ids[::3], ids[1::2]
    part = footprints.runs_many(RESOLUTION_M, PHASES[:2], first)
    assert [r.template_ids.tolist() for r in part] == [first.tolist()] * 2
    footprints.runs_many(RESOLUTION_M, PHASES[1:], second)
    everything = swept_shadows(policies, "outer", ids)
    for phase in PHASES:
        assert_same_runs(footprints.runs(RESOLUTION_M, phase), rasterise(everything, RESOLUTION_M, phase))
        subset = footprints.runs_many(RESOLUTION_M, [phase], second)[0]
        assert_same_runs(subset, rasterise(swept_shadows(policies, "outer", second), RESOLUTION_M, phase))


def test_shadows_turn_like_the_rotation_matrices(policies: PolicySet) -> None:
    shadows = swept_shadows(policies, "outer")
    parts = policy_shadows(policies.policies, "outer")
    for slot, template in enumerate(shadows.template_ids.tolist()):
        part, rotation = parts[template // TURNS], planar_quarter_turn(template % TURNS)
        select = shadows.slot == slot
        np.testing.assert_array_equal(shadows.center[select], part.center @ rotation.T)
        np.testing.assert_array_equal(shadows.inverse[select], rotation @ part.inverse @ rotation.T)
        np.testing.assert_array_equal(shadows.margin[select], part.margin)


def test_reach_of_a_subset_bounds_its_runs(policies: PolicySet) -> None:
    footprints = Footprints(policies, "outer")
    ids = footprints.template_ids[-4:]
    runs = footprints.runs_many(RESOLUTION_M, [(0.5, 0.5)], ids)[0]
    assert runs.reach <= footprints.reach_cells(RESOLUTION_M, ids) <= footprints.reach_cells(RESOLUTION_M)


def test_scaled_footprints_are_reused_without_changing_the_library(policies: PolicySet) -> None:
    occupied = np.zeros((50, 60), dtype=bool)
    occupied[20:30, 25:32] = True
    room = OccupancyMap.from_array(occupied, RESOLUTION_M, (-0.52, -0.47), source="memo room")
    scales = ScaledPalette.build(policies, [policies.domain_scale_m, 1.5 * policies.domain_scale_m])
    config = InstantiateConfig(max_iterations=2, coverage_samples=2000)
    fresh = instantiate(scales, room, config)
    memo = ScaledFootprints(scales, config.collision_domain)
    for _ in range(2):
        again = instantiate(scales, room, config, footprints=memo)
        np.testing.assert_array_equal(again.policy, fresh.policy)
        np.testing.assert_array_equal(again.turns, fresh.turns)
        np.testing.assert_array_equal(again.origin, fresh.origin)
        assert [r.coverage for r in again.history] == [r.coverage for r in fresh.history]
        assert [r.tested for r in again.history] == [r.tested for r in fresh.history]
    assert len(set(fresh.scale_m.tolist())) == 2
    assert not memo.matches(ScaledPalette.build(policies, [policies.domain_scale_m]), "outer")


def test_turned_templates_are_tested_as_unturned_ones_on_the_turned_grid(policies: PolicySet) -> None:
    """A turned template's clear test, by quarter turns of the grid, equals the test with its own rasterisation."""
    rng = np.random.default_rng(3)
    blocked = np.pad(rng.random((70, 90)) < 0.04, 30, constant_values=True)
    footprints = Footprints(policies, "outer")
    ids = footprints.template_ids
    anchors = np.stack([rng.integers(30, 100, 200), rng.integers(30, 120, 200)], axis=1)
    for phase in [*PHASES, (0.4, 0.9)]:
        phases = np.tile(np.asarray(phase), (anchors.shape[0], 1))
        direct = clear_templates(free_run_lengths(blocked), anchors, footprints.runs(RESOLUTION_M, phase))
        cells, at, shape = anchors, phases, blocked.shape
        for turns in range(TURNS):
            if turns:
                cells, at, shape = quarter_turn_anchors(cells, at, shape)
            assert np.unique(at, axis=0).shape[0] == 1
            turned = ids % TURNS == turns
            if not np.any(turned):
                continue
            grid = free_run_lengths(np.ascontiguousarray(np.rot90(blocked, turns)))
            assert grid.shape == shape
            runs = footprints.unturned_runs(RESOLUTION_M, [tuple(at[0])], ids[turned] // TURNS)[0]
            np.testing.assert_array_equal(clear_templates(grid, cells, runs), direct[:, turned], err_msg=f"{turns}")


def test_unturned_runs_equal_the_template_memo(policies: PolicySet) -> None:
    """The per-policy memo of the unturned templates holds what :meth:`Footprints.runs_many` rasterises."""
    footprints = Footprints(policies, "outer")
    every = np.arange(len(policies))
    footprints.unturned_runs(RESOLUTION_M, PHASES[:1], every[::2])
    for phase in PHASES:
        got = footprints.unturned_runs(RESOLUTION_M, [phase], every)[0]
        assert_same_runs(got, Footprints(policies, "outer").runs_many(RESOLUTION_M, [phase], every * TURNS)[0])


def test_shadows_of_many_policies_equal_one_at_a_time(policies: PolicySet) -> None:
    """Decimating the samples of several policies at once keeps each policy's own samples and margins."""
    together = policy_shadows(policies.policies, "outer")
    for policy, shadow in zip(policies.policies, together):
        alone = policy_shadows([policy], "outer")[0]
        for name in ("center", "inverse", "margin"):
            np.testing.assert_array_equal(getattr(shadow, name), getattr(alone, name), err_msg=name)


def test_rungs_rasterise_like_their_own_palettes(policies: PolicySet) -> None:
    """A rung's footprints (inverses scaled from the base palette's) are those of the rescaled palette."""
    scales = ScaledPalette.build(policies, [policies.domain_scale_m, 1.7 * policies.domain_scale_m])
    scaled = ScaledFootprints(scales, "outer")
    block = len(policies)
    for rung, footprints in enumerate(scaled.rungs):
        own = Footprints(scales.policies.subset(scales.policies.names[rung * block : (rung + 1) * block]), "outer")
        expected = own.shadows.inverse
        scale = np.abs(expected).max(axis=(1, 2), keepdims=True)
        np.testing.assert_allclose(footprints.shadows.inverse / scale, expected / scale, rtol=0.0, atol=INVERSE_RTOL)
        for phase in PHASES:
            assert_same_runs(footprints.runs(RESOLUTION_M, phase), own.runs(RESOLUTION_M, phase))


def test_start_inverses_are_the_first_of_every_sample_inverse(policies: PolicySet) -> None:
    """Inverting the first sampled domains alone gives the numbers of inverting every sample."""
    for domain in ("outer", "domain"):
        every = np.array([inverse[0] for inverse in xy_inverses(policies.policies, domain)])
        np.testing.assert_array_equal(start_xy_inverses(policies.policies, domain), every)


def test_clear_templates_memo_per_table_width(policies: PolicySet) -> None:
    """The runs' flat cell offsets are memoised per table width: two widths, two answers."""
    runs = Footprints(policies, "outer").runs(RESOLUTION_M)
    for width in (50, 80, 50):
        np.testing.assert_array_equal(runs.flat_cells(width), runs.row * width + runs.col)
    np.testing.assert_array_equal(runs.lengths_as(np.dtype(np.int32)), runs.length)
    assert runs.lengths_as(np.dtype(np.int32)).dtype == np.int32
    assert runs.lengths_as(np.dtype(np.int8)).dtype in (np.int8, runs.length.dtype)


def test_rungs_without_decimation_keep_every_sample(policies: PolicySet) -> None:
    """With no sweep tolerance no rung searches a stride: each rung's shadows are every sample of its policies."""
    scales = ScaledPalette.build(policies, [policies.domain_scale_m, 1.7 * policies.domain_scale_m])
    scaled = ScaledFootprints(scales, "outer", tolerance_m=0.0)
    block = len(policies)
    for rung, footprints in enumerate(scaled.rungs):
        own = policy_shadows(scales.policies.policies[rung * block : (rung + 1) * block], "outer", tolerance_m=0.0)
        every = np.arange(block) * TURNS
        got = footprints.shadows_of(every)
        np.testing.assert_array_equal(got.center, np.concatenate([shadow.center for shadow in own]))
        np.testing.assert_array_equal(got.margin, np.concatenate([shadow.margin for shadow in own]))
        expected = np.concatenate([shadow.inverse for shadow in own])
        scale = np.abs(expected).max(axis=(1, 2), keepdims=True)
        np.testing.assert_allclose(got.inverse / scale, expected / scale, rtol=0.0, atol=INVERSE_RTOL)
