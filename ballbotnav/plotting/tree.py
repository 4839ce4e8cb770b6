"""The single-goal optimal tree with domain projections (the paper's Fig. 4)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon
from numpy.typing import ArrayLike

from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import PlanTree, as_goal_state
from ballbotnav.planning.reach import reach_index
from ballbotnav.plotting.axes import (
    COST_UNITS,
    GOAL_COLOR,
    format_xy,
    label_plane,
    path_color,
)
from ballbotnav.plotting.mapview import map_figure, margin_radius
from ballbotnav.plotting.shadows import ellipsoid_shadow, policy_shadows, sample_times
from ballbotnav.plotting.style import OKABE_ITO, legend_outside, set_title, styled

DEFAULT_STARTS = 4
"""Start nodes picked when none are given: the reachable rest starts nearest the corners."""

_UNIQUE_DECIMALS = 9

COST_DOT_SIZE = 34.0
"""Area (pt²) of a start point's cost-to-go dot."""

UNREACHED_RGBA = (0.80, 0.47, 0.65, 0.40)
"""Free cells whose rest state is in no start domain that reaches the goal (reddish purple, translucent)."""

ROUTE_WIDTH = 5.0
ROUTE_WIDTH_STEP = 1.2
"""Line width (pt) of the first route and how much thinner each later one is (drawn on top of it)."""

ROUTE_STYLES = ("-", (0, (6, 2)), (0, (3, 1.5)), (0, (1, 1.2)))
"""Line style of each route: a route merging into another stays visible on it."""


def unreached_cells(tree: PlanTree, library: Library, occupancy: OccupancyMap,
                    footprint_radius_m: float | None = None) -> np.ndarray:
    """Free cells (of the map inflated by the footprint) whose rest state no reaching start domain covers.

    A robot standing still there has no verified way to the goal (it may still
    get there on an approach move).

    Parameters
    ----------
    tree
        The plan tree; its reachable nodes' start domains count.
    library
        The library its nodes index.
    occupancy
        The map.
    footprint_radius_m
        Footprint radius the free space is shrunk by (m); None: the model's.

    Returns
    -------
    ndarray (rows, cols) bool
        True at free cells whose centre at rest ``[x, y, 0, 0]`` lies in no such start domain.
    """
    free = _free_cells(occupancy, footprint_radius_m)
    centres = occupancy.cell_centres()[free]
    states = np.hstack([centres, np.zeros_like(centres)])
    out = np.zeros(free.shape, dtype=bool)
    out[free] = ~reach_index(library, tree).covered(states)
    return out


def _free_cells(occupancy: OccupancyMap, footprint_radius_m: float | None) -> np.ndarray:
    """(rows, cols) bool: cells where the robot's centre may be (free after inflating by the footprint)."""
    extra = margin_radius(occupancy, footprint_radius_m)
    return ~(occupancy.inflated(extra).occupied if extra > 0.0 else occupancy.occupied)


@styled
def plot_tree(
    tree: PlanTree,
    library: Library,
    occupancy: OccupancyMap | None = None,
    *,
    start_nodes: Sequence[int] | None = None,
    start_states: ArrayLike | None = None,
    domain_samples: int = 3,
    footprint_radius_m: float | None = None,
    unreached: bool = True,
    ax: Axes | None = None,
) -> Figure:
    """Optimal policy sequences from a few starts to the goal, with their domains.

    Every distinct start point of the library is a dot coloured by the
    lowest cost-to-go of the nodes starting there (grey crosses: no node
    there reaches the goal). For each start, the path of ``next`` pointers
    to the goal node is drawn as the concatenated centre paths of its
    policies, with the XY shadows of ``D(t)`` of every policy on it at
    ``domain_samples`` times in the path's colour. The goal node's goal
    domain is filled red and the goal state starred.

    Parameters
    ----------
    tree
        The plan tree.
    library
        The library its nodes index.
    occupancy
        The map; None: no map.
    start_nodes
        Nodes to start the paths from (must reach the goal).
    start_states
        (n, 2) or (n, 4) start states; each starts at the node with the
        lowest cost-to-go whose start domain contains it (states in no
        reachable start domain are skipped). Used when ``start_nodes`` is None.
    domain_samples
        Shadows of ``D(t)`` drawn per policy on a path (0: none).
    footprint_radius_m
        Margin drawn around obstacles (m); None: the model's footprint radius.
    unreached
        With a map: shade the free cells from which, at rest, no start domain
        of a node that reaches the goal can be entered (:func:`unreached_cells`).
    ax
        Axes to draw into; None: a new figure.

    Returns
    -------
    Figure
        Images: the map, then (with ``unreached`` and some such cell) the
        unreached cells. Collections: the start-point scatter (and one of unreachable
        points, if any), one domain collection per path; lines: one per path
        plus start markers and the goal star; patches: the goal domain.
        The colour bar is a second axes.

    Raises
    ------
    GoalError
        If a given start node cannot reach the goal.
    """
    if tree.nodes != len(library):
        raise ValueError(f"tree has {tree.nodes} nodes but the library has {len(library)} instances")
    figure, ax, handles = map_figure(ax, occupancy, footprint_radius_m)
    if occupancy is not None:
        cut_off = unreached_cells(tree, library, occupancy, footprint_radius_m) if unreached else None
        if cut_off is not None and np.any(cut_off):
            image = np.zeros(cut_off.shape + (4,))
            image[cut_off] = UNREACHED_RGBA
            ax.imshow(image, origin="lower", extent=occupancy.extent, interpolation="nearest", zorder=0.5)
            free = np.count_nonzero(_free_cells(occupancy, footprint_radius_m))
            share = 100.0 * np.count_nonzero(cut_off) / max(free, 1)
            handles.append(Patch(color=UNREACHED_RGBA,
                                 label=f"free, but at rest in no start domain of a\nnode that reaches the goal "
                                       f"({share:.0f}% of the free space)"))
    unit = COST_UNITS.get(tree.criterion, "")
    scatter = _cost_scatter(ax, tree, library, handles)
    if scatter is not None:
        bar = figure.colorbar(scatter, ax=ax, shrink=0.6, location="bottom", aspect=30)
        bar.set_label(f"least cost-to-go from a start point [{unit}]")
    if start_nodes is not None:
        starts = [int(n) for n in start_nodes]
    elif start_states is not None:
        starts = nodes_for_states(tree, library, start_states)
    else:
        starts = default_start_nodes(tree, library)
    for index, node in enumerate(starts):
        path = tree.path_from(node)
        color = path_color(index)
        # Later paths thinner, so a path that merges into an earlier one stays visible on it.
        style = ROUTE_STYLES[index % len(ROUTE_STYLES)]
        _draw_path(ax, library, path, color, domain_samples, width=max(ROUTE_WIDTH - ROUTE_WIDTH_STEP * index, 1.2),
                   style=style, zorder=6 + 0.01 * index)
        cost = tree.cost_to_go[node]
        handles.append(Line2D([], [], color=color, marker="o", linestyle=style, linewidth=2.0,
                              label=f"route from {format_xy(*library.start_center[node, :2])} m: "
                                    f"{path.size} policies, {cost:.1f} {unit}"))
    ax.add_patch(Polygon(ellipsoid_shadow(library.goal_domain(tree.goal_node)), closed=True,
                         facecolor=GOAL_COLOR, edgecolor=GOAL_COLOR, alpha=0.45, zorder=5))
    handles.append(Patch(facecolor=GOAL_COLOR, alpha=0.45, label="goal domain"))
    handles.append(Line2D([], [], marker="*", color=OKABE_ITO["yellow"], markeredgecolor="k", markersize=12,
                          linestyle="", label="goal state"))
    if domain_samples > 0 and starts:
        handles.append(Patch(facecolor="0.5", alpha=0.2, label=f"D(t) along a route, {domain_samples} per policy"))
    ax.plot(*tree.goal_state[:2], marker="*", color=OKABE_ITO["yellow"], markeredgecolor="k", markersize=16,
            linestyle="", zorder=8)
    ax.autoscale_view()
    label_plane(ax)
    legend_outside(ax, handles)
    reachable = int(np.count_nonzero(tree.reachable))
    criterion = {"time": "fastest", "distance": "shortest"}.get(tree.criterion, tree.criterion)
    set_title(
        ax,
        f"Tree of {criterion} policy sequences to the goal {format_xy(*tree.goal_state[:2])} m: "
        f"{reachable}/{tree.nodes} nodes reach the goal",
    )
    return figure


def default_start_nodes(tree: PlanTree, library: Library, count: int = DEFAULT_STARTS) -> list[int]:
    """Up to ``count`` reachable start nodes spread over the map.

    Candidates are the reachable nodes that start at rest (all reachable
    nodes if none does). For each corner of the candidates' bounding box,
    the candidate start point nearest to it is taken, and there the node
    with the lowest cost-to-go (duplicates and the goal node dropped).
    """
    reachable = np.flatnonzero(tree.reachable & (np.arange(tree.nodes) != tree.goal_node))
    if reachable.size == 0:
        return []
    at_rest = reachable[np.all(np.abs(library.start_center[reachable, 2:]) <= 1e-9, axis=1)]
    candidates = at_rest if at_rest.size else reachable
    xy = library.start_center[candidates, :2]
    lower, upper = xy.min(axis=0), xy.max(axis=0)
    corners = np.array([[lower[0], lower[1]], [upper[0], lower[1]], [lower[0], upper[1]], [upper[0], upper[1]]])
    chosen: list[int] = []
    for corner in corners[: max(int(count), 0)]:
        distance = np.round(np.linalg.norm(xy - corner, axis=1), _UNIQUE_DECIMALS)
        here = candidates[distance == distance.min()]
        node = tree.best(here)
        if node >= 0 and node not in chosen:
            chosen.append(node)
    return chosen


def nodes_for_states(tree: PlanTree, library: Library, states: ArrayLike) -> list[int]:
    """For each start state, the node of least cost-to-go whose start domain contains it (skipped if none)."""
    values = np.atleast_2d(np.asarray(states, dtype=float))
    shapes = library.start_shapes()
    chosen: list[int] = []
    for state in values:
        s = as_goal_state(state, "start")
        error = s - library.start_center
        inside = np.flatnonzero(np.einsum("ni,nij,nj->n", error, shapes, error) <= 1.0)
        node = tree.best(inside)
        if node >= 0:
            chosen.append(node)
    return chosen


def _cost_scatter(ax: Axes, tree: PlanTree, library: Library, handles: list):  # noqa: ANN202
    """Scatter of distinct start points coloured by their least cost-to-go; returns the mappable."""
    if tree.nodes == 0:
        return None
    xy = np.round(library.start_center[:, :2], _UNIQUE_DECIMALS)
    points, inverse = np.unique(xy, axis=0, return_inverse=True)
    best = np.full(points.shape[0], np.inf)
    np.minimum.at(best, inverse.reshape(-1), tree.cost_to_go)
    finite = np.isfinite(best)
    unreachable = points[~finite]
    if unreachable.size:
        ax.scatter(unreachable[:, 0], unreachable[:, 1], marker="x", s=14, color="0.45", linewidths=0.8, zorder=3)
        handles.append(Line2D([], [], marker="x", color="0.45", linestyle="",
                              label="start point, no node there reaches the goal"))
    if not np.any(finite):
        return None
    handles.append(Line2D([], [], marker="o", color="#3b528b", linestyle="", markersize=6,
                          label="start point, coloured by cost-to-go"))
    return ax.scatter(points[finite, 0], points[finite, 1], c=best[finite], cmap="viridis", s=COST_DOT_SIZE,
                      edgecolors="white", linewidths=0.3, zorder=3)


def _draw_path(ax: Axes, library: Library, path: np.ndarray, color: str, domain_samples: int, width: float,
               style: object = "-", zorder: float = 6.0) -> None:
    centres, shadows = [], []
    for node in path:
        policy = library.instance(int(node))
        centres.append(policy.center[:, :2])
        if domain_samples > 0:
            shadows.append(policy_shadows(policy, sample_times(policy.duration_s, domain_samples)))
    if shadows:
        ax.add_collection(PolyCollection(np.concatenate(shadows), facecolor=color, edgecolor=color,
                                         alpha=0.12, linewidth=0.5, zorder=2))
    line = np.concatenate(centres)
    ax.plot(line[:, 0], line[:, 1], linestyle=style, color=color, linewidth=width, zorder=zorder)
    ax.plot(line[[0], 0], line[[0], 1], "o", color=color, markeredgecolor="k", markersize=7, zorder=7)
