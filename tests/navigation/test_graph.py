"""The (gracefully) prepares graph: the join equals the pairwise predicates on every pair.

The synthetic palette has policies that break one composition condition at
their end each (acceleration, gain, goal size), one whose goal domain equals
the next start domain (containment exactly at the threshold) and one whose end
misses the grid by the position tolerance, so the template-level shortcuts and
their per-pair fall-backs are all exercised.
"""

from __future__ import annotations

import dataclasses

import networkx as nx
import numpy as np
import pytest

from ballbotnav.graph import build as graph_module
from ballbotnav.graph.build import PolicyGraph, build_graph, to_networkx, write_graphml
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.policies.composition import (
    JunctionArrays,
    gracefully_prepares,
    gracefully_prepares_pairs,
    prepares_pairs,
)
from ballbotnav.policies.policy import Policy, PolicySet
from ballbotnav.policies.settings import JunctionTolerance
from ballbotnav.policies.trim_domain import trim_coefficients, trim_shape

D = 0.5
"""Grid spacing (m)."""

SCALE, GOAL, OUTER = 0.15, 0.8, 1.3
"""Trim-domain radius (m), goal ratio, outer ratio."""

POSITION_TOL = JunctionTolerance().position
"""Default junction position tolerance (m)."""

K_TRIM = np.array([[0.0, 0.16, 0.0, 0.22], [0.16, 0.0, 0.22, 0.0]])
TRIM = trim_shape(*trim_coefficients(1.0, 1.15, -0.35))


def _quintic(p0: float, v0: float, p1: float, v1: float, duration: float, t: np.ndarray) -> np.ndarray:
    """(3, N) position, velocity, acceleration of the quintic with zero end accelerations."""
    rows = [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0]]
    T = duration
    rows += [[1, T, T**2, T**3, T**4, T**5], [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
             [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3]]
    c = np.linalg.solve(np.array(rows, float), [p0, v0, 0.0, p1, v1, 0.0])
    powers = t[None, :] ** np.arange(6)[:, None]
    pos = c @ powers
    vel = (c[1:] * np.arange(1, 6)) @ powers[:5]
    acc = (c[2:] * np.arange(2, 6) * np.arange(1, 5)) @ powers[:4]
    return np.stack([pos, vel, acc])


def policy(name: str, end: tuple, v0: tuple, v1: tuple, duration: float, *, goal_level: float = GOAL**2,
           end_acceleration: tuple | None = None, end_gain: float = 1.0) -> Policy:
    samples = 21
    t = np.linspace(0.0, duration, samples)
    x, y = (_quintic(0.0, v0[k], end[k], v1[k], duration, t) for k in range(2))
    acceleration = np.stack([x[2], y[2]], axis=1)
    if end_acceleration is not None:
        acceleration[-1] = end_acceleration
    gain = np.broadcast_to(K_TRIM, (samples, 2, 4)).copy()
    gain[-1] *= end_gain
    level = goal_level ** (t / duration)
    domain = TRIM[None] / (SCALE**2 * level[:, None, None])
    return Policy(
        name=name, primitive=name, role="trim" if name in ("rest", "cruise_x") else "maneuver",
        duration_s=duration, t=t, center=np.stack([x[0], y[0], x[1], y[1]], axis=1), gain=gain,
        lean=np.zeros((samples, 2)), domain_P=domain, outer_P=domain / OUTER**2, shape=np.zeros((samples, 4)),
        acceleration=acceleration,
    )


@pytest.fixture(scope="module")
def palette() -> PolicySet:
    zero, slow_x, slow_y = (0.0, 0.0), (0.25, 0.0), (0.0, 0.25)
    policies = (
        policy("rest", (0, 0), zero, zero, 1.0),
        policy("cruise_x", (D, 0), slow_x, slow_x, 2.0),
        policy("move_x1", (D, 0), zero, zero, 2.5),
        policy("start_x", (D, 0), zero, slow_x, 4.0),
        policy("stop_x", (D, 0), slow_x, zero, 4.0),
        policy("turn_left", (D, D), slow_x, slow_y, 4.0),
        policy("kick", (2 * D, 0), zero, zero, 3.0, end_acceleration=(0.05, 0.0)),
        policy("loose_gain", (D, D), zero, zero, 3.0, end_gain=1.05),
        policy("wide_goal", (2 * D, D), zero, zero, 3.5, goal_level=1.1**2),
        policy("flat_goal", (D, 2 * D), zero, zero, 3.5, goal_level=1.0),
        policy("nudged", (D + POSITION_TOL - 5e-10, 0), zero, zero, 2.0),
    )
    return PolicySet(
        policies=policies, domain_scale_m=SCALE, trim_shape=TRIM, goal_ratio=GOAL, outer_ratio=OUTER,
        outer_period_s=0.01,
    )


@pytest.fixture(scope="module")
def library(palette: PolicySet) -> Library:
    rows, cols = 23, 26
    occupied = np.zeros((rows, cols), dtype=bool)
    occupied[15:18, 17:20] = True
    room = OccupancyMap.from_array(occupied, 0.1, (-0.43, -0.38), source="graph room")
    config = InstantiateConfig(max_iterations=2, footprint_radius_m=0.15, coverage_samples=500, grid_spacing_m=D)
    return instantiate(palette, room, config)


@pytest.fixture(scope="module")
def graph(library: Library) -> PolicyGraph:
    return build_graph(library)


def edge_set(graph: PolicyGraph) -> set[tuple[int, int]]:
    return set(map(tuple, graph.edge_array().tolist()))


@pytest.mark.slow
def test_graph_equals_pairwise_gracefully_prepares(library: Library, graph: PolicyGraph) -> None:
    junctions = [library.instance(k).junction_data() for k in range(len(library))]
    expected = {
        (i, j)
        for i, first in enumerate(junctions)
        for j, second in enumerate(junctions)
        if gracefully_prepares(first, second)
    }
    assert edge_set(graph) == expected
    assert len(expected) > len(library)


def test_prepares_graph_equals_pairwise_prepares(library: Library) -> None:
    data = JunctionArrays.from_junctions([library.instance(k).junction_data() for k in range(len(library))])
    first, second = (a.ravel() for a in np.meshgrid(np.arange(len(library)), np.arange(len(library)), indexing="ij"))
    ok = prepares_pairs(data, first, second)
    got = build_graph(library, GraphConfig(relation="prepares"))
    assert edge_set(got) == set(zip(first[ok].tolist(), second[ok].tolist()))
    assert got.relation == "prepares"


def test_each_condition_removes_its_edges(library: Library, graph: PolicyGraph) -> None:
    prepares = build_graph(library, GraphConfig(relation="prepares"))
    graceful, plain = edge_set(graph), edge_set(prepares)
    assert graceful < plain
    names = np.array(library.names)
    assert set(names) == set(library.palette)
    out_graceful = {names[i] for i, _ in graceful}
    out_plain = {names[i] for i, _ in plain}
    assert {"kick", "loose_gain"} <= out_plain - out_graceful  # conditions (ii) and (iii)
    assert "wide_goal" not in out_plain  # condition (i)
    assert {"flat_goal", "nudged", "rest", "cruise_x"} <= out_graceful
    # every edge joins the end of one instance to the start of the next
    rows, cols = graph.edge_array().T
    np.testing.assert_allclose(library.goal_center[rows, :2], library.start_center[cols, :2], atol=POSITION_TOL)


def test_graph_does_not_depend_on_instance_order(library: Library, graph: PolicyGraph) -> None:
    perm = np.random.default_rng(2).permutation(len(library))
    shuffled = dataclasses.replace(
        library, policy=library.policy[perm], turns=library.turns[perm], origin=library.origin[perm]
    )
    got = build_graph(shuffled)
    assert np.all(np.diff(got.indices[got.indptr[0] : got.indptr[1]]) > 0)
    back = {(int(perm[i]), int(perm[j])) for i, j in edge_set(got)}
    assert back == edge_set(graph)
    np.testing.assert_array_equal(got.node_duration_s, library.duration_s[perm])


def test_bitmap_lookup_gives_the_same_graph(
    monkeypatch: pytest.MonkeyPatch, library: Library, graph: PolicyGraph
) -> None:
    monkeypatch.setattr(graph_module, "_DENSE_TABLE_LIMIT", 0)
    got = build_graph(library)
    np.testing.assert_array_equal(got.indptr, graph.indptr)
    np.testing.assert_array_equal(got.indices, graph.indices)


WIDE_BAND = 0.5
"""A containment band so wide that most template triples are decided pair by pair (the unsure path)."""


@pytest.mark.parametrize("relation", ["gracefully_prepares", "prepares"])
def test_dense_and_listed_joins_give_the_same_graph(
    monkeypatch: pytest.MonkeyPatch, library: Library, relation: str
) -> None:
    """Templates joined as dense (instances, triples) blocks or as listed look-ups, in small blocks, any order."""
    config = GraphConfig(relation=relation)  # type: ignore[arg-type]
    perm = np.random.default_rng(5).permutation(len(library))
    shuffled = dataclasses.replace(
        library, policy=library.policy[perm], turns=library.turns[perm], origin=library.origin[perm]
    )
    graphs = []
    for dense_from, band in ((1, None), (10**9, None), (1, WIDE_BAND), (10**9, WIDE_BAND)):
        monkeypatch.setattr(graph_module, "_DENSE_JOIN_INSTANCES", dense_from)
        monkeypatch.setattr(graph_module, "_PAIR_BLOCK", 97)
        if band is not None:  # every triple near the threshold: its edges re-tested pair by pair
            monkeypatch.setattr(graph_module, "CONTAINMENT_BAND", band)
        graphs += [build_graph(library, config), build_graph(shuffled, config)]
        monkeypatch.undo()
    expected, expected_shuffled = build_graph(library, config), build_graph(shuffled, config)
    for got, want in zip(graphs, [expected, expected_shuffled] * 4):
        np.testing.assert_array_equal(got.indptr, want.indptr)
        np.testing.assert_array_equal(got.indices, want.indices)
    assert {(int(perm[i]), int(perm[j])) for i, j in edge_set(expected_shuffled)} == edge_set(expected)


def test_csr_rows_are_from_nodes_with_sorted_columns(library: Library, graph: PolicyGraph) -> None:
    assert graph.nodes == len(library)
    matrix = graph.csr()
    assert matrix.shape == (len(library), len(library)) and matrix.nnz == graph.edges
    for i in range(graph.nodes):
        row = graph.successors(i)
        assert np.all(np.diff(row) > 0)
    weights = graph.csr("duration")
    np.testing.assert_array_equal(weights.data, library.duration_s[graph.sources()])
    lengths = graph.edge_weights("distance")
    rest_edges = library.policy[graph.sources()] == 0
    assert np.all(lengths[rest_edges] == 0.0) and np.all(lengths[~rest_edges] > 0.0)
    with pytest.raises(ValueError, match="criterion"):
        graph.edge_weights("fuel")  # type: ignore[arg-type]


def test_graphml_round_trip(tmp_path, library: Library, graph: PolicyGraph) -> None:
    path = write_graphml(graph, library, tmp_path / "graph.graphml")
    back = nx.read_graphml(path, node_type=int)
    assert set(back.edges()) == edge_set(graph)
    assert back.number_of_nodes() == len(library)
    k = int(np.flatnonzero(library.policy == 1)[0])
    node = back.nodes[k]
    assert node["policy"] == "cruise_x"
    assert (node["origin_x"], node["origin_y"]) == tuple(library.origin[k])
    assert node["heading"] == pytest.approx(library.heading[k])
    i, j = next(iter(back.edges()))
    assert back.edges[i, j]["weight"] == pytest.approx(library.duration_s[i])
    assert isinstance(to_networkx(graph, library), nx.DiGraph)


def test_empty_library_gives_an_empty_graph(palette: PolicySet) -> None:
    empty = Library(palette, [], [], np.zeros((0, 2)), D, "x", 0.0, 1)
    graph = build_graph(empty)
    assert graph.nodes == 0 and graph.edges == 0


def test_position_tolerance_must_be_small_against_the_grid(library: Library) -> None:
    coarse = GraphConfig(tolerance=JunctionTolerance(position=0.2))
    with pytest.raises(ValueError, match="tolerance"):
        build_graph(library, coarse)


def test_policy_graph_validates_its_arrays() -> None:
    with pytest.raises(ValueError, match="indptr"):
        PolicyGraph(np.array([0, 2, 1]), np.array([0]), "prepares", np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match="targets"):
        PolicyGraph(np.array([0, 1]), np.array([3]), "prepares", np.ones(1), np.ones(1))
    with pytest.raises(ValueError, match="relation"):
        PolicyGraph(np.array([0, 0]), np.zeros(0), "likes", np.ones(1), np.ones(1))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def scaled_library(palette: PolicySet) -> Library:
    """The synthetic palette at three scales on the graph room: many templates share shapes and junctions."""
    rows, cols = 23, 26
    occupied = np.zeros((rows, cols), dtype=bool)
    occupied[15:18, 17:20] = True
    room = OccupancyMap.from_array(occupied, 0.1, (-0.43, -0.38), source="graph room")
    scales = ScaledPalette.build(palette, [SCALE, SCALE / GOAL, SCALE / GOAL**2])
    config = InstantiateConfig(max_iterations=1, footprint_radius_m=0.15, coverage_samples=500, grid_spacing_m=D)
    return instantiate(scales, room, config)


@pytest.mark.parametrize("relation", ["gracefully_prepares", "prepares"])
def test_multi_scale_graph_equals_pairwise_predicates(scaled_library: Library, relation: str) -> None:
    library = scaled_library
    assert len(set(library.scale_m.tolist())) == 3
    data = JunctionArrays.from_junctions([library.instance(k).junction_data() for k in range(len(library))])
    first, second = (a.ravel() for a in np.meshgrid(np.arange(len(library)), np.arange(len(library)), indexing="ij"))
    predicate = gracefully_prepares_pairs if relation == "gracefully_prepares" else prepares_pairs
    ok = predicate(data, first, second)
    got = build_graph(library, GraphConfig(relation=relation))  # type: ignore[arg-type]
    assert edge_set(got) == set(zip(first[ok].tolist(), second[ok].tolist()))
    assert got.edges > len(library)
