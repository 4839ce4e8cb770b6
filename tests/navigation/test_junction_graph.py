"""The junction-state graph: the same edges, costs, trees and A* paths as the explicit graph.

Brute force is the explicit graph of :func:`~ballbotnav.graph.build.build_graph`
(itself tested against the pairwise predicates in ``test_graph.py``): the
junction graph expanded through its states must give exactly its edges, on
the synthetic palette of ``test_graph.py`` (whose near-threshold triples take
the direct-edge path), at several scales, for both relations, in any
instance order, and on the default palette on the lab map; trees and A*
paths on it must have the explicit graph's costs.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballbotnav.graph import junction as junction_module
from ballbotnav.graph.build import build_graph
from ballbotnav.graph.junction import build_junction_graph, start_classes
from ballbotnav.graph.policy_graph import PolicyGraph
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.instances import Library
from ballbotnav.planning.planner import Planner

from .test_graph import library, palette, scaled_library  # noqa: F401 - fixtures


@pytest.fixture(scope="module")
def ladder_library(lab_policies, lab_map) -> Library:
    """The default palette at the rungs of a short ladder on the lab map, refined once: chain states, no direct edges."""
    from ballbotnav.library.instantiation import instantiate
    from ballbotnav.library.scales import ScaledPalette
    from ballbotnav.library.settings import InstantiateConfig
    from ballbotnav.policies.sizing import rung_scales

    base = lab_policies.domain_scale_m
    scales = ScaledPalette.build(lab_policies, rung_scales(1.4 * base, base, lab_policies.goal_ratio))
    return instantiate(scales, lab_map, InstantiateConfig(max_iterations=2, coverage_samples=2000))


JUNCTION_EDGE_RATIO_MIN = 3.0
"""The default palette's graph, factored through junction states, has at least this many times fewer edges."""
COST_ATOL = 1e-12
"""Costs along equal paths are sums of the same floats; allow for summation order only."""


def assert_same_graph(got: PolicyGraph, want: PolicyGraph) -> None:
    np.testing.assert_array_equal(got.indptr, want.indptr)
    np.testing.assert_array_equal(got.indices, want.indices)
    np.testing.assert_array_equal(got.node_duration_s, want.node_duration_s)
    np.testing.assert_array_equal(got.node_length_m, want.node_length_m)


@pytest.mark.parametrize("relation", ["gracefully_prepares", "prepares"])
def test_expanded_junction_graph_is_the_explicit_graph(library: Library, relation: str) -> None:  # noqa: F811
    config = GraphConfig(relation=relation)
    junction = build_junction_graph(library, config)
    want = build_graph(library, config)
    assert_same_graph(junction.explicit(), want)
    assert junction.explicit_edge_count() == want.edges
    # no claim on the size here: this palette's near-threshold triples are direct instance edges by design, and
    # how many of them fall on either side of the threshold varies in the last bits with the CPU's float kernels
    # (more than the factoring saves on this machine: 3471 against 3030); the default palette's size test is below


@pytest.mark.parametrize("relation", ["gracefully_prepares", "prepares"])
def test_multi_scale_junction_graph(scaled_library: Library, ladder_library: Library, relation: str) -> None:  # noqa: F811
    config = GraphConfig(relation=relation)
    assert_same_graph(build_junction_graph(scaled_library, config).explicit(), build_graph(scaled_library, config))
    junction = build_junction_graph(ladder_library, config)
    want = build_graph(ladder_library, config)
    assert_same_graph(junction.explicit(), want)
    assert junction.explicit_edge_count() == want.edges
    assert junction.states > junction.member_states  # the ladder's rungs give chain states


@pytest.mark.parametrize("relation", ["gracefully_prepares", "prepares"])
def test_key_look_ups_by_binary_search_give_the_same_graph(
    monkeypatch: pytest.MonkeyPatch, ladder_library: Library, relation: str
) -> None:
    """States and chain states found by binary search (large maps) as by the dense id tables (small ones)."""
    config = GraphConfig(relation=relation)
    want = build_junction_graph(ladder_library, config)
    monkeypatch.setattr(junction_module, "_DENSE_KEYS", 0)
    monkeypatch.setattr(junction_module, "_LOOKUP_BLOCK", 101)
    got = build_junction_graph(ladder_library, config)
    assert_same_graph(got.graph, want.graph)
    for name in ("state_class", "state_member", "successor_template", "successor_class", "successor_offset"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert got.member_states == want.member_states


def test_junction_graph_in_any_instance_order(library: Library) -> None:  # noqa: F811
    perm = np.random.default_rng(5).permutation(len(library))
    shuffled = dataclasses.replace(
        library, policy=library.policy[perm], turns=library.turns[perm], origin=library.origin[perm]
    )
    assert_same_graph(build_junction_graph(shuffled).explicit(), build_graph(shuffled))


def test_states_hold_instances_of_one_class_at_one_point(scaled_library: Library) -> None:  # noqa: F811
    junction = build_junction_graph(scaled_library)
    g, k = junction.graph, junction.instances
    klass = start_classes(scaled_library.templates)[scaled_library.template]
    v = junction.member_states
    for s in range(v):
        members = g.successors(k + s)
        assert members.size and np.all(members < k) and np.all(klass[members] == junction.state_class[s])
        assert np.all(scaled_library.lattice[members] == scaled_library.lattice[junction.state_member[s]])
    point = scaled_library.lattice[junction.state_member]
    for s in range(v, junction.states):  # chain states lead to states at their own point
        nxt = g.successors(k + s).astype(np.int64) - k
        assert nxt.size and np.all(nxt >= 0) and np.all(point[nxt] == point[s])
    assert np.all(g.node_duration_s[k:] == 0.0)


def test_trees_and_paths_match_the_explicit_graph(lab_library: Library, lab_graph: PolicyGraph, lab_map) -> None:
    junction = build_junction_graph(lab_library)
    assert_same_graph(junction.explicit(), lab_graph)
    assert junction.graph.edges < lab_graph.edges / JUNCTION_EDGE_RATIO_MIN
    explicit, factored = Planner(lab_library, lab_graph, occupancy=lab_map), Planner(lab_library, junction, occupancy=lab_map)
    for goal in ((2.0, 2.0), (0.5, 3.0)):
        want, got = explicit.tree(goal), factored.tree(goal)
        np.testing.assert_allclose(got.cost_to_go, want.cost_to_go, rtol=0.0, atol=COST_ATOL)
        np.testing.assert_array_equal(got.goal_nodes, want.goal_nodes)
        step = got.next >= 0
        # every next is a successor in the explicit graph that realises the cost
        rows = np.flatnonzero(step)
        assert all(got.next[i] in lab_graph.successors(i) for i in rows[:: max(1, rows.size // 500)])
        np.testing.assert_allclose(
            got.cost_to_go[step], lab_library.duration_s[step] + got.cost_to_go[got.next[step]], rtol=0.0, atol=COST_ATOL
        )
        for start in ((0.5, 0.5), (3.0, 3.0)):
            for heuristic in ("abstraction", "euclidean"):
                a, b = explicit.path(start, goal, heuristic), factored.path(start, goal, heuristic)
                assert b.cost == pytest.approx(a.cost, abs=COST_ATOL)
                assert np.all(b.nodes < len(lab_library))
                assert all(int(n) in lab_graph.successors(int(m)) for m, n in zip(b.nodes[:-1], b.nodes[1:]))


def test_the_state_tree_refuses_a_graph_with_direct_instance_edges(scaled_library) -> None:
    """The synthetic ladder's rungs sit exactly at the threshold, so its junction graph keeps direct instance
    edges: the state tree does not apply there (the planner then runs Dijkstra on the instances)."""
    from ballbotnav.planning.junction_tree import StateTree

    assert not StateTree.applies(build_junction_graph(scaled_library))


@pytest.mark.parametrize("name", ["lab_library", "ladder_library"])
def test_state_tree_equals_dijkstra_on_the_instance_graph(request, name: str) -> None:
    from scipy.sparse.csgraph import dijkstra

    from ballbotnav.planning.junction_tree import StateTree

    scaled_library = request.getfixturevalue(name)
    junction = build_junction_graph(scaled_library)
    assert StateTree.applies(junction)
    explicit = build_graph(scaled_library)
    reversed_graph = explicit.csr("duration").transpose().tocsr()
    tree = StateTree.build(junction, scaled_library.duration_s)
    rng = np.random.default_rng(0)
    for _ in range(5):
        goals = np.unique(rng.choice(len(scaled_library), size=3, replace=False))
        want = dijkstra(reversed_graph, directed=True, indices=goals, min_only=True)
        cost, nxt = tree.tree(goals)
        np.testing.assert_allclose(cost, want, rtol=0.0, atol=COST_ATOL)
        step = np.flatnonzero(nxt >= 0)
        assert np.all(np.isfinite(cost[step])) and np.all(nxt[goals] == -1)
        np.testing.assert_array_equal(cost[step], scaled_library.duration_s[step] + cost[nxt[step]])
        assert all(nxt[i] in explicit.successors(i) for i in step)
        assert np.all(nxt[~np.isfinite(cost)] == -1)


CONSISTENCY_ATOL = 1e-9
"""Slack (s) on ``h(u) <= w_u + h(v)``: both sides are sums of the same durations in other orders."""


def test_template_abstraction_is_consistent_and_admissible(lab_library: Library, lab_map) -> None:
    planner = Planner(lab_library, build_junction_graph(lab_library), occupancy=lab_map)
    graph = planner.search_graph
    source, target = graph.sources(), graph.indices
    for goal in ((2.0, 2.0), (3.0, 0.5)):
        goal_node = planner.goal_node(goal)
        h = planner.heuristic(goal_node)
        values = h[np.arange(graph.nodes)]
        assert values[goal_node] == 0.0
        finite = np.isfinite(values[target])
        assert np.all(values[source][finite] <= planner.node_cost[source][finite] + values[target][finite] + CONSISTENCY_ATOL)
        tree = planner.tree_to_node(goal_node)
        k = len(lab_library)
        assert np.all(values[:k] <= tree.cost_to_go + CONSISTENCY_ATOL)
        assert np.all(np.isfinite(values[:k][np.isfinite(tree.cost_to_go)]))


def test_trees_through_chain_states_with_direct_edges_match_the_explicit_graph(scaled_library) -> None:  # noqa: F811
    """With direct instance edges the planner runs Dijkstra on the junction graph itself; an instance's next
    then leads through a chain of states (one per rung) before it reaches an instance."""
    junction = build_junction_graph(scaled_library)
    assert junction.member_states < junction.states  # chain states exist
    explicit_graph = build_graph(scaled_library)
    explicit, factored = Planner(scaled_library, explicit_graph), Planner(scaled_library, junction)
    assert factored.state_tree is None  # the direct edges keep the state tree out
    trims = explicit.trim_nodes
    for goal in scaled_library.goal_center[trims[:: max(1, trims.size // 4)], :2]:
        want, got = explicit.tree(goal), factored.tree(goal)
        np.testing.assert_allclose(got.cost_to_go, want.cost_to_go, rtol=0.0, atol=COST_ATOL)
        step = np.flatnonzero(got.next >= 0)
        assert step.size and np.all(got.next < len(scaled_library))
        assert all(int(got.next[i]) in explicit_graph.successors(int(i)) for i in step)
        np.testing.assert_allclose(
            got.cost_to_go[step], scaled_library.duration_s[step] + got.cost_to_go[got.next[step]],
            rtol=0.0, atol=COST_ATOL,
        )


@pytest.mark.parametrize("which", ["library", "scaled_library", "ladder_library"])
def test_has_edges_is_the_explicit_graph_s_membership(request, which: str) -> None:
    """Every explicit edge is found and random pairs agree with the expanded graph (direct edges, chains)."""
    library = request.getfixturevalue(which)
    junction = build_junction_graph(library)
    explicit = junction.explicit()
    edges = explicit.edge_array()
    assert np.all(junction.has_edges(edges[:, 0], edges[:, 1]))
    rng = np.random.default_rng(4)
    sources = np.concatenate([edges[:, 0], rng.integers(0, len(library), 4000)])
    targets = np.concatenate([rng.permutation(edges[:, 1]), rng.integers(0, len(library), 4000)])
    pattern = {tuple(edge) for edge in edges.tolist()}
    want = np.array([(s, t) in pattern for s, t in zip(sources.tolist(), targets.tolist())])
    assert want.any() and not want.all()
    np.testing.assert_array_equal(junction.has_edges(sources, targets), want)
