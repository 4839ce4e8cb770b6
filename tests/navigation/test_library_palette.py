"""Library and graph of a designed and synthesized palette on the bundled lab map.

The palette is small (rest, slow cruise along +x, a rest-to-rest move, a
start and a 90° left turn; the same as the policy tests use), designed with
the real shape planner once for this module, and resized to trim domains of
0.15 m.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.graph.build import build_graph
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.ros_map import load_map
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.composition import gracefully_prepares
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import PolicyConfig
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.palette import PaletteConfig, default_primitive_specs

LAB = Path(__file__).resolve().parents[2] / "maps" / "lab.yaml"
SMALL_PALETTE = ("rest", "cruise_x_slow", "move_x1", "start_x_slow", "turn_left_slow")
GOAL = np.array([2.0, 2.0, 0.0, 0.0])
"""The point-point goal state of the paper's experiments."""

DOMAIN_SCALE_M = 0.15
"""Trim-domain radius the palette is resized to (m): a size verification reaches, independent of
the synthesis default (verification sizes the domains later in the pipeline)."""

SWEEP_SAMPLES = 200
"""Random points of the continuous sweep checked per instance."""


@pytest.fixture(scope="module")
def policies() -> PolicySet:
    params = BallbotParams()
    specs = {spec.name: spec for spec in default_primitive_specs()}
    config = dataclasses.replace(PaletteConfig(), primitives=tuple(specs[name] for name in SMALL_PALETTE))
    primitives = design_palette(config, params, workers=1)
    return synthesize_policies(primitives, PolicyConfig(), params, BalancingConfig()).rescaled(DOMAIN_SCALE_M)


@pytest.fixture(scope="module")
def lab() -> OccupancyMap:
    return load_map(LAB)


@pytest.fixture(scope="module")
def library(policies: PolicySet, lab: OccupancyMap) -> Library:
    return instantiate(policies, lab, InstantiateConfig(max_iterations=3))


def test_lab_library_holds_the_rest_trim_at_the_goal(library: Library, lab: OccupancyMap) -> None:
    assert len(library) > 100
    assert library.map_sha256 == lab.sha256
    rest = library.palette.index("rest")
    at_goal = np.flatnonzero((library.policy == rest) & np.all(library.origin == GOAL[:2], axis=1))
    assert at_goal.size == 1  # one orientation: the rest trim is the same in all four
    k = int(at_goal[0])
    assert library.goal_domain(k).contains_points(GOAL)
    assert library.start_domain(k).contains_points(GOAL)
    assert set(library.names) == set(SMALL_PALETTE)


def test_lab_graph_equals_pairwise_gracefully_prepares(policies: PolicySet, lab: OccupancyMap) -> None:
    library = instantiate(policies, lab, InstantiateConfig(max_iterations=1))
    graph = build_graph(library)
    junctions = [library.instance(k).junction_data() for k in range(len(library))]
    expected = {
        (i, j) for i, a in enumerate(junctions) for j, b in enumerate(junctions) if gracefully_prepares(a, b)
    }
    assert set(map(tuple, graph.edge_array().tolist())) == expected
    # the 90° turn hands over to the cruise turned by 90°
    names, turns = np.array(library.names), library.turns
    rows, cols = graph.edge_array().T
    handover = (names[rows] == "turn_left_slow") & (names[cols] == "cruise_x_slow")
    assert np.any(handover & (turns[cols] == (turns[rows] + 1) % 4))


def test_lab_coverage_grows_with_refinement(library: Library) -> None:
    coverage = [r.coverage for r in library.history]
    assert library.iterations == 3
    assert all(a <= b for a, b in zip(coverage, coverage[1:])) and coverage[-1] > coverage[0] > 0.0
    assert all(a.instances < b.instances for a, b in zip(library.history, library.history[1:]))


def test_lab_instances_keep_the_robot_off_obstacles(library: Library, lab: OccupancyMap) -> None:
    rng = np.random.default_rng(1)
    radius = BallbotParams().footprint_radius_m * (1 - 1e-9)
    angles = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    circle = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    for k in rng.choice(len(library), size=min(len(library), 150), replace=False):
        policy = library.instance(k)
        sampled = policy.sample(rng.uniform(0.0, policy.duration_s, SWEEP_SAMPLES))
        inverse = np.linalg.inv(sampled.outer_P)[:, :2, :2]
        direction = rng.standard_normal((SWEEP_SAMPLES, 2))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        points = sampled.center[:, :2] + np.einsum("nij,nj->ni", np.linalg.cholesky(inverse), direction)
        body = (points[:, None, :] + circle[None]).reshape(-1, 2)
        assert np.all(lab.is_free(body)), f"instance {k} ({library.names[k]}) touches an obstacle"
