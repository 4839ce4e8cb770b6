"""The policy graph over the map: which start points lead to which."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from scipy.sparse.csgraph import connected_components

from ballbotnav.graph.build import PolicyGraph
from ballbotnav.graph.policy_graph import JunctionGraph
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.plotting.axes import label_plane
from ballbotnav.plotting.mapview import map_figure
from ballbotnav.plotting.style import OKABE_ITO, legend_outside, set_title, styled

MAX_LINKS = 2500
"""Most links between distinct start points drawn (an even subsample beyond it)."""

NODE_DOT_SIZE = 30.0
"""Area (pt²) of a start point's dot, up to :data:`FULL_SIZE_POINTS` start points."""

FULL_SIZE_POINTS = 500
"""Beyond this many start points the dots shrink in proportion (a building has tens of thousands), to
:data:`SMALLEST_DOT_SIZE` at least."""

SMALLEST_DOT_SIZE = 0.5
"""Smallest area (pt²) of a start point's dot."""

LINK_COLOR = "0.35"
LINK_ALPHA = 0.25

_UNIQUE_DECIMALS = 9


@styled
def plot_graph(
    graph: PolicyGraph | JunctionGraph,
    library: Library,
    occupancy: OccupancyMap | None = None,
    *,
    max_links: int = MAX_LINKS,
    footprint_radius_m: float | None = None,
    ax: Axes | None = None,
) -> Figure:
    """The graph's nodes at their start centres, its edges as links between them, nodes coloured by degree.

    Nodes starting at the same point are one dot, coloured by the number of
    edges leaving that point; an edge ``i → j`` is a faint line from the start
    centre of ``i`` to that of ``j`` (one line per pair of points, at most
    ``max_links`` of them, evenly subsampled). Points none of whose nodes lie
    in the largest strongly connected component (from where the robot can
    not come back to the rest of the graph) are ringed in vermillion.

    Parameters
    ----------
    graph
        The policy graph, explicit or factored through junction states (drawn without expanding it).
    library
        The library its nodes index.
    occupancy
        The map; None: no map.
    max_links
        Cap on the links drawn.
    footprint_radius_m
        Margin drawn around obstacles (m); None: the model's footprint radius.
    ax
        Axes to draw into; None: a new figure.

    Returns
    -------
    Figure
        Map axes with the links (one line collection) and the node scatter; the colour bar is a second axes.
    """
    if graph.nodes != len(library):
        raise ValueError(f"graph has {graph.nodes} nodes but the library has {len(library)} instances")
    figure, ax, handles = map_figure(ax, occupancy, footprint_radius_m)
    xy = np.round(library.start_center[:, :2], _UNIQUE_DECIMALS)
    points, point_of = np.unique(xy, axis=0, return_inverse=True)
    point_of = point_of.reshape(-1)
    if isinstance(graph, JunctionGraph):
        # every member of a state starts where the state does, and a chain state's members where it does: an
        # instance's edges to a state link the same two start points as its explicit edges through it
        search, count = graph.graph, graph.instances
        point_of = np.concatenate([point_of, point_of[np.asarray(graph.state_member, dtype=np.int64)]])
        stored = int(search.indptr[count])  # the instances' rows come first
        edges = np.stack([search.sources()[:stored], search.indices[:stored]], axis=1).astype(np.int64)
        out_degree = graph.explicit_out_degree().astype(float)
        explicit_edges = int(out_degree.sum())
    else:
        search, count, edges = graph, graph.nodes, graph.edge_array()
        out_degree = np.diff(graph.indptr).astype(float)
        explicit_edges = graph.edges
    pairs = np.unique(point_of[edges], axis=0) if edges.size else np.zeros((0, 2), dtype=np.int64)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    shown = pairs
    if pairs.shape[0] > max_links > 0:
        shown = pairs[np.linspace(0, pairs.shape[0] - 1, int(max_links)).astype(int)]
    ax.add_collection(LineCollection(points[shown], colors=LINK_COLOR, alpha=LINK_ALPHA, linewidths=0.6, zorder=2))
    handles.append(Line2D([], [], color=LINK_COLOR, alpha=0.6,
                          label=f"link between start points ({shown.shape[0]} of {pairs.shape[0]} shown)"))
    degree = np.bincount(point_of[:count], weights=out_degree, minlength=points.shape[0])
    dot = max(SMALLEST_DOT_SIZE, NODE_DOT_SIZE * min(1.0, FULL_SIZE_POINTS / max(points.shape[0], 1)))
    scatter = ax.scatter(points[:, 0], points[:, 1], c=degree, cmap="viridis", s=dot,
                         edgecolors="white", linewidths=0.3, zorder=4)
    bar = figure.colorbar(scatter, ax=ax, shrink=0.6, location="bottom", aspect=30)
    bar.set_label("edges leaving a start point [count]")
    handles.append(Line2D([], [], marker="o", color="#3b528b", linestyle="", label="start point of nodes"))
    if graph.nodes:
        # a path between instances through states is a path of explicit edges: the same components
        _, component = connected_components(search.csr(), directed=True, connection="strong")
        component = component[:count]
        largest = np.bincount(component).argmax()
        in_core = np.bincount(point_of[:count], weights=(component == largest).astype(float),
                              minlength=points.shape[0]) > 0
        outside = points[~in_core]
        if outside.size:
            ax.scatter(outside[:, 0], outside[:, 1], s=dot * 2.5, facecolors="none",
                       edgecolors=OKABE_ITO["vermillion"], linewidths=min(1.0, dot / NODE_DOT_SIZE * 3.0), zorder=5)
            handles.append(Line2D([], [], marker="o", markerfacecolor="none", color=OKABE_ITO["vermillion"],
                                  linestyle="", label="outside the largest strongly connected part"))
    ax.autoscale_view()
    label_plane(ax)
    legend_outside(ax, handles)
    relation = graph.relation.replace("_", " ")
    set_title(ax, f"Policy graph: {graph.nodes} nodes at {points.shape[0]} start points, "
                 f"{explicit_edges} edges ('{relation}')")
    return figure
