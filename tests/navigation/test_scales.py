"""Multi-scale libraries: the palette at every ladder rung, tiled with pruning, against one rung at a time."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballbotnav.artifacts.library_io import load_library, save_library
from ballbotnav.graph.build import build_graph
from ballbotnav.library.coverage import sample_region
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.scales import SCALE_RTOL, ScaledPalette, distinct_rungs, scaled_name
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.library.templates import TURNS
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.policies.policy import PolicySet

RUNGS_M = (0.3, 0.24, 0.15)
"""Rungs of the test palette (m): 0.3 -> 0.24 is one goal-ratio step, 0.24 -> 0.15 is wider."""

SUBSET = ("rest", "cruise_x_slow", "start_x_slow", "stop_x_slow", "move_x1", "move_diag1")
CONFIG = InstantiateConfig(max_iterations=2, coverage_samples=3000, refined_instance_budget=10**9)
"""Every rung on every grid: what each rung alone would give."""
SCALE_ATOL = 1e-12


@pytest.fixture(scope="module")
def base(lab_policies: PolicySet) -> PolicySet:
    return lab_policies.subset([n for n in SUBSET if n in lab_policies.names])


@pytest.fixture(scope="module")
def scaled(base: PolicySet) -> ScaledPalette:
    return ScaledPalette.build(base, RUNGS_M[::-1])


@pytest.fixture(scope="module")
def library(scaled: ScaledPalette, lab_map: OccupancyMap) -> Library:
    return instantiate(scaled, lab_map, CONFIG)


def test_scaled_palette_layout(base: PolicySet, scaled: ScaledPalette) -> None:
    assert scaled.scales_m == RUNGS_M  # largest first, whatever order they were given in
    assert len(scaled.policies) == len(RUNGS_M) * len(base)
    assert scaled.policies.names[0] == scaled_name(base.names[0], RUNGS_M[0]) == f"{base.names[0]}@0.3m"
    index = np.arange(len(scaled.policies))
    np.testing.assert_array_equal(scaled.index(scaled.base_index(index), scaled.scale_of(index)), index)
    for k in (0, len(base) + 1, len(scaled.policies) - 1):
        policy, original = scaled.policies.policies[k], base.policies[int(scaled.base_index(k))]
        factor = float(scaled.scale_of(k)) / base.domain_scale_m
        np.testing.assert_allclose(policy.domain_P, original.domain_P / factor**2)
        assert policy.primitive == original.primitive
    with pytest.raises(ValueError, match="not a rung"):
        scaled.index(np.array([0]), np.array([0.2]))
    # scales a rounding away from their rung (as read back from a file), in any order: the table of every
    # (scale, rung) comparison is the brute force
    rng = np.random.default_rng(2)
    base_index = rng.integers(0, len(base), 500)
    rung = rng.integers(0, len(RUNGS_M), 500)
    scale = np.asarray(RUNGS_M)[rung] * (1.0 + rng.uniform(-0.5, 0.5, 500) * SCALE_RTOL)
    table = np.abs(scale[:, None] - np.asarray(RUNGS_M)[None, :]) <= SCALE_RTOL * np.asarray(RUNGS_M)[None, :]
    np.testing.assert_array_equal(scaled.index(base_index, scale), np.argmax(table, axis=1) * len(base) + base_index)
    with pytest.raises(ValueError, match="not a rung"):
        scaled.index(np.array([0, 1]), np.array([RUNGS_M[0], np.nan]))


def test_rungs_are_sorted_and_distinct() -> None:
    assert distinct_rungs([0.15, 0.3, 0.1501, 0.3]) == (0.3, 0.1501)  # the larger of two near-equal rungs
    with pytest.raises(ValueError):
        distinct_rungs([])
    with pytest.raises(ValueError):
        distinct_rungs([0.1, -1.0])


def _instances(library: Library, mask: np.ndarray) -> set[tuple[int, int, int, int]]:
    lattice = np.round(library.origin[mask] / library.grid_spacing_m).astype(int)
    return set(zip(lattice[:, 0], lattice[:, 1], library.base_policy[mask], library.turns[mask]))


def test_each_rung_equals_tiling_that_rung_alone(
    library: Library, scaled: ScaledPalette, lab_map: OccupancyMap
) -> None:
    """The pruned multi-scale test keeps exactly what tiling each rescaled palette on its own keeps."""
    assert library.scales is scaled
    for rung in RUNGS_M:
        alone = instantiate(scaled.base.rescaled(rung), lab_map, CONFIG)
        assert alone.grid_spacing_m == library.grid_spacing_m
        mine = _instances(library, np.abs(library.scale_m - rung) < SCALE_ATOL)
        assert mine == _instances(alone, np.ones(len(alone), dtype=bool)), rung
    counts = [int(np.count_nonzero(np.abs(library.scale_m - r) < SCALE_ATOL)) for r in RUNGS_M]
    assert 0 < counts[0] < counts[1] < counts[2]  # larger domains fit in fewer places, and some fit


def test_coverage_grows_with_the_larger_rungs(library: Library, scaled: ScaledPalette, lab_map: OccupancyMap) -> None:
    small = instantiate(scaled.base, lab_map, CONFIG)
    assert library.coverage > small.coverage
    states = sample_region(lab_map.inflated(0.25), (0.1, 0.1), 2000, 3)
    err = states[:, None, :] - library.start_center[None, :, :]
    brute = np.any(np.einsum("nki,kij,nkj->nk", err, library.start_shapes(), err) <= 1.0, axis=1)
    np.testing.assert_array_equal(library.start_index().covered(states), brute)


def test_graph_steps_down_at_most_one_goal_ratio(library: Library, scaled: ScaledPalette) -> None:
    """A goal domain at scale s fits a start domain at s' iff s' >= goal_ratio s: no edge skips down further."""
    graph = build_graph(library)
    source = np.repeat(np.arange(graph.nodes), np.diff(graph.indptr))
    ratio = library.scale_m[graph.indices] / library.scale_m[source]
    goal_ratio = scaled.base.goal_ratio
    assert np.all(ratio >= goal_ratio - 1e-9)
    assert np.any(np.isclose(ratio, RUNGS_M[1] / RUNGS_M[0]))  # one rung down (0.3 -> 0.24) is used
    assert not np.any(np.isclose(ratio, RUNGS_M[2] / RUNGS_M[1]))  # 0.24 -> 0.15 is more than one goal ratio
    assert np.any(ratio > 1.0)  # and chains can climb


def test_library_artifact_keeps_scales(library: Library, lab_map: OccupancyMap, tmp_path) -> None:  # noqa: ANN001
    path = tmp_path / "library.h5"
    save_library(path, library, lab_map, config_yaml="{}\n")
    loaded, _, _ = load_library(path)
    assert loaded.scales is not None and loaded.scales.scales_m == RUNGS_M
    np.testing.assert_array_equal(loaded.policy, library.policy)
    np.testing.assert_array_equal(loaded.scale_m, library.scale_m)
    assert loaded.palette == library.palette
    np.testing.assert_allclose(loaded.start_shapes(), library.start_shapes())
    assert len(loaded.base_palette) * TURNS * len(RUNGS_M) == loaded.templates.start_center.shape[0]


def test_goal_set_tree_is_the_cheapest_of_single_goal_trees(library: Library, lab_map: OccupancyMap) -> None:
    """Multi-source Dijkstra from the goal set equals, node by node, the best of one tree per goal node."""
    from ballbotnav.planning.planner import Planner

    planner = Planner(library, build_graph(library), occupancy=lab_map)
    goal = np.array([2.0, 2.0, 0.0, 0.0])
    goal_set = planner.goal_set(goal)
    assert goal_set.size >= 2  # the rest trim at (2, 2) at more than one rung
    trims = planner.trim_nodes
    err = goal - library.goal_center[trims]
    holds = np.einsum("ni,nij,nj->n", err, library.goal_shapes(trims), err) <= 1.0
    np.testing.assert_array_equal(goal_set, trims[holds])
    tree = planner.tree(goal)
    np.testing.assert_array_equal(tree.goal_nodes, goal_set)
    assert tree.goal_node in goal_set
    single = np.min([planner.tree_to_node(int(g)).cost_to_go for g in goal_set], axis=0)
    np.testing.assert_allclose(tree.cost_to_go, single)
    for node in np.flatnonzero(tree.reachable)[:: max(1, int(tree.reachable.sum()) // 50)]:
        path = tree.path_from(int(node))
        assert tree.is_goal(int(path[-1])) and not any(tree.is_goal(int(n)) for n in path[:-1])


def test_templates_at_scales_equal_templates_of_the_scaled_palette(scaled: ScaledPalette) -> None:
    from ballbotnav.library.templates import PaletteTemplates

    factors = [r / scaled.base.domain_scale_m for r in scaled.scales_m]
    fast = PaletteTemplates.from_policies(scaled.base).at_scales(factors, scaled.policies.names)
    slow = PaletteTemplates.from_policies(scaled.policies)
    assert isinstance(scaled.templates(), PaletteTemplates)
    np.testing.assert_array_equal(scaled.templates().start_shape, slow.start_shape)
    for field in ("policy", "turns", "start_shape", "goal_shape", "start_vector", "end_vector", "distinct"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(slow, field), err_msg=field)
    block = fast.block(len(scaled.base), len(scaled.base))
    np.testing.assert_array_equal(block.start_shape, PaletteTemplates.from_policies(
        scaled.policies.subset(scaled.policies.names[len(scaled.base): 2 * len(scaled.base)])).start_shape)


def test_scaled_policies_equal_validated_replacements(base: PolicySet, scaled: ScaledPalette) -> None:
    """The unvalidated fast copy of :meth:`Policy.scaled` is what a validated ``dataclasses.replace`` makes."""
    for k, policy in enumerate(scaled.policies):
        original = base.policies[int(scaled.base_index(k))]
        factor = float(scaled.scale_of(k)) / base.domain_scale_m
        slow = dataclasses.replace(
            original, name=policy.name, domain_P=original.domain_P / factor**2, outer_P=original.outer_P / factor**2
        )
        for field in dataclasses.fields(slow):
            mine, theirs = getattr(policy, field.name), getattr(slow, field.name)
            if isinstance(theirs, np.ndarray):
                np.testing.assert_array_equal(mine, theirs, err_msg=field.name)
                assert not mine.flags.writeable, field.name
            else:
                assert mine == theirs, field.name
    with pytest.raises(ValueError, match="finite and > 0"):
        base.policies[0].scaled(0.0)
    with pytest.raises(ValueError, match="non-finite"):
        base.policies[0].scaled(1e-200)


def test_refinement_grids_tile_only_rungs_up_to_their_spacing(scaled: ScaledPalette, lab_map: OccupancyMap) -> None:
    every = instantiate(scaled, lab_map, CONFIG)
    spacing = instantiate(scaled, lab_map, dataclasses.replace(CONFIG, refined_instance_budget=0))
    coarse = 2.0 * spacing.grid_spacing_m  # the first grid's spacing (two grids)
    on_coarse = np.all(np.abs(spacing.origin / coarse - np.round(spacing.origin / coarse)) < 1e-9, axis=1)
    assert np.all(spacing.scale_m[~on_coarse] <= spacing.grid_spacing_m + SCALE_ATOL)
    assert np.any(spacing.scale_m[on_coarse] > spacing.grid_spacing_m)  # the first grid keeps every rung
    assert _instances(spacing, on_coarse) == _instances(every, np.all(
        np.abs(every.origin / coarse - np.round(every.origin / coarse)) < 1e-9, axis=1))
    assert _instances(spacing, ~on_coarse) < _instances(every, np.ones(len(every), dtype=bool))
    assert len(spacing) < len(every)


def test_refinement_budget_admits_a_larger_rung_only_within_it(scaled: ScaledPalette, lab_map: OccupancyMap) -> None:
    """On the refined grid (h = 0.25 m) 0.15 and 0.24 m are always tiled; 0.3 m only if it fits the budget."""
    none = instantiate(scaled, lab_map, dataclasses.replace(CONFIG, refined_instance_budget=0))
    every = instantiate(scaled, lab_map, CONFIG)
    assert len(none) < len(every)
    exact = instantiate(scaled, lab_map, dataclasses.replace(CONFIG, refined_instance_budget=len(every)))
    short = instantiate(scaled, lab_map, dataclasses.replace(CONFIG, refined_instance_budget=len(every) - 1))
    assert _instances(exact, np.ones(len(exact), dtype=bool)) == _instances(every, np.ones(len(every), dtype=bool))
    assert _instances(short, np.ones(len(short), dtype=bool)) == _instances(none, np.ones(len(none), dtype=bool))


BELOW_M = 0.12
"""A rung below the verified scale (0.15 m) of the test palette."""


def test_rungs_below_the_verified_scale_fill_only_where_it_does_not_fit(
    base: PolicySet, lab_map: OccupancyMap
) -> None:
    """Against each rung tiled alone: a rung below the verified scale keeps exactly the (point, template)
    pairs where the verified scale's domain is not clear; the verified rung and those above are unchanged."""
    scaled = ScaledPalette.build(base, (0.24, base.domain_scale_m, BELOW_M))
    library = instantiate(scaled, lab_map, CONFIG)

    def alone(rung: float) -> set[tuple[int, int, int, int]]:
        tiled = instantiate(base.rescaled(rung), lab_map, CONFIG)
        assert tiled.grid_spacing_m == library.grid_spacing_m
        return _instances(tiled, np.ones(len(tiled), dtype=bool))

    def mine(rung: float) -> set[tuple[int, int, int, int]]:
        return _instances(library, np.abs(library.scale_m - rung) < SCALE_ATOL)

    verified = alone(base.domain_scale_m)
    assert mine(base.domain_scale_m) == verified and mine(0.24) == alone(0.24)
    below = mine(BELOW_M)
    assert below and below == alone(BELOW_M) - verified
    # and what they add is reach near obstacles: states no verified-scale domain holds
    only_small = dataclasses.replace(
        library, policy=library.policy[library.scale_m < BELOW_M + SCALE_ATOL],
        turns=library.turns[library.scale_m < BELOW_M + SCALE_ATOL],
        origin=library.origin[library.scale_m < BELOW_M + SCALE_ATOL],
    )
    states = sample_region(lab_map.inflated(0.25), (0.0, 0.0), 2000, 5)
    without = instantiate(ScaledPalette.build(base, (0.24, base.domain_scale_m)), lab_map, CONFIG)
    gained = only_small.start_index().covered(states) & ~without.start_index().covered(states)
    assert np.any(gained)
