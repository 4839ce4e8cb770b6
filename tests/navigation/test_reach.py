"""Reach estimates against brute force: every sample tested against every node by its own levels."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballbotnav.library.coverage import sample_region
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.planner import PlanTree
from ballbotnav.planning.reach import estimate_reach, reach_index
from ballbotnav.planning.settings import ApproachConfig, ReachConfig
from ballbotnav.policies.settings import VerificationConfig

LEVEL_TOL = 1e-9
SAMPLES = 300


@pytest.fixture(scope="module")
def gated(lab_library: Library) -> Library:
    region = VerificationConfig().switch_region
    return dataclasses.replace(lab_library, policies=dataclasses.replace(lab_library.policies, switch_region=region))


@pytest.fixture(scope="module")
def inflated(lab_map: OccupancyMap) -> OccupancyMap:
    return lab_map.inflated(BallbotParams().footprint_radius_m)


def _brute_force_levels(library: Library, tree: PlanTree, states: np.ndarray) -> np.ndarray:
    """(n, R) start-domain levels of every state in every reaching node, one node at a time."""
    reaching = np.flatnonzero(tree.reachable)
    return np.stack([library.instance(int(k)).levels(0.0, states) for k in reaching], axis=1)


def test_start_domain_and_switch_region_reach_match_brute_force(gated: Library, lab_tree: PlanTree,
                                                                inflated: OccupancyMap) -> None:
    states = sample_region(inflated, (0.1, 0.1), SAMPLES, 3)
    levels = _brute_force_levels(gated, lab_tree, states)
    np.testing.assert_array_equal(reach_index(gated, lab_tree).covered(states), np.any(levels <= 1.0, axis=1))
    region = gated.policies.switch_region
    shrunk = reach_index(gated, lab_tree, region.ratio, region.box).covered(states)
    np.testing.assert_array_equal(shrunk, np.any(levels <= region.ratio**2, axis=1))


@pytest.mark.parametrize("candidates", [64, 3, 1])
def test_batched_approach_matches_single_moves(gated: Library, lab_tree: PlanTree, inflated: OccupancyMap,
                                               candidates: int) -> None:
    """Few candidates put ties (rest trims of several headings share a centre) at the cut: the k-d tree asks again."""
    approach = Approach(gated, inflated, ApproachConfig(candidates=candidates))
    states = sample_region(inflated, (0.0, 0.0), SAMPLES, 4)
    single = np.array([approach.move(lab_tree, 0.0, s) is not None for s in states])
    np.testing.assert_array_equal(approach.can_approach(lab_tree, states[:, :2]), single)


def test_reach_report_orders_and_bounds(gated: Library, lab_library: Library, lab_tree: PlanTree,
                                        inflated: OccupancyMap) -> None:
    report = estimate_reach(gated, lab_tree, inflated, ReachConfig(samples=SAMPLES, seed=1))
    assert 0.0 <= report.switch_region <= report.start_domain <= report.coverage <= 1.0
    assert report.switch_region <= report.approach <= 1.0
    ungated = estimate_reach(lab_library, lab_tree, inflated, ReachConfig(samples=SAMPLES, seed=1))
    assert ungated.switch_region == ungated.start_domain == report.start_domain
    assert estimate_reach(gated, lab_tree, inflated, ReachConfig(samples=0)).samples == 0


def test_reach_drops_when_the_goal_is_walled_off(gated: Library, lab_tree: PlanTree, inflated: OccupancyMap) -> None:
    """A tree in which no node reaches the goal but the goal node itself has almost no reach."""
    lonely = dataclasses.replace(
        lab_tree, next=np.full(lab_tree.nodes, -1), cost_to_go=np.where(
            np.arange(lab_tree.nodes) == lab_tree.goal_node, 0.0, np.inf
        )
    )
    report = estimate_reach(gated, lonely, inflated, ReachConfig(samples=SAMPLES, seed=2))
    full = estimate_reach(gated, lab_tree, inflated, ReachConfig(samples=SAMPLES, seed=2))
    assert report.start_domain < full.start_domain
    assert report.coverage == full.coverage >= full.start_domain > report.start_domain  # every node counts


def test_coverage_matches_brute_force(gated: Library, lab_tree: PlanTree, inflated: OccupancyMap) -> None:
    """``coverage``: rest states in the start domain of any instance, tested one instance at a time."""
    config = ReachConfig(samples=SAMPLES, seed=5)
    report = estimate_reach(gated, lab_tree, inflated, config)
    rest = sample_region(inflated, (0.0, 0.0), SAMPLES, np.random.default_rng(config.seed))
    inside = np.zeros(SAMPLES, dtype=bool)
    for k in range(len(gated)):
        inside |= gated.instance(k).levels(0.0, rest) <= 1.0
    assert report.coverage == float(np.mean(inside))


def test_routes_reach_behind_obstacles_and_agree_with_connectivity(gated: Library, lab_tree: PlanTree,
                                                                   inflated: OccupancyMap) -> None:
    """Against scipy.ndimage.label: a free cell has a route exactly when its component holds a target centre."""
    from scipy import ndimage

    approach = Approach(gated, inflated)
    field = approach._routes(lab_tree)
    labels, _ = ndimage.label(~np.asarray(inflated.occupied), structure=np.ones((3, 3)))
    targets = np.asarray(gated.origin)[approach._reaching_rest_nodes(lab_tree)]
    cells = inflated.world_to_cell(targets)
    good = {int(labels[r, c]) for r, c in cells if labels[r, c] > 0}
    states = sample_region(inflated, (0.0, 0.0), SAMPLES, 9)
    cell = inflated.world_to_cell(states[:, :2])
    expected = np.isin(labels[cell[:, 0], cell[:, 1]], list(good))
    np.testing.assert_array_equal(field.connected(states[:, :2]), expected)


@pytest.mark.parametrize("count", [1, 3, 8])
def test_nearest_targets_are_a_stable_sort_of_every_distance(gated: Library, lab_tree: PlanTree,
                                                            inflated: OccupancyMap, count: int) -> None:
    """The k-d tree's candidates against a stable argsort of the distance to every target (ties: lower index)."""
    approach = Approach(gated, inflated, ApproachConfig(max_distance_m=1.0))
    nodes = approach._reaching_rest_nodes(lab_tree)
    centres = np.asarray(gated.origin)[nodes]
    # points on and between lattice points: many targets tie, in several directions
    grid = np.stack(np.meshgrid(np.arange(0.25, 3.6, 0.125), np.arange(0.25, 3.6, 0.25)), axis=-1).reshape(-1, 2)
    ranked, distance = approach._nearest_targets(grid, count)
    every = np.hypot(*np.moveaxis(centres[None, :, :] - grid[:, None, :], -1, 0))
    every[every > 1.0] = np.inf
    want = np.argsort(every, axis=1, kind="stable")[:, :count]
    want_distance = np.take_along_axis(every, want, axis=1)
    np.testing.assert_array_equal(distance, want_distance)
    finite = np.isfinite(want_distance)
    np.testing.assert_array_equal(ranked[finite], want[finite])
