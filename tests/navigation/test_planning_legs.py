"""Legs into and out of the library: goals and starts that no verified domain holds.

A goal next to a wall (or between lattice points) is reached from the rest
nodes in a short straight footprint-clear line from it, by a final approach
move; an A* path from a start that no start domain holds begins with an
approach move to a rest node, priced as the supervisor's move is. Checked
against brute force (every trim tested, the path's cost against the tree's
cost-to-go of every approach target) and by runs on the simulator.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse
from scipy.sparse.csgraph import dijkstra

from ballbotnav.drivers.settings import SimDriverConfig
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.errors import GoalError
from ballbotnav.graph.build import PolicyGraph
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.astar import astar
from ballbotnav.planning.planner import (
    FINAL_LEG_SLACK_M,
    GOAL_VELOCITY_TOL_M_S,
    Planner,
    PlanTree,
    footprint_clear,
)
from ballbotnav.planning.settings import ApproachConfig
from ballbotnav.runtime.execution import RunResult, execute
from ballbotnav.runtime.settings import ExecutionConfig, SupervisorConfig
from ballbotnav.runtime.supervisor import ARRIVAL_SPEED_M_S, FINAL_ARRIVAL_M, Supervisor

COST_ATOL = 1e-9
SEGMENT_SAMPLES = 400
"""Points per segment of the brute-force line-of-sight test (far finer than the planner's half-cell steps)."""

NEAR_WALL = (0.3, 0.5)
"""A free rest position 0.05 m from the lab's footprint-inflated wall: no verified domain fits there."""
FINAL_OVERSHOOT_M = 0.01
"""The final approach move's measured overshoot is 6 mm at the default peak acceleration (0.01 m/s²)."""
BETWEEN = (1.75, 0.5)
"""A free rest position half-way between two lattice points of the lab library: 0.25 m from each."""


def _brute_force_legs(library: Library, inflated: OccupancyMap, xy: tuple[float, float], within_m: float) -> set[int]:
    """Every rest trim whose goal-domain centre lies within ``within_m`` of ``xy`` in a free straight line."""
    found = set()
    for k in range(len(library)):
        policy = library.policies.policies[int(library.policy[k])]
        centre = library.goal_center[k]
        if not policy.is_trim or np.hypot(*centre[2:]) > GOAL_VELOCITY_TOL_M_S:
            continue
        if np.hypot(*(centre[:2] - xy)) > within_m:
            continue
        line = np.linspace(xy, centre[:2], SEGMENT_SAMPLES)
        if np.all(inflated.is_free(line)):
            found.add(k)
    return found


@pytest.fixture(scope="module")
def inflated(lab_map: OccupancyMap) -> OccupancyMap:
    return lab_map.inflated_to(BallbotParams().footprint_radius_m)


@pytest.mark.parametrize("goal", [NEAR_WALL, BETWEEN])
def test_a_goal_no_domain_holds_has_the_rest_nodes_in_line_of_sight_as_goal_set(
    lab_planner: Planner, lab_library: Library, inflated: OccupancyMap, goal: tuple[float, float]
) -> None:
    state = np.array([*goal, 0.0, 0.0])
    assert not any(lab_library.goal_domain(k).level(state) <= 1.0 for k in range(len(lab_library)))
    tree = lab_planner.tree(goal)
    legs = _brute_force_legs(lab_library, inflated, goal, lab_planner.approach_leg_m)
    distance = {k: np.hypot(*(lab_library.goal_center[k, :2] - goal)) for k in legs}
    nearest = min(distance.values())
    expected = {k for k in legs if distance[k] <= nearest + FINAL_LEG_SLACK_M}  # the shortest legs only
    assert expected and set(tree.goal_nodes.tolist()) == expected
    assert tree.goal_node == min(k for k in expected if distance[k] == nearest)
    assert np.count_nonzero(np.isfinite(tree.cost_to_go)) > len(expected)


def test_a_goal_beyond_every_leg_is_refused(lab_planner: Planner) -> None:
    strict = dataclasses.replace(lab_planner, approach_leg_m=0.2)
    with pytest.raises(GoalError, match=r"goal \(1\.75, 0\.5, 0, 0\) is in no trim policy's goal domain"):
        strict.tree(BETWEEN)
    with pytest.raises(GoalError, match=r"0\.050 m from the obstacles inflated .* smallest verified domain"):
        dataclasses.replace(lab_planner, approach_leg_m=0.0).tree(NEAR_WALL)
    with pytest.raises(GoalError, match=r"in no trim policy's goal domain"):  # no final move without approach moves
        dataclasses.replace(lab_planner, approach=ApproachConfig(enabled=False)).tree(NEAR_WALL)
    with pytest.raises(GoalError, match=r"start \(0\.3, 0\.5, 0, 0\) is in no policy's start domain; it is"):
        dataclasses.replace(lab_planner, approach=ApproachConfig(enabled=False)).path(NEAR_WALL, (2.0, 2.0))


def test_a_goal_behind_a_wall_is_not_reached_through_it(lab_library: Library, lab_graph: PolicyGraph,
                                                        lab_map: OccupancyMap) -> None:
    """With a tolerance past the wall's thickness, only nodes in line of sight count."""
    planner = Planner(lab_library, lab_graph, occupancy=lab_map, approach_leg_m=1.0)
    inflated = planner.footprint_occupancy
    assert inflated is not None
    tree = planner.tree(NEAR_WALL)
    for k in tree.goal_nodes:
        line = np.linspace(NEAR_WALL, lab_library.goal_center[k, :2], SEGMENT_SAMPLES)
        assert np.all(inflated.is_free(line))
    assert set(tree.goal_nodes.tolist()) <= _brute_force_legs(lab_library, inflated, NEAR_WALL, 1.0)


@pytest.mark.parametrize("criterion", ["time", "distance"])
@pytest.mark.parametrize("start", [NEAR_WALL, BETWEEN, (0.3, 2.0)])
def test_a_path_from_a_start_no_domain_holds_begins_with_an_approach_leg(
    lab_library: Library, lab_graph: PolicyGraph, lab_map: OccupancyMap, inflated: OccupancyMap,
    start: tuple[float, float], criterion: str,
) -> None:
    approach = ApproachConfig(speed_m_s=0.2)
    planner = Planner(lab_library, lab_graph, criterion, occupancy=lab_map, approach=approach)  # type: ignore[arg-type]
    assert planner.start_nodes(start).size == 0
    path = planner.path(start, (2.0, 2.0))
    first = int(path.nodes[0])
    targets = _brute_force_legs(lab_library, inflated, start, planner.approach_leg_m)
    assert first in targets
    assert path.approach_m == pytest.approx(np.hypot(*(lab_library.goal_center[first, :2] - start)), abs=COST_ATOL)
    # optimal over leg and policies: the least leg cost plus cost-to-go over every target (brute force)
    tree = planner.tree((2.0, 2.0))
    def leg(k: int) -> float:  # noqa: E306
        length = float(np.hypot(*(lab_library.goal_center[k, :2] - start)))
        return float(approach.leg_s(length)) if criterion == "time" else length
    best = min(leg(k) + tree.cost_to_go[k] for k in targets)
    assert path.cost == pytest.approx(best, abs=COST_ATOL)
    assert path.cost == pytest.approx(leg(first) + tree.cost_to_go[first], abs=COST_ATOL)


def test_no_approach_leg_when_switched_off(lab_planner: Planner) -> None:
    with pytest.raises(GoalError, match=r"start \(0\.3, 0\.5, 0, 0\) is in no policy's start domain; it is 0\.050 m"):
        dataclasses.replace(lab_planner, approach_leg_m=0.0).path(NEAR_WALL, (2.0, 2.0))
    with pytest.raises(GoalError, match=r"nor a rest node within 0\.1 m"):
        dataclasses.replace(lab_planner, approach_leg_m=0.1).path(NEAR_WALL, (2.0, 2.0))


def test_astar_start_costs_match_dijkstra_from_a_virtual_source() -> None:
    """Random node-weighted graphs: A* (h = 0) from priced starts equals Dijkstra from a source joined to them."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(5, 40))
        dense = rng.random((n, n)) < 0.15
        np.fill_diagonal(dense, False)
        rows, cols = np.nonzero(dense)  # row-major: sorted by row, then column
        node_cost = rng.uniform(0.1, 2.0, n)
        graph = PolicyGraph(
            np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))]), cols, "prepares", node_cost, node_cost
        )
        starts = rng.integers(0, n, size=int(rng.integers(1, 6)))  # repeats allowed: the cheaper one counts
        start_cost = rng.uniform(0.1, 3.0, starts.size)
        goal = int(rng.integers(0, n))
        found = astar(graph, node_cost, starts, goal, np.zeros(n), start_cost=start_cost)
        least = {int(s): min(c for t, c in zip(starts, start_cost) if t == s) for s in set(starts.tolist())}
        # brute force: node n is a source with an edge of weight c_s to each start s
        src = np.array(sorted(least))
        matrix = scipy.sparse.csr_matrix(
            (np.concatenate([node_cost[rows], [least[s] for s in src]]),
             (np.concatenate([rows, np.full(src.size, n)]), np.concatenate([cols, src]))), shape=(n + 1, n + 1),
        )
        distance = dijkstra(matrix, indices=n)[goal]
        if not np.isfinite(distance):
            assert found is None
            continue
        assert found is not None
        nodes, cost, _ = found
        assert cost == pytest.approx(distance, abs=COST_ATOL)
        assert nodes[-1] == goal and int(nodes[0]) in least
        assert cost == pytest.approx(least[int(nodes[0])] + node_cost[nodes[:-1]].sum(), abs=COST_ATOL)


def test_astar_refuses_bad_start_costs(lab_graph: PolicyGraph) -> None:
    cost = np.ones(lab_graph.nodes)
    with pytest.raises(ValueError, match="start_cost has 1 entries for 2 starts"):
        astar(lab_graph, cost, [0, 1], 2, np.zeros(lab_graph.nodes), start_cost=np.ones(1))
    with pytest.raises(ValueError, match="start costs must be >= 0"):
        astar(lab_graph, cost, [0], 2, np.zeros(lab_graph.nodes), start_cost=np.array([np.nan]))


@pytest.mark.parametrize("goal", [NEAR_WALL, BETWEEN])
def test_a_path_to_a_goal_no_domain_holds_ends_with_a_priced_final_leg(
    lab_planner: Planner, lab_library: Library, goal: tuple[float, float]
) -> None:
    path = lab_planner.path((3.0, 3.0), goal)
    last = int(path.nodes[-1])
    assert path.final_approach_m == pytest.approx(np.hypot(*(lab_library.goal_center[last, :2] - goal)), abs=COST_ATOL)
    policies = float(np.sum(lab_planner.node_cost[path.nodes[:-1]]))
    leg = float(lab_planner.approach.final_leg_s(path.final_approach_m))
    assert path.cost == pytest.approx(policies + leg, abs=COST_ATOL)
    assert lab_planner.path((3.0, 3.0), (2.0, 2.0)).final_approach_m == 0.0


def _run_to(planner: Planner, library: Library, goal, start, **supervisor) -> RunResult:  # noqa: ANN001, ANN003
    tree = planner.tree(goal)
    approach = Approach(library, planner.footprint_occupancy)
    sup = Supervisor(library, tree, SupervisorConfig(**supervisor), lookup=planner.lookup, approach=approach)
    driver = SimDriver(config=SimDriverConfig(), initial_state=np.array([*start, 0, 0, 0, 0, 0, 0.0]))
    return execute(driver, sup, config=ExecutionConfig(timeout_s=40.0, balancing_timeout_s=3.0))


@pytest.mark.parametrize(("goal", "start"), [(NEAR_WALL, (1.0, 0.5)), (BETWEEN, (3.0, 3.0))])
def test_a_run_to_a_goal_no_domain_holds_ends_exactly_there(
    lab_planner: Planner, lab_library: Library, goal: tuple[float, float], start: tuple[float, float]
) -> None:
    result = _run_to(lab_planner, lab_library, goal, start)
    assert result.outcome == "reached_goal", result.message
    final = result.events.of_kind("approach")[-1]
    assert final.reason.startswith("final approach")
    reached = result.events.of_kind("goal_reached")[-1]
    assert reached.time_s >= final.time_s
    tick = int(np.searchsorted(result.t, reached.time_s))
    assert np.hypot(*(result.state[tick, :2] - goal)) <= FINAL_ARRIVAL_M
    assert np.hypot(*result.state[tick, 2:4]) < ARRIVAL_SPEED_M_S
    # the footprint never touches an obstacle (the map's cells, not the conservative inflated grid)
    assert lab_planner.occupancy is not None
    radius = float(lab_planner.footprint_radius_m)
    assert all(footprint_clear(lab_planner.occupancy, p, radius) for p in result.state[::10, :2])
    # the slow final move overshoots the goal by millimetres (about 0.6 s^2 times its peak acceleration)
    centre = lab_library.goal_center[reached.node, :2]
    direction = (np.asarray(goal) - centre) / np.hypot(*(np.asarray(goal) - centre))
    after = result.t >= final.time_s
    assert float(np.max((result.state[after, :2] - goal) @ direction)) <= FINAL_OVERSHOOT_M


def test_a_refused_final_approach_does_not_reach_the_goal(lab_planner: Planner, lab_library: Library) -> None:
    tree = lab_planner.tree(NEAR_WALL)
    sup = Supervisor(lab_library, tree, lookup=lab_planner.lookup,
                     approach=Approach(lab_library, lab_planner.footprint_occupancy))
    sup.approach_guard = lambda move, t: False  # noqa: ARG005 - an obstacle in the way, always
    driver = SimDriver(config=SimDriverConfig(), initial_state=np.array([1.0, 0.5, 0, 0, 0, 0, 0, 0.0]))
    result = execute(driver, sup, config=ExecutionConfig(timeout_s=20.0, balancing_timeout_s=3.0))
    assert result.outcome == "balancing" and result.goals_reached == 0
    refusals = [e for e in result.events.of_kind("balancing") if "final approach move is refused" in e.reason]
    assert len(refusals) == 1  # said once, not every tick


@dataclasses.dataclass
class _Goals:
    """A mission through goals in order, each planned when the one before is reached."""

    planner: Planner
    goals: list[tuple[float, float]]

    def first_tree(self) -> PlanTree:
        return self.planner.tree(self.goals.pop(0))

    def next_tree(self) -> PlanTree | None:
        return self.planner.tree(self.goals.pop(0)) if self.goals else None


def test_after_a_final_approach_the_next_goal_is_not_reached_in_place(
    lab_planner: Planner, lab_library: Library
) -> None:
    """From the wall goal (0.3, 0.5), reached by a final approach from the rest node at (0.5, 0.5), to that node's
    own goal (0.5, 0.5): the node is in the new goal set, but the robot stands 0.2 m from it and must go back."""
    second = (0.5, 0.5)
    assert lab_planner.tree(NEAR_WALL).goal_node in lab_planner.tree(second).goal_nodes
    sup = Supervisor(lab_library, lab_planner.tree(NEAR_WALL), lookup=lab_planner.lookup,
                     approach=Approach(lab_library, lab_planner.footprint_occupancy))
    driver = SimDriver(config=SimDriverConfig(), initial_state=np.array([1.0, 0.5, 0, 0, 0, 0, 0, 0.0]))
    result = execute(driver, sup, _Goals(lab_planner, [NEAR_WALL, second]),
                     config=ExecutionConfig(timeout_s=60.0, balancing_timeout_s=5.0))
    assert result.outcome == "reached_goal" and result.goals_reached == 2, result.message
    first, last = result.arrival_time_s
    assert last > first + 1.0  # it moved back; not "reached" on the tick of the first arrival
    tick = int(np.searchsorted(result.t, last))
    assert np.hypot(*(result.state[tick, :2] - second)) < 0.1
