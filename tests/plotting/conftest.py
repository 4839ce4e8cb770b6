"""Session fixtures for the plotting tests: a small designed palette on the bundled lab map.

The palette (rest, slow cruise, a rest-to-rest move, a start, a stop and a
90° left turn) is designed with the real shape planner and synthesized into
policies once per session, resized to trim domains of 0.15 m (a size
verification reaches), instantiated on ``maps/lab.yaml`` and planned to the
paper's goal (2, 2) m at rest. Runs are synthetic: they follow the tree's
policies exactly, with a domain exit, a stretch of balancing and a resume
inserted, as a supervisor would log them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.graph.build import PolicyGraph, build_graph
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.ros_map import load_map
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import PolicyConfig
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.palette import PaletteConfig, default_primitive_specs
from ballbotnav.primitives.primitive import PrimitiveSet
from ballbotnav.runtime.execution import EventTable, RunResult
from ballbotnav.runtime.supervisor import Event

LAB = Path(__file__).resolve().parents[2] / "maps" / "lab.yaml"
PALETTE = ("rest", "cruise_x_slow", "move_x1", "start_x_slow", "stop_x_slow", "turn_left_slow")
GOAL = (2.0, 2.0)
"""The point-point goal of the paper's experiments (m, at rest)."""

DOMAIN_SCALE_M = 0.15
"""Trim-domain radius the palette is resized to (m)."""

RUN_DT_S = 0.05
"""Tick of the synthetic runs (s)."""

BALANCING_S = 0.6
"""Length of the balancing stretch inserted in the synthetic run (s)."""


@dataclasses.dataclass(frozen=True)
class FakeRun:
    """A run-like object with the attributes the plots read; events as a list of Event objects.

    ``timer`` is the policies' own time at each tick as the synthetic run was
    built (NaN while balancing); it is deliberately not named ``policy_time``,
    so the plots rebuild it from the events.
    """

    t: np.ndarray
    state: np.ndarray
    lean_ref: np.ndarray
    policy: np.ndarray
    events: list
    timer: np.ndarray
    outcome: str = "reached_goal"


@pytest.fixture(scope="session")
def primitives() -> PrimitiveSet:
    specs = {spec.name: spec for spec in default_primitive_specs()}
    config = dataclasses.replace(PaletteConfig(), primitives=tuple(specs[name] for name in PALETTE))
    return design_palette(config, BallbotParams(), workers=1)


@pytest.fixture(scope="session")
def policies(primitives: PrimitiveSet) -> PolicySet:
    return synthesize_policies(primitives, PolicyConfig(), BallbotParams(), BalancingConfig()).rescaled(
        DOMAIN_SCALE_M
    )


@pytest.fixture(scope="session")
def lab() -> OccupancyMap:
    return load_map(LAB)


@pytest.fixture(scope="session")
def library(policies: PolicySet, lab: OccupancyMap) -> Library:
    return instantiate(policies, lab, InstantiateConfig(max_iterations=2))


@pytest.fixture(scope="session")
def graph(library: Library) -> PolicyGraph:
    return build_graph(library)


@pytest.fixture(scope="session")
def tree(library: Library, graph: PolicyGraph, lab: OccupancyMap) -> PlanTree:
    return Planner(library, graph, occupancy=lab).tree(GOAL)


@pytest.fixture(scope="session")
def start_node(tree: PlanTree, library: Library) -> int:
    """The reachable rest-start node with the longest path to the goal (at least 3 policies)."""
    reachable = np.flatnonzero(tree.reachable)
    at_rest = reachable[np.all(library.start_center[reachable, 2:] == 0.0, axis=1)]
    lengths = np.array([tree.path_from(int(k)).size for k in at_rest])
    node = int(at_rest[np.argmax(lengths)])
    assert tree.path_from(node).size >= 3
    return node


def synthetic_run(library: Library, tree: PlanTree, start: int) -> FakeRun:
    """Follow the tree from ``start`` exactly; after the second policy, balance for a while and resume."""
    path = tree.path_from(start)
    times, states, leans, nodes, events, timers = [], [], [], [], [], []
    clock = 0.0
    for index, node in enumerate(path.tolist()):
        policy = library.instance(node)
        local = np.arange(0.0, policy.duration_s - 1e-9, RUN_DT_S)
        sample = policy.sample(local)
        if index == 0:
            events.append(Event(clock, "start", node, "synthetic start"))
        elif index == 2:
            events.append(Event(clock, "resume", node, "synthetic resume"))
        else:
            events.append(Event(clock, "handover", node, "synthetic handover"))
        times.append(clock + local)
        states.append(np.hstack([sample.center, sample.lean, np.zeros((local.size, 2))]))
        leans.append(sample.lean)
        nodes.append(np.full(local.size, node))
        timers.append(local)
        clock += policy.duration_s
        if index == 1:
            hold = np.arange(0.0, BALANCING_S - 1e-9, RUN_DT_S)
            end = policy.sample([policy.duration_s]).center[0]
            events.append(Event(clock, "domain_exit", node, "synthetic exit"))
            events.append(Event(clock, "balancing", -1, "synthetic balancing"))
            times.append(clock + hold)
            states.append(np.tile(np.r_[end, 0.0, 0.0, 0.0, 0.0], (hold.size, 1)))
            leans.append(np.zeros((hold.size, 2)))
            nodes.append(np.full(hold.size, -1))
            timers.append(np.full(hold.size, np.nan))
            clock += BALANCING_S
    events.append(Event(clock - RUN_DT_S, "goal_reached", int(path[-1]), "synthetic goal"))
    return FakeRun(
        t=np.concatenate(times),
        state=np.concatenate(states),
        lean_ref=np.concatenate(leans),
        policy=np.concatenate(nodes).astype(np.int64),
        events=events,
        timer=np.concatenate(timers),
    )


@pytest.fixture(scope="session")
def fake_run(library: Library, tree: PlanTree, start_node: int) -> FakeRun:
    return synthetic_run(library, tree, start_node)


@pytest.fixture(scope="session")
def run_result(fake_run: FakeRun, tree: PlanTree) -> RunResult:
    """The same run as the navigation layer's RunResult, events as an EventTable."""
    return RunResult(
        t=fake_run.t, state=fake_run.state, lean_ref=fake_run.lean_ref, policy=fake_run.policy,
        policy_time=fake_run.timer, events=EventTable.from_events(fake_run.events), outcome="reached_goal",
        message="synthetic",
        goals_reached=1, replan_time_s=np.zeros(1), replan_wall_s=np.zeros(1),
        goal_nodes=np.array([tree.goal_node]),
    )
