"""A motion-policy library on its map, and its coverage per instantiation grid."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.plotting.axes import (
    ORIENTATION_MARKERS,
    START_COLOR,
    label_plane,
    new_figure,
    path_color,
    root_figure,
)
from ballbotnav.plotting.mapview import draw_map
from ballbotnav.plotting.shadows import xy_shadows
from ballbotnav.plotting.style import legend_outside, set_title, styled

LIBRARY_FIGSIZE = (12.0, 6.0)
"""Size (in) of the library figure: map, legend, coverage bars."""

ORIENTATION_MARKER_SIZE = 10.0
"""Area (pt²) of an orientation marker."""

MARKER_OFFSET = 0.26
"""Orientation markers sit this fraction of the grid spacing off their start point, towards the heading."""

_UNIQUE_DECIMALS = 9
"""Rounding (m) under which two start points count as one."""


@styled
def plot_library(
    library: Library,
    occupancy: OccupancyMap,
    *,
    footprint_radius_m: float | None = None,
    start_domains: bool = True,
    coverage_ax: Axes | None = None,
    show_coverage: bool = True,
    ax: Axes | None = None,
) -> Figure:
    """The library's instance start points by orientation over the map, and its coverage.

    Parameters
    ----------
    library
        The instantiated library.
    occupancy
        The map it was instantiated on.
    footprint_radius_m
        Margin drawn around obstacles (m); None: the model's footprint radius.
    start_domains
        Fill the XY shadows of the distinct start domains (faint green), the
        part of the plane the library can start from.
    coverage_ax
        Axes for the coverage-per-iteration bars; None: a second axes beside
        the map (new figure) or an inset in ``ax``.
    show_coverage
        Draw the coverage bars at all.
    ax
        Axes for the map; None: a new figure with the map and the coverage bars.

    Returns
    -------
    Figure
        Map axes: one image (the map), one scatter per orientation present,
        one collection of start-domain shadows. Coverage axes: one bar per
        instantiation grid.
    """
    if ax is None:
        figure = new_figure(LIBRARY_FIGSIZE)
        if show_coverage and coverage_ax is None:
            ax, coverage_ax = figure.subplots(1, 2, width_ratios=(3.0, 1.1))
        else:
            ax = figure.add_subplot()
    else:
        figure = root_figure(ax)
        if show_coverage and coverage_ax is None:
            coverage_ax = ax.inset_axes((0.64, 0.08, 0.32, 0.3))
    handles: list = []
    draw_map(ax, occupancy, footprint_radius_m, legend_handles=handles)
    if start_domains and len(library):
        shapes, centers = _distinct_start_domains(library)
        ax.add_collection(
            PolyCollection(xy_shadows(centers, shapes), facecolor=START_COLOR, edgecolor="none", alpha=0.08, zorder=1)
        )
        handles.append(Patch(facecolor=START_COLOR, alpha=0.25, label="start domains (XY)"))
    spacing = library.grid_spacing_m
    for turn, marker in enumerate(ORIENTATION_MARKERS):
        mask = library.turns == turn
        if not np.any(mask):
            continue
        points = np.unique(np.round(library.start_center[mask, :2], _UNIQUE_DECIMALS), axis=0)
        heading = turn * np.pi / 2.0
        offset = MARKER_OFFSET * spacing * np.array([np.cos(heading), np.sin(heading)])
        ax.scatter(points[:, 0] + offset[0], points[:, 1] + offset[1], marker=marker, s=ORIENTATION_MARKER_SIZE,
                   color=path_color(turn), linewidths=0, zorder=3)
        handles.append(Line2D([], [], marker=marker, linestyle="", color=path_color(turn),
                              label=f"heading {90 * turn}°: {int(np.count_nonzero(mask))} instances"))
    label_plane(ax)
    legend_outside(ax, handles, title="instance start points, by heading")
    set_title(
        ax,
        f"Library: {len(library)} instances of {len(library.base_palette)} policies"
        + (f" at {library.scales.rungs} scales" if library.scales is not None else "")
        + f", coverage {100.0 * library.coverage:.1f}% (grid h = {spacing:g} m)",
    )
    if show_coverage and coverage_ax is not None:
        _coverage_bars(coverage_ax, library)
    return figure


def _distinct_start_domains(library: Library) -> tuple[np.ndarray, np.ndarray]:
    """Shapes (n, 4, 4) and centres (n, 4) of the distinct start domains of the library."""
    shapes = library.start_shapes()
    key = np.hstack([
        np.round(library.start_center, _UNIQUE_DECIMALS),
        np.round(shapes.reshape(len(library), -1), 6),
    ])
    _, first = np.unique(key, axis=0, return_index=True)
    return shapes[first], library.start_center[first]


def _coverage_bars(ax: Axes, library: Library) -> None:
    history = library.history
    if history:
        labels = [f"{r.iteration}\nh={r.grid_spacing_m:g}" for r in history]
        coverage = np.array([r.coverage for r in history])
    else:
        labels, coverage = ["1"], np.array([library.coverage])
    position = np.arange(len(labels))
    bars = ax.bar(position, 100.0 * coverage, color=START_COLOR, alpha=0.7)
    for bar, value in zip(bars, coverage):
        ax.annotate(f"{100.0 * value:.1f}%", (bar.get_x() + bar.get_width() / 2.0, bar.get_height()),
                    ha="center", va="bottom", fontsize="small")
    ax.set_xticks(position, labels)
    ax.set_ylim(0.0, 110.0)
    ax.set_xlabel("iteration, grid spacing h [m]")
    ax.set_ylabel("coverage [%]")
    ax.set_title("free space covered after each grid", fontsize="medium")
    ax.grid(True, axis="y", linewidth=0.4, alpha=0.5)
