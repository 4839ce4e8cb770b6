"""Goal selection, Dijkstra trees and A* paths on the lab library.

Trees are checked against the Bellman optimality conditions on every edge and
against an independent shortest-path computation (networkx on the reversed
graph); A* paths against the tree's cost.
"""

from __future__ import annotations

import dataclasses

import networkx as nx
import numpy as np
import pytest

from ballbotnav.config import parse_section
from ballbotnav.errors import ConfigError, GoalError
from ballbotnav.graph.build import PolicyGraph
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import (
    FINAL_LEG_SLACK_M,
    Planner,
    PlanTree,
    as_goal_state,
    footprint_clear,
    obstacle_distance,
    plan_path,
    plan_tree,
)
from ballbotnav.planning.settings import PlanConfig

COST_RTOL = 1e-9
"""Relative tolerance between costs summed in different orders."""

COST_ATOL = 1e-9
"""Absolute tolerance (s or m) between such costs."""


def _bellman(tree: PlanTree, graph: PolicyGraph, weight: np.ndarray) -> None:
    """cost[i] <= w[i] + cost[j] on every edge, with equality along next pointers."""
    source, target = graph.sources(), graph.indices
    cost = tree.cost_to_go
    finite = np.isfinite(cost[target])
    assert np.all(cost[source[finite]] <= weight[source[finite]] + cost[target[finite]] + COST_ATOL)
    nodes = np.flatnonzero(tree.reachable & (np.arange(tree.nodes) != tree.goal_node))
    nxt = tree.next[nodes]
    np.testing.assert_allclose(cost[nodes], weight[nodes] + cost[nxt], rtol=COST_RTOL, atol=COST_ATOL)
    for node, following in zip(nodes[:50], nxt[:50]):
        assert following in graph.successors(node)
    assert np.all(tree.next[~tree.reachable] == -1)


def test_goal_node_is_nearest_trim_whose_goal_domain_contains_the_goal(
    lab_planner: Planner, lab_library: Library, lab_goal: tuple[float, float]
) -> None:
    node = lab_planner.goal_node(lab_goal)
    goal = np.array([*lab_goal, 0.0, 0.0])
    assert lab_library.policies.policies[int(lab_library.policy[node])].is_trim
    assert lab_library.names[node] == "rest"
    assert lab_library.goal_domain(node).level(goal) <= 1.0
    trims = [k for k in range(len(lab_library)) if lab_library.policies.policies[int(lab_library.policy[k])].is_trim]
    containing = [k for k in trims if lab_library.goal_domain(k).level(goal) <= 1.0]
    distance = {k: np.linalg.norm(lab_library.goal_center[k] - goal) for k in containing}
    assert distance[node] == min(distance.values())


def test_moving_goal_selects_a_cruise_with_that_velocity(lab_planner: Planner, lab_library: Library) -> None:
    goal = np.array([2.0, 0.5, 0.5, 0.0])
    node = lab_planner.goal_node(goal)
    assert lab_library.names[node] == "cruise_x_fast"
    np.testing.assert_allclose(lab_library.goal_center[node], goal, atol=COST_ATOL)


@pytest.mark.parametrize(
    ("goal", "match"),
    [
        ((5.0, 5.0), r"goal \(5, 5, 0, 0\) is outside .*lab\.yaml"),
        ((1.25, 1.25), r"goal \(1\.25, 1\.25, 0, 0\) is inside an obstacle of .*lab\.yaml inflated by .*0\.25 m"),
        ((1.25, 0.85), r"inside an obstacle .* inflated"),  # 0.2 m below the box: within the footprint
        ((2.0, 2.0, 0.3, 0.0), r"in no trim policy's goal domain"),
        ((1.0, 2.0, 3.0), r"must be \[x, y\] or \[x, y, x', y'\], got 3 numbers"),
        ((float("nan"), 1.0), r"non-finite"),
    ],
)
def test_bad_goals_raise_one_line_goal_errors(lab_planner: Planner, goal: tuple[float, ...], match: str) -> None:
    with pytest.raises(GoalError, match=match) as info:
        lab_planner.tree(goal)
    assert "\n" not in str(info.value)


def test_footprint_clear_matches_the_inflated_map(lab_map: OccupancyMap) -> None:
    inflated = lab_map.inflated(0.25)
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.2, 3.7, size=(400, 2))
    clear = np.array([footprint_clear(lab_map, p, 0.25) for p in points])
    # the cell-based inflation is conservative by up to one cell diagonal; away from that band both agree
    free = inflated.is_free(points)
    assert np.all(clear[free])
    assert not footprint_clear(lab_map, (0.1, 1.0), 0.25)  # the disc crosses the wall
    assert footprint_clear(lab_map, (0.5, 0.5), 0.25)


def test_tree_satisfies_bellman_and_matches_networkx(
    lab_tree: PlanTree, lab_graph: PolicyGraph, lab_library: Library
) -> None:
    weight = lab_graph.node_duration_s
    _bellman(lab_tree, lab_graph, weight)
    reverse = nx.DiGraph()
    reverse.add_nodes_from(range(lab_graph.nodes))
    reverse.add_weighted_edges_from(
        (int(b), int(a), float(weight[a])) for a, b in lab_graph.edge_array()
    )
    lengths = nx.single_source_dijkstra_path_length(reverse, lab_tree.goal_node)
    expected = np.full(lab_graph.nodes, np.inf)
    expected[list(lengths)] = list(lengths.values())
    np.testing.assert_allclose(lab_tree.cost_to_go, expected, rtol=COST_RTOL, atol=COST_ATOL)
    assert lab_tree.criterion == "time" and lab_tree.relation == "gracefully_prepares"
    assert lab_tree.cost_to_go[lab_tree.goal_node] == 0.0 and lab_tree.next[lab_tree.goal_node] == -1


def test_every_lab_start_reaches_the_goal(
    lab_planner: Planner, lab_tree: PlanTree, lab_library: Library, lab_starts: tuple
) -> None:
    for start in lab_starts:
        best = lab_tree.best(lab_planner.start_nodes(start))
        assert best >= 0
        path = lab_tree.path_from(best)
        assert path[0] == best and path[-1] == lab_tree.goal_node
        cost = float(np.sum(lab_library.duration_s[path[:-1]]))
        assert cost == pytest.approx(lab_tree.cost_to_go[best], rel=COST_RTOL)
        assert lab_library.start_domain(best).level(as_goal_state(start)) <= 1.0


def test_distance_criterion_tree(lab_library: Library, lab_graph: PolicyGraph, lab_goal: tuple) -> None:
    planner = Planner(lab_library, lab_graph, "distance")
    tree = planner.tree(lab_goal)
    assert tree.criterion == "distance"
    _bellman(tree, lab_graph, lab_graph.node_length_m)
    # rest trims have length 0: those zero-weight edges must still be edges
    time_tree = Planner(lab_library, lab_graph).tree(lab_goal)
    np.testing.assert_array_equal(tree.reachable, time_tree.reachable)


@pytest.mark.parametrize("criterion", ["time", "distance"])
@pytest.mark.parametrize("heuristic", ["abstraction", "euclidean"])
def test_astar_cost_equals_dijkstra(
    lab_library: Library, lab_graph: PolicyGraph, lab_map: OccupancyMap, lab_goal: tuple, lab_starts: tuple,
    criterion: str, heuristic: str,
) -> None:
    planner = Planner(lab_library, lab_graph, criterion, occupancy=lab_map)  # type: ignore[arg-type]
    tree = planner.tree(lab_goal)
    rng = np.random.default_rng(7)
    reachable = np.flatnonzero(tree.reachable)
    sampled = [lab_library.start_domain(k).sample_interior(1, rng)[0] for k in rng.choice(reachable, 20)]
    for start in [as_goal_state(s) for s in lab_starts] + sampled:
        path = planner.path(start, lab_goal, heuristic)  # type: ignore[arg-type]
        best = tree.cost_to_go[planner.start_nodes(start)].min()
        assert path.cost == pytest.approx(best, rel=COST_RTOL, abs=COST_ATOL)
        weight = planner.node_cost[path.nodes[:-1]]
        assert float(np.sum(weight)) == pytest.approx(path.cost, rel=COST_RTOL, abs=COST_ATOL)
        for a, b in zip(path.nodes[:-1], path.nodes[1:]):
            assert b in lab_graph.successors(a)
        assert tree.is_goal(path.goal_node)


@pytest.mark.parametrize("heuristic", ["abstraction", "euclidean"])
def test_astar_over_a_goal_set_costs_what_the_tree_does(wide_rung_planner: Planner, heuristic: str) -> None:
    """A goal of several goal nodes (two rungs, between grid points): A* ends at the cheapest, as the tree does."""
    planner = wide_rung_planner
    goal = (2.25, 2.0)
    tree = planner.tree(goal)
    assert tree.goal_nodes.size > 1
    rng = np.random.default_rng(3)
    reachable = np.flatnonzero(tree.reachable & ~np.isin(np.arange(tree.nodes), tree.goal_nodes))
    cheaper_elsewhere = 0
    for k in rng.choice(reachable, 25, replace=False):
        start = planner.library.start_center[k]
        path = planner.path(start, goal, heuristic)  # type: ignore[arg-type]
        best = tree.cost_to_go[planner.start_nodes(start)].min()
        assert path.cost == pytest.approx(best, rel=COST_RTOL, abs=COST_ATOL)
        assert tree.is_goal(path.goal_node)
        cheaper_elsewhere += int(path.goal_node != tree.goal_node)
    assert cheaper_elsewhere > 0, "the test needs starts whose cheapest goal node is not the nearest one"


def test_goal_set_heuristics_are_admissible_and_consistent(wide_rung_planner: Planner) -> None:
    planner = wide_rung_planner
    graph, cost = planner.search_graph, planner.node_cost
    goal_set = planner.goal_set((2.25, 2.0))
    tree = planner.tree((2.25, 2.0))
    source, target = graph.sources(), graph.indices
    for kind in ("abstraction", "euclidean"):
        h = np.asarray(planner.heuristic(goal_set, kind))  # type: ignore[arg-type]
        assert np.all(h[goal_set] == 0.0)
        finite = np.isfinite(h[target])
        assert np.all(h[source][finite] <= cost[source][finite] + h[target][finite] + COST_ATOL)
        assert np.all(h[tree.reachable] <= tree.cost_to_go[tree.reachable] + COST_ATOL)


def test_heuristics_are_admissible_and_consistent(lab_planner: Planner, lab_tree: PlanTree) -> None:
    graph, cost = lab_planner.graph, lab_planner.node_cost
    for kind in ("abstraction", "euclidean"):
        h = lab_planner.heuristic(lab_tree.goal_node, kind)  # type: ignore[arg-type]
        reachable = lab_tree.reachable
        assert np.all(h[reachable] <= lab_tree.cost_to_go[reachable] + COST_ATOL)
        assert np.all(np.isfinite(h[reachable]))  # inf only where the goal cannot be reached
        source, target = graph.sources(), graph.indices
        finite = np.isfinite(h[target])
        assert np.all(h[source[finite]] <= cost[source[finite]] + h[target[finite]] + COST_ATOL)
    # on a gracefully-prepares graph the abstraction is exact for the best node of each start state
    h = lab_planner.heuristic(lab_tree.goal_node)
    state = lab_planner.abstraction.state
    best = np.full(state.max() + 1, np.inf)
    np.minimum.at(best, state, lab_tree.cost_to_go)
    np.testing.assert_allclose(h, best[state], rtol=COST_RTOL, atol=COST_ATOL)


def test_obstacle_distance_equals_a_brute_force_one(lab_map: OccupancyMap) -> None:
    rows, cols = np.nonzero(lab_map.occupied)
    res, (ox, oy) = lab_map.resolution_m, lab_map.origin_xy
    x0, x1, y0, y1 = lab_map.extent
    rng = np.random.default_rng(8)
    for x, y in rng.uniform(0.0, 4.0, size=(200, 2)):
        dx = np.maximum(np.maximum(ox + res * cols - x, x - (ox + res * (cols + 1))), 0.0)
        dy = np.maximum(np.maximum(oy + res * rows - y, y - (oy + res * (rows + 1))), 0.0)
        nearest = min(float(np.hypot(dx, dy).min()), x - x0, x1 - x, y - y0, y1 - y)
        within = float(rng.uniform(0.05, 1.0))
        expected = nearest if nearest < within else np.inf
        assert obstacle_distance(lab_map, (x, y), within) == pytest.approx(expected, abs=1e-12)


def test_an_uncovered_start_near_obstacles_says_how_near(lab_planner: Planner, lab_library: Library) -> None:
    """No start domain holds a state nearer the obstacles than the smallest domain reaches: the error says so."""
    radius = float(lab_planner.footprint_radius_m)
    room = float(np.min(lab_library.scale_m)) * lab_library.policies.outer_ratio
    assert lab_library.smallest_outer_reach_m == room
    xs = np.arange(0.3, 3.71, 0.05)
    near = far = None
    for x, y in np.stack(np.meshgrid(xs, xs), axis=-1).reshape(-1, 2):
        if not footprint_clear(lab_planner.occupancy, (x, y), radius) or lab_planner.start_nodes((x, y)).size:
            continue
        clearance = obstacle_distance(lab_planner.occupancy, (x, y), radius + room) - radius
        if near is None and clearance < room:
            near = ((x, y), clearance)
        elif far is None and not np.isfinite(clearance):
            far = (x, y)
    assert near is not None and far is not None
    (x, y), clearance = near
    no_legs = dataclasses.replace(lab_planner, approach_leg_m=0.0)  # else an approach leg leaves the start
    with pytest.raises(GoalError, match=rf"it is {clearance:.3f} m from the obstacles .* smallest verified domain reaches {room:.3f} m") as info:
        no_legs.path((x, y), (2.0, 2.0))
    assert "\n" not in str(info.value)
    with pytest.raises(GoalError) as info:
        no_legs.path(far, (2.0, 2.0))
    assert str(info.value).endswith("is in no policy's start domain")


def test_astar_rejects_unreachable_starts(lab_planner: Planner, lab_tree: PlanTree, lab_library: Library) -> None:
    with pytest.raises(GoalError, match=r"start \(1\.75, 0\.5, 0, 0\) is in no policy's start domain"):
        dataclasses.replace(lab_planner, approach_leg_m=0.0).path((1.75, 0.5), (2.0, 2.0))
    stranded = [
        k for k in np.flatnonzero(~lab_tree.reachable)
        if not np.any(lab_tree.reachable[lab_planner.start_nodes(lab_library.start_center[k])])
    ]
    assert stranded, "the lab library should have nodes that cannot reach the goal"
    with pytest.raises(GoalError, match="cannot be reached from the start"):
        lab_planner.path(lab_library.start_center[stranded[0]], (2.0, 2.0))
    with pytest.raises(GoalError, match="cannot reach the goal node"):
        lab_tree.path_from(int(stranded[0]))


def test_stage_functions_and_config(lab_library: Library, lab_graph: PolicyGraph, lab_map: OccupancyMap) -> None:
    config = parse_section(PlanConfig, {"criterion": "distance", "goal": [2.0, 2.0]}, source="plan.yaml", path="plan")
    tree = plan_tree(lab_library, lab_graph, config.goal, config, lab_map)
    assert tree.criterion == "distance"
    path = plan_path(lab_library, lab_graph, (3.0, 3.0), config.goal, config, lab_map)
    assert path.cost == pytest.approx(tree.cost_to_go[path.start_node], rel=COST_RTOL)
    with pytest.raises(ConfigError, match="plan.criterion"):
        parse_section(PlanConfig, {"criterion": "energy"}, source="plan.yaml", path="plan")
    with pytest.raises(ConfigError, match="goal must have 2 items"):
        parse_section(PlanConfig, {"goal": [1.0, 2.0, 3.0]}, source="plan.yaml", path="plan")


def test_plan_tree_validation(lab_tree: PlanTree) -> None:
    good = dataclasses.asdict(lab_tree) | {"next": lab_tree.next.copy(), "cost_to_go": lab_tree.cost_to_go.copy()}
    bad_next = good["next"].copy()
    bad_next[lab_tree.goal_node] = 0
    with pytest.raises(ValueError, match="goal node must have next = -1"):
        PlanTree(**good | {"next": bad_next})
    with pytest.raises(ValueError, match="criterion"):
        PlanTree(**good | {"criterion": "energy"})
    with pytest.raises(ValueError, match="out of range"):
        PlanTree(**good | {"goal_node": lab_tree.nodes})
    reachable = int(np.flatnonzero(lab_tree.reachable & (np.arange(lab_tree.nodes) != lab_tree.goal_node))[0])
    orphan = good["next"].copy()
    orphan[reachable] = -1
    with pytest.raises(ValueError, match="finite cost-to-go must have a next node"):
        PlanTree(**good | {"next": orphan})
    assert not lab_tree.next.flags.writeable and not lab_tree.cost_to_go.flags.writeable
    assert lab_tree.best([]) == -1


@pytest.fixture(scope="module")
def wide_rung_planner(lab_policies, lab_map: OccupancyMap):
    """The default palette at two rungs of the default ladder, 0.40 and 0.33 m, on the lab's grids: large goal domains."""
    from ballbotnav.graph.build import build_graph
    from ballbotnav.library.instantiation import instantiate
    from ballbotnav.library.scales import ScaledPalette
    from ballbotnav.library.settings import InstantiateConfig

    scales = ScaledPalette.build(lab_policies, (0.402, 0.33))
    library = instantiate(scales, lab_map, InstantiateConfig(margin_within_m=None))
    return Planner(library, build_graph(library), occupancy=lab_map, goal_tolerance_m=float("inf"))


def test_a_goal_at_rest_is_reached_by_rest_trims_only(wide_rung_planner: Planner) -> None:
    """A large moving trim's goal domain can hold a rest state; ending it would leave the robot moving on."""
    from ballbotnav.planning.goal_lookup import goal_centers
    from ballbotnav.planning.planner import GOAL_VELOCITY_TOL_M_S

    planner, goal = wide_rung_planner, np.array([2.0, 2.0, 0.0, 0.0])
    holding, _ = planner.goal_lookup.containing(planner.library, goal)
    speed = np.hypot(*goal_centers(planner.library, holding)[:, 2:4].T)
    assert np.any(speed > GOAL_VELOCITY_TOL_M_S), "the test needs a moving trim whose goal domain holds the goal"
    resting = holding[speed <= GOAL_VELOCITY_TOL_M_S]
    goal_set = planner.goal_set(goal)
    assert np.all(np.hypot(*goal_centers(planner.library, goal_set)[:, 2:4].T) <= GOAL_VELOCITY_TOL_M_S)
    if resting.size:
        np.testing.assert_array_equal(goal_set, resting)
    else:  # on this library only moving trims hold it: the rest nodes in line of sight within the tolerance
        near, leg = planner.legs_to(goal, planner.approach_leg_m)
        np.testing.assert_array_equal(np.sort(near[leg <= leg[0] + FINAL_LEG_SLACK_M]), goal_set)


def test_goal_nodes_rest_within_the_goal_tolerance(wide_rung_planner: Planner) -> None:
    from ballbotnav.planning.goal_lookup import goal_centers

    planner = wide_rung_planner
    goal = (2.25, 2.0)  # between grid points: goal nodes rest up to a quarter metre away
    wide = planner.goal_set(goal)
    offset = np.hypot(*(goal_centers(planner.library, wide)[:, :2] - goal).T)
    assert offset.max() > 0.15
    for tolerance in (0.15, 0.1, 0.0):
        tight = dataclasses.replace(planner, goal_tolerance_m=tolerance)
        if np.any(offset <= tolerance):
            np.testing.assert_array_equal(tight.goal_set(goal), wide[offset <= tolerance])
        else:  # no goal domain's centre that near: a final approach move from the rest nodes in reach
            near, leg = tight.legs_to(goal, tight.approach_leg_m)
            np.testing.assert_array_equal(tight.goal_set(goal), np.sort(near[leg <= leg[0] + FINAL_LEG_SLACK_M]))
            with pytest.raises(GoalError):
                dataclasses.replace(tight, approach_leg_m=0.0).goal_set(goal)
    with pytest.raises(ValueError, match="goal_tolerance_m"):
        dataclasses.replace(planner, goal_tolerance_m=-1.0)
