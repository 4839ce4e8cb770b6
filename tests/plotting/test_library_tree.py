"""The library on its map with coverage per grid, and the optimal tree with domains (Fig. 4)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import PathCollection, PolyCollection
from matplotlib.image import AxesImage

from ballbotnav.errors import GoalError
from ballbotnav.plotting import plot_library, plot_tree, save_figure
from ballbotnav.plotting.axes import new_figure
from ballbotnav.plotting.tree import default_start_nodes, nodes_for_states

LEVEL_TOL = 1e-9
MIN_PNG_BYTES = 20_000
"""A map figure with a few hundred markers is well above this as PNG."""


def _scatters(ax) -> list[PathCollection]:
    return [c for c in ax.collections if isinstance(c, PathCollection)]


def test_library_figure_has_map_orientations_and_coverage(library, lab, tmp_path) -> None:
    figure = plot_library(library, lab)
    assert len(figure.axes) == 2
    ax, coverage = figure.axes
    assert len(ax.images) == 1 and isinstance(ax.images[0], AxesImage)
    assert ax.images[0].get_array().shape[:2] == lab.shape
    turns = np.unique(library.turns)
    scatters = _scatters(ax)
    assert len(scatters) == turns.size
    for scatter, turn in zip(scatters, turns):
        starts = np.unique(np.round(library.start_center[library.turns == turn, :2], 9), axis=0)
        assert len(scatter.get_offsets()) == len(starts)
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 1
    assert len(coverage.patches) == len(library.history) == library.iterations
    heights = [bar.get_height() for bar in coverage.patches]
    np.testing.assert_allclose(heights, [100.0 * r.coverage for r in library.history])
    assert coverage.get_ylabel() == "coverage [%]"
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]" and ax.get_aspect() == 1.0
    title = ax.get_title()
    assert f"{len(library)} instances" in title and f"{100 * library.coverage:.1f}%" in title
    legend = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    assert f"{int(np.count_nonzero(library.turns == 0))} instances" in legend
    data = save_figure(figure, tmp_path / "library.png").read_bytes()
    assert data.startswith(b"\x89PNG") and len(data) > MIN_PNG_BYTES


def test_library_in_given_axes_uses_an_inset(library, lab) -> None:
    figure = new_figure()
    ax = figure.add_subplot()
    assert plot_library(library, lab, ax=ax, start_domains=False) is figure
    assert len(ax.child_axes) == 1
    assert len(ax.child_axes[0].patches) == library.iterations
    assert not [c for c in ax.collections if isinstance(c, PolyCollection)]
    bare = new_figure().add_subplot()
    plot_library(library, lab, ax=bare, show_coverage=False)
    assert len(bare.child_axes) == 0


def test_tree_paths_follow_next_pointers_to_the_goal(tree, library, lab, tmp_path) -> None:
    starts = default_start_nodes(tree, library)
    figure = plot_tree(tree, library, lab, domain_samples=2)
    ax = figure.axes[0]
    assert len(figure.axes) == 2, "map and colour bar"
    assert figure.axes[1].get_xlabel() == "least cost-to-go from a start point [s]"
    assert 1 <= len(starts) <= 4
    assert len(ax.lines) == 2 * len(starts) + 1, "route and start marker per route, goal star"
    path_lines = ax.lines[0:-1:2]
    widths = [line.get_linewidth() for line in path_lines]
    assert widths == sorted(widths, reverse=True), "later routes thinner, on top"
    assert len({line.get_color() for line in path_lines}) == len(starts), "every route its own colour"
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(polys) == len(starts)
    for line, polygons, node in zip(path_lines, polys, starts):
        path = tree.path_from(node)
        xy = np.column_stack(line.get_data())
        np.testing.assert_allclose(xy[0], library.start_center[node, :2])
        np.testing.assert_allclose(xy[-1], library.goal_center[tree.goal_node, :2])
        assert len(polygons.get_paths()) == 2 * path.size
    goal = library.goal_domain(tree.goal_node).project([0, 1])
    assert len(ax.patches) == 1
    np.testing.assert_allclose(goal.level(ax.patches[0].get_xy()[:-1]), 1.0, atol=LEVEL_TOL)
    reachable = int(np.count_nonzero(tree.reachable))
    assert f"{reachable}/{tree.nodes} nodes" in ax.get_title()
    assert "to the goal (2, 2) m" in ax.get_title() and "node " + str(tree.goal_node) not in ax.get_title()
    assert len(ax.images) == 2, "the map and the free space no reaching start domain covers"
    scatter = _scatters(ax)[-1]
    assert np.nanmin(scatter.get_array()) == 0.0, "the goal's start point has cost 0"
    assert ax.get_xlabel() == "x [m]" and ax.get_aspect() == 1.0
    data = save_figure(figure, tmp_path / "tree.pdf").read_bytes()
    assert data.startswith(b"%PDF") and len(data) > MIN_PNG_BYTES // 10


def test_default_starts_are_distinct_reachable_rest_starts(tree, library) -> None:
    starts = default_start_nodes(tree, library)
    assert len(set(starts)) == len(starts)
    assert tree.goal_node not in starts
    assert all(np.isfinite(tree.cost_to_go[k]) for k in starts)
    assert np.all(library.start_center[starts, 2:] == 0.0)


def test_start_states_pick_the_cheapest_containing_start_domain(tree, library) -> None:
    node = default_start_nodes(tree, library)[0]
    state = library.start_center[node] + np.array([0.01, -0.01, 0.0, 0.0])
    (chosen,) = nodes_for_states(tree, library, [state[:2]])
    assert library.start_domain(chosen).contains_points(state)
    containing = [k for k in range(len(library)) if library.start_domain(k).contains_points(state)]
    assert tree.cost_to_go[chosen] == min(tree.cost_to_go[k] for k in containing)
    assert nodes_for_states(tree, library, [[-10.0, -10.0]]) == []
    ax = plot_tree(tree, library, start_states=[state[:2]], domain_samples=0).axes[0]
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 0
    assert len(ax.images) == 0


def test_unreachable_start_node_is_a_goal_error(tree, library) -> None:
    unreachable = np.flatnonzero(~tree.reachable)
    assert unreachable.size, "the fixture tree should have nodes that cannot reach the goal"
    with pytest.raises(GoalError, match="cannot reach"):
        plot_tree(tree, library, start_nodes=[int(unreachable[0])])
