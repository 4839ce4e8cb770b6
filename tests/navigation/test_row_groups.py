"""Trees over an explicit graph's successor sets (``planning.row_groups``) against Dijkstra on the instance graph.

The grouped tree must give the same costs bit for bit, next pointers that
realise them exactly, and on ties the lowest-id cheapest successor (which, as
instances are numbered from the largest rung down, is the largest domain); a
hash collision must never merge two different rows.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from ballbotnav.graph.build import PolicyGraph
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning import row_groups
from ballbotnav.planning.planner import Planner
from ballbotnav.planning.row_groups import RowGroupTree

GOALS = ((2.0, 2.0), (3.0, 3.0), (0.5, 2.0), (1.75, 0.5))


def _reference(graph: PolicyGraph, node_cost: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Cost-to-go by scipy's Dijkstra on the transposed instance graph (the planner's former path)."""
    reversed_graph = graph.csr("duration").transpose().tocsr()
    cost = np.asarray(dijkstra(reversed_graph, directed=True, indices=sources, min_only=True), dtype=float)
    cost[sources] = 0.0
    return cost


def _assert_tree(graph: PolicyGraph, node_cost: np.ndarray, sources: np.ndarray, cost, nxt) -> None:  # noqa: ANN001
    np.testing.assert_array_equal(cost, _reference(graph, node_cost, sources))  # bit for bit
    finite = np.isfinite(cost)
    assert np.all(nxt[~finite] == -1) and np.all(nxt[sources] == -1)
    moving = finite & (nxt >= 0)
    assert np.array_equal(moving, finite & ~np.isin(np.arange(cost.size), sources))
    assert np.array_equal(cost[moving], node_cost[moving] + cost[nxt[moving]])  # exactly, not approximately
    # on ties: the lowest-id cheapest successor (brute force, row by row)
    for i in np.flatnonzero(moving)[:: max(1, moving.sum() // 3000)]:
        row = graph.indices[graph.indptr[i] : graph.indptr[i + 1]]
        assert nxt[i] == row[np.argmin(cost[row])]


@pytest.mark.parametrize("goal", GOALS)
def test_grouped_tree_equals_dijkstra_on_the_lab(lab_planner: Planner, goal: tuple[float, float]) -> None:
    grouped = lab_planner.row_group_tree
    assert grouped is not None and grouped.groups < lab_planner.library.__len__() // 4
    sources = lab_planner.goal_set(goal)
    cost, nxt = grouped.tree(sources)
    _assert_tree(lab_planner.graph, np.asarray(lab_planner.node_cost), sources, cost, nxt)
    tree = lab_planner.tree(goal)
    np.testing.assert_array_equal(tree.cost_to_go, cost)
    np.testing.assert_array_equal(tree.next, nxt)


def test_grouped_tree_on_random_graphs_with_shared_rows() -> None:
    """Random graphs whose rows repeat (as end states do), with random costs; sources drawn at random."""
    rng = np.random.default_rng(11)
    for _ in range(40):
        n = int(rng.integers(8, 60))
        patterns = [np.sort(rng.choice(n, size=int(rng.integers(0, 6)), replace=False)) for _ in range(max(2, n // 5))]
        rows = [patterns[int(rng.integers(0, len(patterns)))] for _ in range(n)]
        indptr = np.concatenate([[0], np.cumsum([r.size for r in rows])])
        indices = np.concatenate(rows).astype(np.int64) if indptr[-1] else np.zeros(0, dtype=np.int64)
        node_cost = rng.choice([0.5, 1.0, 1.5], size=n)  # few values: many ties
        graph = PolicyGraph(indptr, indices, "prepares", node_cost, node_cost)
        grouped = RowGroupTree.build(graph, node_cost)
        if grouped is None:  # too many distinct rows (or no edges) for grouping to pay
            continue
        sources = np.unique(rng.integers(0, n, size=int(rng.integers(1, 4))))
        cost, nxt = grouped.tree(sources)
        _assert_tree(graph, node_cost, sources, cost, nxt)


def test_a_hash_collision_never_merges_rows(lab_graph: PolicyGraph, lab_library: Library, lab_map: OccupancyMap,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """With every key 0 all rows hash alike; the check sees that they differ, and the planner falls back."""
    real = np.random.default_rng

    class ZeroKeys:
        def __init__(self, seed: int) -> None:
            self.rng = real(seed)

        def integers(self, low, high, size, dtype):  # noqa: ANN001, ANN201
            return np.zeros(size, dtype=dtype)

    monkeypatch.setattr(row_groups.np.random, "default_rng", ZeroKeys)
    assert RowGroupTree.build(lab_graph, lab_graph.node_duration_s) is None
    planner = Planner(lab_library, lab_graph, occupancy=lab_map)
    assert planner.row_group_tree is None
    monkeypatch.undo()
    sources = planner.goal_set((2.0, 2.0))
    tree = planner.tree((2.0, 2.0))  # Dijkstra on the instance graph
    np.testing.assert_array_equal(tree.cost_to_go, _reference(lab_graph, lab_graph.node_duration_s, sources))


def test_no_grouping_when_rows_are_distinct() -> None:
    n = 20
    indptr = np.arange(n + 1)  # node i -> i + 1 (mod n): every row distinct
    indices = (np.arange(n) + 1) % n
    graph = PolicyGraph(indptr, indices, "prepares", np.ones(n), np.ones(n))
    assert RowGroupTree.build(graph, np.ones(n)) is None


def test_the_junction_form_is_not_grouped(lab_planner: Planner) -> None:
    from ballbotnav.graph.junction import build_junction_graph

    junction = dataclasses.replace(lab_planner, graph=build_junction_graph(lab_planner.library))
    assert junction.row_group_tree is None
