"""The time-criterion tree on the fast palette (issue #17): real durations, and the fast route when it is faster."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.bench import arrival
from ballbotnav.bench.palettes import single_scale
from ballbotnav.graph.build import build_graph
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.planning.planner import Planner
from ballbotnav.policies.policy import PolicySet

COST_RTOL = 1e-12
"""A tree's cost-to-go is a sum of node durations (rounding only)."""

START = (0.5, 0.5)
GOAL = (5.5, 0.5)
"""A 5 m move along x in the empty room: longer than the longest rest-to-rest move (4 m), so the
fastest route starts, cruises at 1.0 m/s and stops (7.4 s; two rest-to-rest moves take 9 s)."""

FAST_X = ("start_x_fast", "cruise_x_fast", "stop_x_fast")
"""The 1.0 m/s family along the axes."""

pytestmark = pytest.mark.slow


def _route(policies: PolicySet) -> tuple[list[str], float, float]:
    """Policy names along the time-criterion tree from START to GOAL, its cost-to-go and the sum of its durations."""
    room = arrival.empty_room()
    library = instantiate(single_scale(policies), room, InstantiateConfig(max_iterations=1))
    planner = Planner(library, build_graph(library), occupancy=room)
    tree = planner.tree(GOAL)
    node = tree.best(planner.start_nodes(START))
    assert node >= 0
    path = tree.path_from(node)
    names = [policies.policies[library.policy[k]].name for k in path]
    durations = np.array([policies.policies[library.policy[k]].duration_s for k in path[:-1]])
    return names, float(tree.cost_to_go[node]), float(durations.sum())


def test_time_tree_costs_are_the_real_durations_and_it_cruises(fast_policies: PolicySet) -> None:
    names, cost, durations = _route(fast_policies)
    assert cost == pytest.approx(durations, rel=COST_RTOL)
    assert names[0] == "start_x_fast" and "cruise_x_fast" in names and names[-2:] == ["stop_x_fast", "rest"], names


def test_time_tree_falls_back_to_slower_moves_without_the_cruise(fast_policies: PolicySet) -> None:
    _, fast_cost, _ = _route(fast_policies)
    without = fast_policies.subset([p.name for p in fast_policies.policies if p.name not in FAST_X])
    names, cost, durations = _route(without)
    assert cost == pytest.approx(durations, rel=COST_RTOL)
    assert not set(names) & set(FAST_X)
    assert cost > fast_cost  # the cruising route was taken because it is faster
