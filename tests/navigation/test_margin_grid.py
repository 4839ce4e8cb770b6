"""The margin grids: rest trims and one-step bridges at d/8 and d/16, near obstacles only, joined to the library."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballbotnav.graph.build import build_graph
from ballbotnav.library.coverage import sample_region
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import Planner
from ballbotnav.policies.policy import PolicySet

D_M = 0.5
"""The default palette's grid step d (m)."""
REGULAR_M = D_M / 4
"""The last regular grid of three."""
MARGIN_M = D_M / 16
"""The finest margin grid of the default palette (its d/16 bridges)."""
THREE_GRIDS = InstantiateConfig(coverage_samples=3000)
"""The default instantiation: three grids, then the margin grids within 0.2 m of obstacles."""
NO_MARGIN = dataclasses.replace(THREE_GRIDS, margin_within_m=None)
GOAL = (2.0, 2.0)
FOOTPRINT_M = 0.25
DISTANCE_SLACK_M = 1e-9
EIGHTH_BRIDGES = ("bridge_x_eighth", "bridge_diag_eighth")
SIXTEENTH_BRIDGES = ("bridge_x_sixteenth", "bridge_diag_sixteenth")
MARGIN_BRIDGES = (*EIGHTH_BRIDGES, *SIXTEENTH_BRIDGES)


@pytest.fixture(scope="module")
def with_margin(lab_policies: PolicySet, lab_map: OccupancyMap) -> Library:
    return instantiate(lab_policies, lab_map, THREE_GRIDS)


@pytest.fixture(scope="module")
def without_margin(lab_policies: PolicySet, lab_map: OccupancyMap) -> Library:
    return instantiate(lab_policies, lab_map, NO_MARGIN)


def _on_margin_only(library: Library, regular_m: float = REGULAR_M) -> np.ndarray:
    """Instances whose grid point lies on a margin grid but not on the last regular grid."""
    steps = np.round(library.origin / regular_m, 6)
    return np.any(np.abs(steps - np.round(steps)) > 1e-6, axis=1)


def test_the_margin_grids_hold_rest_trims_and_their_bridges_near_obstacles(
    with_margin: Library, without_margin: Library, lab_map: OccupancyMap
) -> None:
    assert with_margin.grid_spacing_m == pytest.approx(MARGIN_M)
    assert without_margin.grid_spacing_m == pytest.approx(REGULAR_M)
    margin = _on_margin_only(with_margin)
    names = np.array(with_margin.palette)[with_margin.policy]
    kinds = set(names[margin])
    assert margin.any() and kinds <= {"rest", *MARGIN_BRIDGES} and "rest" in kinds
    assert kinds & set(EIGHTH_BRIDGES) and kinds & set(SIXTEENTH_BRIDGES)
    assert not np.isin(names[~margin], MARGIN_BRIDGES).any()  # the margin bridges start on margin grids only
    sixteenth = np.isin(names, SIXTEENTH_BRIDGES)
    assert not np.any(sixteenth & ~_on_margin_only(with_margin, D_M / 8))  # and those of d/16 on the d/16 grid
    inflated = lab_map.inflated(FOOTPRINT_M)
    clearance = np.sqrt(_squared_distance_to_obstacles(inflated, with_margin.origin[margin]))
    assert np.all(clearance <= THREE_GRIDS.margin_within_m + inflated.resolution_m * np.sqrt(2) + DISTANCE_SLACK_M)
    # the other instances are exactly the library without the margin grid
    rest_of_it = {(tuple(np.round(o, 9)), p, t) for o, p, t in zip(
        with_margin.origin[~margin], names[~margin], with_margin.turns[~margin])}
    before = {(tuple(np.round(o, 9)), p, t) for o, p, t in zip(
        without_margin.origin, np.array(without_margin.palette)[without_margin.policy], without_margin.turns)}
    assert rest_of_it == before


def test_the_margin_grid_adds_reach(with_margin: Library, without_margin: Library, lab_map: OccupancyMap) -> None:
    """Its rest instances reach the goal through the eighth bridges, and hold rest states nothing else did."""
    states = sample_region(lab_map.inflated(FOOTPRINT_M), (0.0, 0.0), 2000, 7)
    reach = {}
    for name, library in (("with", with_margin), ("without", without_margin)):
        tree = Planner(library, build_graph(library), occupancy=lab_map).tree(GOAL)
        reaching = np.flatnonzero(tree.reachable)
        sub = dataclasses.replace(
            library, policy=library.policy[reaching], turns=library.turns[reaching], origin=library.origin[reaching]
        )
        reach[name] = sub.start_index().covered(states)
        if name == "with":
            margin_rest = _on_margin_only(library) & (np.array(library.palette)[library.policy] == "rest")
            assert np.mean(tree.reachable[margin_rest]) > 0.5  # joined to the library, not islands
    assert np.all(reach["with"] | ~reach["without"])  # nothing lost
    assert np.mean(reach["with"]) > np.mean(reach["without"])


def test_no_margin_grid_without_bridges_made_for_it(lab_policies: PolicySet, lab_map: OccupancyMap) -> None:
    """Without the d/8 bridges there is none (the d/16 ones alone cannot reach the d/4 grid); one or two
    regular grids get none; with the d/8 bridges alone there is one, of d/8."""
    no_eighths = lab_policies.subset([n for n in lab_policies.names if n not in EIGHTH_BRIDGES])
    library = instantiate(no_eighths, lab_map, THREE_GRIDS)
    assert library.grid_spacing_m == pytest.approx(REGULAR_M) and not _on_margin_only(library).any()
    for grids in (1, 2):
        fewer = instantiate(lab_policies, lab_map, InstantiateConfig(max_iterations=grids, coverage_samples=1000))
        assert fewer.grid_spacing_m == pytest.approx(D_M / 2 ** (grids - 1))
    only_eighths = lab_policies.subset([n for n in lab_policies.names if n not in SIXTEENTH_BRIDGES])
    one_margin = instantiate(only_eighths, lab_map, THREE_GRIDS)
    assert one_margin.grid_spacing_m == pytest.approx(D_M / 8) and _on_margin_only(one_margin).any()


def _squared_distance_to_obstacles(occupancy: OccupancyMap, points: np.ndarray) -> np.ndarray:
    """Brute force: squared distance from each point to the nearest occupied cell centre (m²)."""
    rows, cols = np.nonzero(occupancy.occupied)
    centres = np.stack([cols, rows], axis=1) * occupancy.resolution_m + np.asarray(occupancy.origin_xy) + (
        0.5 * occupancy.resolution_m
    )
    return np.min(np.sum((points[:, None, :] - centres[None, :, :]) ** 2, axis=2), axis=1)


def test_points_too_near_an_obstacle_are_skipped_without_losing_an_instance(
    with_margin: Library, lab_policies: PolicySet, lab_map: OccupancyMap, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The margin grids skip points nearer to an obstacle than any start domain reaches: testing them all
    gives the same library."""
    from ballbotnav.library import instantiation

    monkeypatch.setattr(instantiation, "_smallest_start_radius", lambda footprints, template_ids: 0.0)
    every_point = instantiate(lab_policies, lab_map, THREE_GRIDS)
    np.testing.assert_array_equal(every_point.policy, with_margin.policy)
    np.testing.assert_array_equal(every_point.turns, with_margin.turns)
    np.testing.assert_allclose(every_point.origin, with_margin.origin, rtol=0.0, atol=0.0)
    tested = [h.tested for h in every_point.history]
    assert tested[-1] > with_margin.history[-1].tested  # the skip did leave points out
