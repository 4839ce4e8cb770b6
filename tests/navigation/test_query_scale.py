"""The query side on junction graphs (issue #22): A* with the look-ahead and the bounded heuristic, and the tree.

Brute force is Dijkstra on the explicit graph (:func:`~ballbotnav.graph.build.build_graph`,
``scipy.sparse.csgraph.dijkstra`` from the goal node over reversed edges) on
small random halls tiled with a short ladder: every start A* reaches must be
one Dijkstra reaches, at the same cost, and the other way round. The
heuristics are checked edge by edge (consistency) and against the tree
(admissibility), including the bounded Dijkstra's fallbacks.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from ballbotnav.bench.random_map import random_obstacle_map
from ballbotnav.bench.scale import draw_pairs
from ballbotnav.errors import GoalError
from ballbotnav.graph.build import build_graph
from ballbotnav.graph.junction import build_junction_graph
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import inflate
from ballbotnav.planning import astar as astar_module
from ballbotnav.planning import junction_tree, lattice_heuristic
from ballbotnav.planning.planner import Planner

COST_ATOL = 1e-9
"""Costs of equal paths are sums of the same floats in other orders."""


def _ladder_library(policies, occupancy) -> Library:  # noqa: ANN001
    from ballbotnav.library.instantiation import instantiate
    from ballbotnav.library.scales import ScaledPalette
    from ballbotnav.library.settings import InstantiateConfig
    from ballbotnav.policies.sizing import rung_scales

    base = policies.domain_scale_m
    scales = ScaledPalette.build(policies, rung_scales(1.4 * base, base, policies.goal_ratio))
    return instantiate(scales, occupancy, InstantiateConfig(max_iterations=1, coverage_samples=500))


@pytest.fixture(scope="module", params=[(0.1, 3), (0.2, 5)], ids=["10pct", "20pct"])
def hall(request, lab_policies):  # noqa: ANN001, ANN201
    density, seed = request.param
    occupancy = random_obstacle_map(6.0, 6.0, 0.05, density, seed)
    library = _ladder_library(lab_policies, occupancy)
    junction = build_junction_graph(library)
    return occupancy, library, junction, build_graph(library)


def _brute_force(explicit, goal) -> np.ndarray:  # noqa: ANN001
    """Cost-to-go towards a goal node or the nearest of a goal set, by scipy on the explicit graph."""
    reversed_graph = explicit.csr("duration").transpose().tocsr()
    return np.asarray(dijkstra(reversed_graph, directed=True, indices=goal, min_only=True), dtype=float)


def test_astar_equals_brute_force_on_random_halls(hall) -> None:  # noqa: ANN001
    occupancy, library, junction, explicit = hall
    planner = Planner(library, junction, occupancy=occupancy)
    starts, goals = draw_pairs(inflate(occupancy, planner.footprint_radius_m), 12, 2.0, seed=2)
    rng = np.random.default_rng(0)
    # and starts inside random start domains (not only rest-lattice points)
    sampled = [library.start_domain(k).sample_interior(1, rng)[0] for k in rng.choice(len(library), 12)]
    checked = found = 0
    for start, goal in list(zip(starts, goals)) + list(zip(sampled, np.roll(goals, 3, axis=0))):
        try:
            goal_set = planner.goal_set(goal)
        except GoalError:
            continue
        start_nodes = planner.start_nodes(start)
        if start_nodes.size == 0:
            continue
        want = float(_brute_force(explicit, goal_set)[start_nodes].min())
        checked += 1
        try:
            path = planner.path(start, goal)
        except GoalError:
            assert not np.isfinite(want), "A* missed a start the explicit graph connects"
            continue
        found += 1
        # a goal no goal domain holds ends with a final approach move, which the path's cost includes
        leg = float(planner.approach.final_leg_s(path.final_approach_m)) if path.final_approach_m else 0.0
        assert path.cost == pytest.approx(want + leg, abs=COST_ATOL)
        assert path.goal_node in goal_set and path.start_node in start_nodes
        assert all(int(b) in explicit.successors(int(a)) for a, b in zip(path.nodes[:-1], path.nodes[1:]))
        assert float(np.sum(library.duration_s[path.nodes[:-1]])) + leg == pytest.approx(path.cost, abs=COST_ATOL)
        # the workspace is clean for the next query
        assert np.all(planner.astar_workspace.g == np.inf) and np.all(planner.astar_workspace.parent == -1)
    assert checked >= 8 and found >= 4


@pytest.mark.parametrize("start_factor", [1e-3, lattice_heuristic.ELLIPSE_START, 1e3])
def test_bounded_heuristic_is_consistent_and_admissible(hall, monkeypatch, start_factor: float) -> None:  # noqa: ANN001
    """Whatever the first bound (tiny: grown until the start is reached; huge: a plain Dijkstra)."""
    occupancy, library, junction, _ = hall
    monkeypatch.setattr(lattice_heuristic, "ELLIPSE_START", start_factor)
    planner = Planner(library, junction, occupancy=occupancy)
    graph = planner.search_graph
    source, target = graph.sources(), graph.indices
    abstraction = planner.template_abstraction
    assert np.isfinite(abstraction.speed) and abstraction.speed > 0
    trims = planner.trim_nodes
    rng = np.random.default_rng(1)
    for goal_node in rng.choice(trims, 3, replace=False):
        full = planner.heuristic(int(goal_node))
        tree = planner.tree_to_node(int(goal_node))
        for start in library.start_center[rng.choice(len(library), 3), :2]:
            nodes = planner.start_nodes(start)
            h = planner.heuristic(int(goal_node), start=start, start_nodes=nodes if nodes.size else None)
            values = h[np.arange(graph.nodes)]
            whole = full[np.arange(graph.nodes)]
            assert values[goal_node] == 0.0
            assert np.all(values <= whole + COST_ATOL)  # at most the abstract cost-to-go
            finite = np.isfinite(values[target])
            with np.errstate(invalid="ignore"):  # inf - inf where the goal cannot be reached
                slack = planner.node_cost[source] + values[target] - values[source]
            assert np.all(slack[finite] >= -COST_ATOL)
            k = len(library)
            assert np.all(values[:k] <= tree.cost_to_go + COST_ATOL)
            # exact at the start's best node when it can reach the goal in the abstraction
            reach = nodes[np.isfinite(whole[nodes])]
            if reach.size and start_factor <= lattice_heuristic.ELLIPSE_START:
                best = int(reach[np.argmin(whole[reach])])
                assert values[best] == pytest.approx(whole[best], abs=COST_ATOL)


def test_the_dijkstra_limit_changes_no_heuristic_value(hall, monkeypatch) -> None:  # noqa: ANN001
    """A state the bounded Dijkstra stops short of gets ``L - q``, as it would past ``L`` without the limit."""
    occupancy, library, junction, _ = hall
    planner = Planner(library, junction, occupancy=occupancy)
    abstraction = planner.template_abstraction
    rng = np.random.default_rng(2)
    compared = 0
    for goal_node in rng.choice(planner.trim_nodes, 6, replace=False):
        goal_state = int(abstraction.node_state[int(goal_node)])
        for start in library.start_center[rng.choice(len(library), 6), :2]:
            values = {}
            for limited in (True, False):
                bounds: list[float] = []

                def recorded(graph, *args, limited=limited, bounds=bounds, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
                    bounds.append(kwargs.get("limit", np.inf))
                    if not limited:
                        kwargs.pop("limit", None)
                    return dijkstra(graph, *args, **kwargs)

                monkeypatch.setattr(lattice_heuristic, "dijkstra", recorded)
                values[limited] = (abstraction.bounded_cost(goal_state, start), bounds)
            (h_limited, first), (h_full, second) = values[True], values[False]
            if first == second:  # the same bounds: the values must be the same
                np.testing.assert_array_equal(h_limited, h_full)
                compared += 1
    assert compared >= 8


def test_lookahead_is_consistent_and_admissible(hall) -> None:  # noqa: ANN001
    """h1 at the instances, h at the states, 0 at the goal: consistent on every edge, at most the cost-to-go."""
    occupancy, library, junction, _ = hall
    planner = Planner(library, junction, occupancy=occupancy)
    graph, k = planner.search_graph, len(library)
    source, target = graph.sources(), graph.indices
    for goal_node in planner.trim_nodes[:: max(1, planner.trim_nodes.size // 3)][:3]:
        h = planner.heuristic(int(goal_node))
        values = np.array(h[np.arange(graph.nodes)], dtype=float)
        ahead = astar_module.lookahead(graph, planner.node_cost, h, np.arange(k), int(goal_node))
        assert np.all(ahead >= values[:k] - COST_ATOL)
        combined = values.copy()
        combined[:k] = ahead
        finite = np.isfinite(combined[target])
        with np.errstate(invalid="ignore"):
            slack = planner.node_cost[source] + combined[target] - combined[source]
        assert np.all(slack[finite] >= -COST_ATOL)
        tree = planner.tree_to_node(int(goal_node))
        assert np.all(ahead <= tree.cost_to_go + COST_ATOL)
        assert ahead[goal_node] == 0.0


def test_astar_without_lookahead_has_the_same_costs(hall) -> None:  # noqa: ANN001
    occupancy, library, junction, _ = hall
    planner = Planner(library, junction, occupancy=occupancy)
    graph, cost = planner.search_graph, planner.node_cost
    rng = np.random.default_rng(4)
    for goal_node in rng.choice(planner.trim_nodes, 3, replace=False):
        h = planner.heuristic(int(goal_node))
        for start in rng.choice(len(library), 4):
            a = astar_module.astar(graph, cost, [int(start)], int(goal_node), h, lookahead_below=len(library))
            b = astar_module.astar(graph, cost, [int(start)], int(goal_node), h)
            assert (a is None) == (b is None)
            if a is not None:
                assert a[1] == pytest.approx(b[1], abs=COST_ATOL)
                assert a[2] <= b[2]  # the look-ahead expands no more


def test_state_tree_in_small_chunks_is_the_same_tree(hall, monkeypatch) -> None:  # noqa: ANN001
    occupancy, library, junction, explicit = hall
    tree = junction_tree.StateTree.build(junction, library.duration_s)
    goals = Planner(library, junction).trim_nodes[:3]
    cost, nxt = tree.tree(goals)
    monkeypatch.setattr(junction_tree, "ROW_CHUNK", 5)
    again_cost, again_next = tree.tree(goals)
    np.testing.assert_array_equal(again_cost, cost)
    np.testing.assert_array_equal(again_next, nxt)
    want = np.asarray(
        dijkstra(explicit.csr("duration").transpose().tocsr(), directed=True, indices=goals, min_only=True), dtype=float
    )
    np.testing.assert_allclose(cost, want, rtol=0.0, atol=COST_ATOL)
