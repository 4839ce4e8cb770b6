"""Draw an occupancy map: obstacles, unknown space and the inflated margin.

The map is one RGBA image placed at the map's world extent with
``origin="lower"`` (row 0 of :class:`~ballbotnav.maps.occupancy.OccupancyMap`
is the lowest y), free cells transparent. The *margin* is the band the
obstacles grow into when inflated by the footprint radius: the set of
positions the robot's centre may not take.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.patches import Patch

from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.model.params import BallbotParams
from ballbotnav.plotting.axes import figure_and_axes
from ballbotnav.plotting.style import MAP_FIGSIZE

OBSTACLE_RGBA = (0.12, 0.12, 0.12, 1.0)
"""Obstacles: near black."""

UNKNOWN_RGBA = (0.72, 0.68, 0.60, 1.0)
"""Unknown (unmapped) cells: a warm grey, told apart from obstacles."""

MARGIN_RGBA = (0.62, 0.66, 0.78, 0.45)
"""The inflation margin: light slate blue, translucent."""


def margin_radius(occupancy: OccupancyMap, footprint_radius_m: float | None) -> float:
    """Extra inflation (m) still to apply to ``occupancy`` for a footprint radius (None: the model's)."""
    radius = BallbotParams().footprint_radius_m if footprint_radius_m is None else float(footprint_radius_m)
    if radius < 0.0:
        raise ValueError(f"footprint_radius_m must be >= 0, got {footprint_radius_m}")
    return max(radius - occupancy.inflation_radius_m, 0.0)


def map_rgba(occupancy: OccupancyMap, footprint_radius_m: float | None = None) -> np.ndarray:
    """(rows, cols, 4) image of the map, row 0 = lowest y.

    Obstacles near black, unknown cells warm grey, the inflation margin light slate blue,
    free cells transparent.
    """
    rows, cols = occupancy.shape
    image = np.zeros((rows, cols, 4))
    extra = margin_radius(occupancy, footprint_radius_m)
    if extra > 0.0:
        image[occupancy.inflated(extra).occupied] = MARGIN_RGBA
    image[occupancy.occupied] = OBSTACLE_RGBA
    image[occupancy.unknown] = UNKNOWN_RGBA
    return image


def draw_map(
    ax: Axes, occupancy: OccupancyMap, footprint_radius_m: float | None = None, *, legend_handles: list | None = None
) -> AxesImage:
    """Draw the map into ``ax`` and fit the axes to its extent.

    Parameters
    ----------
    ax
        Target axes.
    occupancy
        The (raw or inflated) map.
    footprint_radius_m
        Radius (m) of the margin drawn around obstacles; None: the model's
        footprint radius; 0: no margin. Inflation the map already carries
        counts towards it.
    legend_handles
        If given, proxy legend entries for the obstacles and the margin are
        appended to it.

    Returns
    -------
    AxesImage
        The map image (one per call).
    """
    image = ax.imshow(
        map_rgba(occupancy, footprint_radius_m),
        origin="lower",
        extent=occupancy.extent,
        interpolation="nearest",
        zorder=0,
    )
    x0, x1, y0, y1 = occupancy.extent
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    if legend_handles is not None:
        legend_handles.append(Patch(color=OBSTACLE_RGBA, label="obstacle"))
        if np.any(occupancy.unknown):
            legend_handles.append(Patch(color=UNKNOWN_RGBA, label="unknown (not mapped)"))
        if margin_radius(occupancy, footprint_radius_m) > 0.0 or occupancy.inflation_radius_m > 0.0:
            radius = occupancy.inflation_radius_m + margin_radius(occupancy, footprint_radius_m)
            legend_handles.append(Patch(color=MARGIN_RGBA, label=f"margin: robot radius {radius:g} m"))
    return image


def map_figure(
    ax: Axes | None, occupancy: OccupancyMap | None, footprint_radius_m: float | None = None
) -> tuple[Figure, Axes, list]:
    """The figure and axes of a map plot (a new figure of :data:`MAP_FIGSIZE` if ``ax`` is None), the map drawn.

    Returns
    -------
    figure, ax, handles
        ``handles`` holds the map's legend entries (empty without a map); the plot appends its own.
    """
    figure, ax = figure_and_axes(ax, MAP_FIGSIZE)
    handles: list = []
    if occupancy is not None:
        draw_map(ax, occupancy, footprint_radius_m, legend_handles=handles)
    return figure, ax, handles
