"""Runs in the plane over the map (the paper's Figs. 5, 7 and 8)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

from ballbotnav.navigation.library import Library
from ballbotnav.navigation.occupancy import OccupancyMap
from ballbotnav.navigation.planning import PlanTree
from ballbotnav.plotting.axes import GOAL_COLOR, START_COLOR, figure_and_axes, label_plane, path_color
from ballbotnav.plotting.mapview import draw_map
from ballbotnav.plotting.run_data import RunArrays, RunLike
from ballbotnav.plotting.shadows import ellipsoid_shadow, policy_shadows

EVENT_STYLES: dict[str, dict[str, object]] = {
    "domain_exit": {"marker": "x", "color": "tab:red", "s": 42, "label": "domain exit"},
    "switch": {"marker": "D", "color": "tab:orange", "s": 30, "label": "switch"},
    "balancing": {"marker": "s", "color": "k", "s": 30, "label": "balancing"},
    "resume": {"marker": "^", "color": "tab:purple", "s": 36, "label": "resume"},
    "goal_reached": {"marker": "*", "color": "gold", "s": 110, "label": "goal reached"},
    "handover": {"marker": ".", "color": "0.3", "s": 14, "label": "handover"},
    "stopped": {"marker": "X", "color": "tab:red", "s": 60, "label": "stopped"},
}
"""Scatter style of each event kind the run plot can mark."""

DEFAULT_EVENT_KINDS = ("domain_exit", "switch", "balancing", "resume", "goal_reached", "stopped")
"""Event kinds marked by default (handovers are frequent and left out)."""


def plot_run(
    runs: RunLike | Sequence[RunLike],
    library: Library | None = None,
    occupancy: OccupancyMap | None = None,
    *,
    tree: PlanTree | None = None,
    domains: bool = True,
    event_kinds: Sequence[str] = DEFAULT_EVENT_KINDS,
    footprint_radius_m: float | None = None,
    ax: Axes | None = None,
) -> Figure:
    """One or more runs' XY trajectories over the map, with domains and events.

    For each run: the ball path (solid; dashed grey where no policy was
    active, i.e. balancing), its start (circle) and end (square). With a
    library also: the start domain of the first node (green); the goal
    domains (red) — of the tree's goal node, or without a tree of every goal
    the run planned for or reached (all the goals of a surveillance run),
    else of its last node; at every switch/resume event the start domain of
    the node switched to (dashed); and at every domain exit the outer domain
    ``D'(t)`` that was left (dotted). Events are marked where the robot was
    when they happened.

    Parameters
    ----------
    runs
        A run-like object (:class:`~ballbotnav.plotting.run_data.RunLike`) or
        a sequence of them (e.g. point-point runs from several starts).
    library
        The library the runs' node ids index; None: no domains.
    occupancy
        The map; None: no map.
    tree
        The plan tree; its goal node's goal domain and goal state are drawn.
    domains
        Draw the domains (needs ``library``).
    event_kinds
        Kinds of events to mark (see :data:`EVENT_STYLES`).
    footprint_radius_m
        Margin drawn around obstacles (m); None: the model's footprint radius.
    ax
        Axes to draw into; None: a new figure.

    Returns
    -------
    Figure
        Lines: per run its path, its balancing stretches (if any) and its
        start and end markers; collections: one scatter per marked event kind
        present, the switch and exit domains; patches: start and goal domains.
    """
    figure, ax = figure_and_axes(ax)
    run_list = _as_list(runs)
    data = [RunArrays.of(run) for run in run_list]
    handles: list = []
    if occupancy is not None:
        draw_map(ax, occupancy, footprint_radius_m, legend_handles=handles)
    show_domains = domains and library is not None
    for index, run in enumerate(data):
        color = path_color(index)
        label = f"run {index + 1}" if len(data) > 1 else "trajectory"
        _draw_path(ax, run, color, label, handles)
        if show_domains:
            _draw_run_domains(ax, run, library, color)  # type: ignore[arg-type]
    if show_domains:
        _draw_start_goal(ax, data, library, tree, handles)  # type: ignore[arg-type]
    elif tree is not None:
        ax.plot(*tree.goal_state[:2], marker="*", color=GOAL_COLOR, markersize=12, linestyle="", zorder=6)
    _draw_events(ax, data, event_kinds, handles)
    ax.autoscale_view()
    label_plane(ax)
    ax.legend(handles=handles, loc="best", fontsize="x-small", framealpha=0.85)
    ax.set_title(_title(data), fontsize="medium")
    return figure


def _as_list(runs: RunLike | Sequence[RunLike]) -> list[RunLike]:
    if isinstance(runs, (list, tuple)):
        if not runs:
            raise ValueError("no run to plot")
        return list(runs)
    return [runs]  # type: ignore[list-item]


def _draw_path(ax: Axes, run: RunArrays, color: str, label: str, handles: list) -> None:
    xy = run.state[:, :2]
    ax.plot(xy[:, 0], xy[:, 1], "-", color=color, linewidth=1.5, zorder=4)
    handles.append(Line2D([], [], color=color, label=label))
    balancing = run.policy < 0
    if np.any(balancing):
        masked = np.where(balancing[:, None], xy, np.nan)
        ax.plot(masked[:, 0], masked[:, 1], "--", color="0.35", linewidth=2.0, zorder=5)
        if not any(h.get_label() == "balancing (no policy)" for h in handles):
            handles.append(Line2D([], [], color="0.35", linestyle="--", label="balancing (no policy)"))
    ax.plot(xy[[0], 0], xy[[0], 1], "o", color=color, markersize=6, markeredgecolor="k", zorder=6)
    ax.plot(xy[[-1], 0], xy[[-1], 1], "s", color=color, markersize=6, markeredgecolor="k", zorder=6)


def _draw_run_domains(ax: Axes, run: RunArrays, library: Library, color: str) -> None:
    events = run.events
    switch = events.mask("switch", "resume") & (events.node >= 0)
    if np.any(switch):
        starts = [ellipsoid_shadow(library.start_domain(int(k))) for k in events.node[switch]]
        ax.add_collection(PolyCollection(starts, facecolor="none", edgecolor=color, linestyle="--",
                                         linewidth=0.9, zorder=3))
    exits = events.mask("domain_exit") & (events.node >= 0)
    if np.any(exits):
        shadows = [
            policy_shadows(library.instance(int(node)), [run.timer_at_exit(int(tick))], outer=True)[0]
            for node, tick in zip(events.node[exits], run.tick_at(events.time_s[exits]))
        ]
        ax.add_collection(PolyCollection(shadows, facecolor="none", edgecolor="tab:red", linestyle=":",
                                         linewidth=1.0, zorder=3))


def _draw_start_goal(
    ax: Axes, data: list[RunArrays], library: Library, tree: PlanTree | None, handles: list
) -> None:
    for run in data:
        active = run.policy[run.policy >= 0]
        if active.size:
            shadow = ellipsoid_shadow(library.start_domain(int(active[0])))
            ax.add_patch(Polygon(shadow, closed=True, facecolor=START_COLOR, edgecolor=START_COLOR,
                                 alpha=0.3, zorder=2))
    handles.append(Patch(facecolor=START_COLOR, alpha=0.3, label="start domain"))
    goals: list[int] = []
    if tree is not None:
        goals.append(int(tree.goal_node))
    else:
        for run in data:
            reached = run.events.node[run.events.mask("goal_reached") & (run.events.node >= 0)]
            planned = [int(k) for k in run.goal_nodes] + [int(k) for k in reached]
            active = run.policy[run.policy >= 0]
            if planned:
                goals.extend(planned)
            elif active.size:
                goals.append(int(active[-1]))
    for node in sorted(set(goals)):
        shadow = ellipsoid_shadow(library.goal_domain(node))
        ax.add_patch(Polygon(shadow, closed=True, facecolor=GOAL_COLOR, edgecolor=GOAL_COLOR, alpha=0.35, zorder=2))
    if goals:
        handles.append(Patch(facecolor=GOAL_COLOR, alpha=0.35, label="goal domain"))
    if any(run.events.mask("switch", "resume").any() for run in data):
        handles.append(Line2D([], [], color="0.2", linestyle="--", linewidth=0.9, label="start domain at switch"))
    if any(run.events.mask("domain_exit").any() for run in data):
        handles.append(Line2D([], [], color="tab:red", linestyle=":", label="D'(t) left at exit"))


def _draw_events(ax: Axes, data: list[RunArrays], kinds: Sequence[str], handles: list) -> None:
    for kind in kinds:
        style = dict(EVENT_STYLES.get(kind, {"marker": "o", "color": "0.5", "s": 20, "label": kind}))
        points = []
        for run in data:
            mask = run.events.mask(kind)
            if np.any(mask):
                points.append(run.state[run.tick_at(run.events.time_s[mask]), :2])
        if not points:
            continue
        xy = np.concatenate(points)
        label = str(style.pop("label"))
        ax.scatter(xy[:, 0], xy[:, 1], zorder=7, **style)  # type: ignore[arg-type]
        handles.append(Line2D([], [], marker=style["marker"], color=style["color"], linestyle="",
                              label=f"{label} ({xy.shape[0]})"))


def _title(data: list[RunArrays]) -> str:
    switches = sum(int(np.count_nonzero(r.events.mask("switch"))) for r in data)
    exits = sum(int(np.count_nonzero(r.events.mask("domain_exit"))) for r in data)
    if len(data) == 1:
        run = data[0]
        outcome = f"{run.outcome} " if run.outcome else ""
        return f"Run: {outcome}after {run.duration_s:.1f} s; {exits} domain exits, {switches} switches"
    outcomes = sorted({r.outcome for r in data if r.outcome})
    summary = ", ".join(outcomes) if outcomes else "runs"
    return f"{len(data)} runs ({summary}); {exits} domain exits, {switches} switches"
