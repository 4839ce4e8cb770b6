"""Every figure reads without explanation: units on its axes, legends off the data, titles in words."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ballbotnav.drivers.settings import ScriptedForce
from ballbotnav.plotting import (
    animate_run,
    plot_body_angles,
    plot_graph,
    plot_library,
    plot_policy_domains,
    plot_primitive_families,
    plot_primitives,
    plot_run,
    plot_tree,
)

UNIT = re.compile(r"\[[^\]]+\]|\([^)]+\)")
"""An axis label carries its unit in brackets or parentheses."""

NODE_ID = re.compile(r"\bnodes? \d+\b|\bnode\s*#?\d+|\bid\s*\d+", re.IGNORECASE)
"""A raw node id in a title ("node 76"); counts such as "498/5590 nodes" are words."""

OVERLAP_PX = 1.0
"""Legend and data area may touch, not overlap by more than this (px)."""

DRAG = ScriptedForce(kind="drag", start_s=1.0, duration_s=0.8, force_xy=(0.0, 40.0), ramp_s=0.1)


def _figures(primitives, policies, library, lab, graph, tree, fake_run, run_result):  # noqa: ANN202
    return {
        "primitives": plot_primitives(primitives),
        "families": plot_primitive_families(primitives),
        "domains": plot_policy_domains(policies["turn_left_slow"]),
        "library": plot_library(library, lab),
        "graph": plot_graph(graph, library, lab),
        "tree": plot_tree(tree, library, lab),
        "run": plot_run(fake_run, library, lab, tree=tree, forces=[DRAG]),
        "runs": plot_run([fake_run, run_result], library, lab, tree=tree),
        "loops": plot_run(fake_run, library, lab, domains=False, loop_goals=1,
                          goal_states=[[2.0, 2.0, 0.5, 0.0]]),
        "angles": plot_body_angles(run_result, forces=[DRAG]),
    }


@pytest.fixture(scope="module")
def figures(primitives, policies, library, lab, graph, tree, fake_run, run_result) -> dict:
    drawn = _figures(primitives, policies, library, lab, graph, tree, fake_run, run_result)
    for figure in drawn.values():
        figure.canvas.draw()
    return drawn


def _labelled_axes(figure) -> list:
    return [ax for ax in figure.axes if ax.get_xlabel() or ax.get_ylabel()]


@pytest.mark.parametrize("name", ["primitives", "families", "domains", "library", "graph", "tree", "run", "runs", "loops",
                                  "angles"])
def test_every_axis_label_carries_a_unit(figures, name) -> None:
    axes = _labelled_axes(figures[name])
    assert axes, f"{name}: no labelled axes"
    for ax in axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert not label or UNIT.search(label), f"{name}: axis label {label!r} has no unit"
        if ax.get_aspect() == 1.0:
            assert ax.get_xlabel() and ax.get_ylabel(), f"{name}: a map axes lacks a label"


@pytest.mark.parametrize("name", ["primitives", "families", "domains", "library", "graph", "tree", "run", "runs", "loops",
                                  "angles"])
def test_legends_stay_off_the_data_and_inside_the_figure(figures, name) -> None:
    figure = figures[name]
    renderer = figure.canvas.get_renderer()
    legends = [ax.get_legend() for ax in figure.axes if ax.get_legend() is not None]
    assert legends, f"{name}: no legend"
    page = figure.bbox
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in figure.axes:
            area = ax.get_window_extent(renderer)
            width = min(box.x1, area.x1) - max(box.x0, area.x0)
            height = min(box.y1, area.y1) - max(box.y0, area.y0)
            assert width <= OVERLAP_PX or height <= OVERLAP_PX, f"{name}: legend over the data of an axes"
        assert box.x0 >= page.x0 - OVERLAP_PX and box.x1 <= page.x1 + OVERLAP_PX, f"{name}: legend cut off"
        assert box.y0 >= page.y0 - OVERLAP_PX and box.y1 <= page.y1 + OVERLAP_PX, f"{name}: legend cut off"


@pytest.mark.parametrize("name", ["primitives", "families", "domains", "library", "graph", "tree", "run", "runs", "loops",
                                  "angles"])
def test_titles_are_words_without_node_ids(figures, name) -> None:
    figure = figures[name]
    titles = [ax.title for ax in figure.axes if ax.get_title()]
    assert titles, f"{name}: no title"
    for title in titles:
        assert not NODE_ID.search(title.get_text()), f"{name}: raw node id in {title.get_text()!r}"
        box = title.get_window_extent(figure.canvas.get_renderer())
        assert box.x0 >= figure.bbox.x0 - OVERLAP_PX and box.x1 <= figure.bbox.x1 + OVERLAP_PX, (
            f"{name}: title {title.get_text()!r} runs off the figure")


def test_animation_frames_are_large_and_explain_themselves(run_result, library, lab) -> None:
    animation = animate_run(run_result, library, lab, max_frames=4)
    figure = animation.figure
    width, height = figure.get_size_inches() * figure.dpi
    assert width >= 800 and height >= 800
    assert figure.legends, "a legend explains the frame"
    frame = animation.frames // 2
    artists = animation.draw_frame(frame)
    title = artists[3].get_text()
    assert re.search(r"t = +\d+\.\d\d s", title), "a clock"
    assert not NODE_ID.search(title)
    figure.canvas.draw()
    box = figure.legends[0].get_window_extent()
    area = figure.axes[0].get_window_extent()
    assert box.y1 <= area.y0 + OVERLAP_PX, "the legend is below the map"
    assert len(figure.axes[0].child_axes) == 1, "the lean indicator"
    node = int(run_result.policy[animation.ticks[frame]])
    if node >= 0:
        assert library.names[node] in artists[4].get_text(), "the active domain is labelled"


def test_graph_figure_draws_links_between_start_points(graph, library, lab) -> None:
    from matplotlib.collections import LineCollection, PathCollection

    ax = plot_graph(graph, library, lab, max_links=50).axes[0]
    (links,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert 0 < len(links.get_segments()) <= 50
    starts = np.unique(np.round(library.start_center[:, :2], 9), axis=0)
    scatter = [c for c in ax.collections if isinstance(c, PathCollection)][0]
    assert len(scatter.get_offsets()) == len(starts)
    assert f"{graph.edges} edges" in ax.get_title()


def test_unreached_cells_are_free_and_outside_every_reaching_start_domain(tree, library, lab) -> None:
    from ballbotnav.plotting.tree import unreached_cells

    cut_off = unreached_cells(tree, library, lab, 0.25)
    assert cut_off.shape == lab.shape and not np.any(cut_off & lab.occupied)
    centres = lab.cell_centres()
    reaching = np.flatnonzero(tree.reachable)
    rows, cols = np.nonzero(cut_off)
    for i, j in list(zip(rows, cols))[:: max(len(rows) // 25, 1)]:
        state = np.r_[centres[i, j], 0.0, 0.0]
        assert not any(library.start_domain(int(k)).contains_points(state) for k in reaching)


def test_a_run_shorter_than_a_loop_still_draws(fake_run, library, lab) -> None:
    ax = plot_run(fake_run, library, lab, domains=False, loop_goals=50).axes[0]
    assert "Surveillance" in ax.get_title()


def test_a_junction_graph_draws_the_explicit_graph_s_figure(graph, library, lab) -> None:
    """Factored through its states, the graph gives the same links, degrees, core and title, without expanding."""
    from matplotlib.collections import LineCollection, PathCollection

    from ballbotnav.graph.junction import build_junction_graph

    figures = [plot_graph(g, library, lab, max_links=10**6) for g in (graph, build_junction_graph(library))]
    axes = [f.axes[0] for f in figures]
    links = [[c for c in ax.collections if isinstance(c, LineCollection)][0].get_segments() for ax in axes]
    assert len(links[0]) > 0
    np.testing.assert_array_equal(np.asarray(links[0]), np.asarray(links[1]))
    for first, second in zip(*[[c for c in ax.collections if isinstance(c, PathCollection)] for ax in axes], strict=True):
        np.testing.assert_array_equal(first.get_offsets(), second.get_offsets())
        np.testing.assert_array_equal(first.get_array(), second.get_array())  # degree colours (None for rings)
    assert axes[0].get_title() == axes[1].get_title()
