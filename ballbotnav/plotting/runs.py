"""Runs in the plane over the map (the paper's Figs. 5, 7 and 8)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Polygon, Rectangle
from numpy.typing import ArrayLike

from ballbotnav.library.instances import Library
from ballbotnav.maps.obstacles import Obstacle, ObstacleLog
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import PlanTree
from ballbotnav.plotting.axes import (
    GOAL_COLOR,
    START_COLOR,
    format_xy,
    label_plane,
    path_color,
)
from ballbotnav.plotting.mapview import map_figure
from ballbotnav.plotting.run_data import ForceLike, RunArrays, RunLike
from ballbotnav.plotting.shadows import ellipsoid_shadow, policy_shadows
from ballbotnav.plotting.style import (
    APPROACH_COLOR,
    FORCE_COLOR,
    OBSTACLE_COLOR,
    OBSTACLE_EDGE,
    OKABE_ITO,
    REFERENCE_COLOR,
    SERIES_COLORS,
    legend_outside,
    sectioned,
    set_title,
    styled,
)

EVENT_STYLES: dict[str, dict[str, object]] = {
    "domain_exit": {"marker": "x", "color": OKABE_ITO["vermillion"], "s": 46, "label": "domain exit"},
    "switch": {"marker": "D", "color": OKABE_ITO["orange"], "s": 30, "label": "switch to a new policy"},
    "balancing": {"marker": "s", "color": "k", "s": 30, "label": "balancing starts"},
    "resume": {"marker": "^", "color": OKABE_ITO["purple"], "s": 36, "label": "resume"},
    "approach": {"marker": "v", "color": APPROACH_COLOR, "s": 36, "label": "approach move starts"},
    "goal_reached": {"marker": "*", "color": OKABE_ITO["yellow"], "s": 140, "label": "goal reached",
                     "edgecolors": "k", "linewidths": 0.6},
    "handover": {"marker": ".", "color": "0.3", "s": 14, "label": "handover"},
    "stopped": {"marker": "X", "color": OKABE_ITO["vermillion"], "s": 60, "label": "stopped"},
    "blocked": {"marker": "P", "color": OBSTACLE_EDGE, "s": 60, "label": "active policy blocked by an obstacle"},
}
"""Scatter style of each event kind the run plot can mark."""

DEFAULT_EVENT_KINDS = ("domain_exit", "switch", "resume", "approach", "goal_reached", "stopped", "blocked")
"""Event kinds marked by default (handovers show as colour changes; balancing as grey dashes)."""

SEGMENT_COLORS = SERIES_COLORS[:6]
"""Colours cycled over the consecutive policies of a single run's path."""

FAINT_ALPHA = 0.22
"""Opacity of the loops of a surveillance run that are not highlighted."""

DIRECTION_ARROWS = 6
"""Direction arrows drawn along a highlighted loop (or a single path)."""

FORCE_ARROW_M_PER_N = 0.012
"""Length of a force arrow per newton of force (m/N)."""

VELOCITY_ARROW_S = 0.8
"""A goal velocity arrow is the distance covered in this time (s)."""

OBSTACLE_SNAPSHOTS = 4
"""Times at which a run figure outlines the perceived obstacles."""
SAME_PLACE_M = 0.02
"""Obstacle outlines closer than this (m) are one standing obstacle: drawn once."""
MULTI_RUN_WIDTH = 4.5
MULTI_RUN_WIDTH_STEP = 1.0
"""Line width (pt) of the first of several runs, and how much thinner each later run is (drawn on top),
so a run that follows another's route stays visible along it."""

BALANCING_COLOR = "0.35"


@styled
def plot_run(
    runs: RunLike | Sequence[RunLike],
    library: Library | None = None,
    occupancy: OccupancyMap | None = None,
    *,
    tree: PlanTree | None = None,
    domains: bool = True,
    reference: bool = True,
    event_kinds: Sequence[str] = DEFAULT_EVENT_KINDS,
    forces: Sequence[ForceLike] = (),
    goal_states: ArrayLike | None = None,
    loop_goals: int | None = None,
    highlight_loop: int | None = None,
    view_margin_m: float | None = None,
    footprint_radius_m: float | None = None,
    ax: Axes | None = None,
) -> Figure:
    """One or more runs' XY trajectories over the map, with the plan, domains and events.

    For each run: the ball path, its start (circle) and end (square). A single
    run's path changes colour at every policy it runs (the policy sequence);
    with several runs each has its own colour. Stretches without a policy are
    dashed: grey while balancing, vermillion during an approach move. With a
    library the planned trajectory — the active policy's centre ``c(τ)`` —
    is dashed dark grey beside the actual one, and the domains are drawn: the
    start domain of the first node (green); the goal domains (red) — of the
    tree's goal node, or without a tree of every goal the run planned for or
    reached, else of its last node; at every switch/resume event the start
    domain of the node switched to (dashed); and at every domain exit the
    outer domain ``D'(t)`` that was left (dotted). Events are marked where the
    robot was when they happened. External forces (a drag) are an arrow at
    the point of application, the path during the force thickened.

    Parameters
    ----------
    runs
        A run-like object (:class:`~ballbotnav.plotting.run_data.RunLike`) or
        a sequence of them (e.g. point-point runs from several starts).
    library
        The library the runs' node ids index; None: no domains and no plan.
    occupancy
        The map; None: no map.
    tree
        The plan tree; its goal node's goal domain and goal state are drawn.
    domains
        Draw the domains (needs ``library``).
    reference
        Draw the planned trajectory (needs ``library``).
    event_kinds
        Kinds of events to mark (see :data:`EVENT_STYLES`).
    forces
        External forces applied to the (first) run (see :class:`~ballbotnav.plotting.run_data.ForceLike`).
    goal_states
        (n, 4) goal states ``[x, y, x', y']`` to mark, with velocity arrows
        (the goals of a surveillance loop).
    loop_goals
        Goals per loop of a surveillance run: the run is cut into loops at
        every ``loop_goals``-th goal reached.
    highlight_loop
        With ``loop_goals``: this loop (0-based; negative counts from the end)
        is drawn strong with direction arrows, the others faint. None: the
        middle complete loop.
    view_margin_m
        Zoom to the runs' paths (and goal) with this margin (m), within the
        map; None: the whole map.
    footprint_radius_m
        Margin drawn around obstacles (m); None: the model's footprint radius.
    ax
        Axes to draw into; None: a new figure.

    Returns
    -------
    Figure
        One map axes; the legend beside it.
    """
    data = [RunArrays.of(run) for run in _as_list(runs)]
    figure, ax, handles = map_figure(ax, occupancy, footprint_radius_m)
    sections = [(0, "Map"), (len(handles), "Path")]
    single = len(data) == 1
    for index, run in enumerate(data):
        if single and loop_goals:
            _draw_loops(ax, run, int(loop_goals), highlight_loop, handles)
        elif single:
            _draw_segments(ax, run, handles)
        else:
            _draw_path(ax, run, path_color(index), f"run {index + 1} from {format_xy(*run.state[0, :2])} m", handles,
                       width=max(MULTI_RUN_WIDTH - MULTI_RUN_WIDTH_STEP * index, 1.2), zorder=4 + 0.01 * index)
    for index, run in enumerate(data):
        _draw_unpowered(ax, run, handles)
        _draw_ends(ax, run, "k" if single else path_color(index))
    handles.append(Line2D([], [], color="k", marker="o", linestyle="", markersize=6, label="start"))
    handles.append(Line2D([], [], color="k", marker="s", linestyle="", markersize=6, markerfacecolor="white",
                          label="end"))
    if reference and library is not None and not loop_goals:
        for run in data:
            planned = run.reference_xy(library)
            ax.plot(planned[:, 0], planned[:, 1], "--", color=REFERENCE_COLOR, linewidth=1.0, zorder=4.5)
        handles.append(Line2D([], [], color=REFERENCE_COLOR, linestyle="--", linewidth=1.0,
                              label="planned: active policy's centre c(τ)"))
    sections.append((len(handles), "Domains"))
    show_domains = domains and library is not None
    if show_domains:
        for index, run in enumerate(data):
            _draw_run_domains(ax, run, library, "0.2" if single else path_color(index))  # type: ignore[arg-type]
        _draw_start_goal(ax, data, library, tree, handles)  # type: ignore[arg-type]
    elif tree is not None:
        ax.plot(*tree.goal_state[:2], marker="*", color=GOAL_COLOR, markersize=12, linestyle="", zorder=6)
    sections.append((len(handles), "Goals, pushes and events"))
    if goal_states is not None:
        _draw_goal_states(ax, np.atleast_2d(np.asarray(goal_states, dtype=float)), handles)
    for force in forces:
        _draw_force(ax, data[0], force, handles)
    _draw_events(ax, data, event_kinds, handles)
    for raw, run in zip(_as_list(runs), data, strict=True):
        log = getattr(raw, "obstacles", None)
        if log is not None and len(log):
            draw_obstacles(ax, log, handles)
            if tree is not None and library is not None:
                _draw_route_before(ax, run, tree, library, handles)
    ax.autoscale_view()
    if view_margin_m is not None:
        _zoom(ax, data, tree, float(view_margin_m))
    label_plane(ax)
    legend_outside(ax, sectioned(handles, sections))
    set_title(ax, _title(data, tree, loop_goals))
    return figure


def _zoom(ax: Axes, data: list[RunArrays], tree: PlanTree | None, margin: float) -> None:
    """Limit the axes to the paths (and the goal) plus ``margin`` on every side, within the current limits."""
    points = [run.state[:, :2] for run in data]
    if tree is not None:
        points.append(np.asarray(tree.goal_state[None, :2], dtype=float))
    xy = np.concatenate(points)
    lower, upper = np.nanmin(xy, axis=0) - margin, np.nanmax(xy, axis=0) + margin
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    ax.set_xlim(max(lower[0], x0), min(upper[0], x1))
    ax.set_ylim(max(lower[1], y0), min(upper[1], y1))


def _as_list(runs: RunLike | Sequence[RunLike]) -> list[RunLike]:
    if isinstance(runs, (list, tuple)):
        if not runs:
            raise ValueError("no run to plot")
        return list(runs)
    return [runs]  # type: ignore[list-item]


def _draw_path(ax: Axes, run: RunArrays, color: str, label: str, handles: list, width: float, zorder: float) -> None:
    xy = run.state[:, :2]
    ax.plot(xy[:, 0], xy[:, 1], "-", color=color, linewidth=width, zorder=zorder, solid_capstyle="round")
    handles.append(Line2D([], [], color=color, linewidth=width, label=label))


def _draw_segments(ax: Axes, run: RunArrays, handles: list) -> None:
    """The actual path, one colour per consecutive policy (balancing and approach stretches are drawn apart)."""
    xy = run.state[:, :2]
    lines, colors = [], []
    active = [seg for seg in run.segments() if seg[2] >= 0]
    for index, (first, last, _) in enumerate(active):
        lines.append(xy[first: min(last + 2, xy.shape[0])])
        colors.append(SEGMENT_COLORS[index % len(SEGMENT_COLORS)])
    if lines:
        ax.add_collection(LineCollection(lines, colors=colors, linewidths=2.2, zorder=4, capstyle="round"))
    _direction_arrows(ax, xy, "k")
    handles.append(Line2D([], [], color=SEGMENT_COLORS[0], linewidth=2.2,
                          label=f"actual path, a colour per policy ({len(active)})"))


def _draw_loops(ax: Axes, run: RunArrays, loop_goals: int, highlight: int | None, handles: list) -> None:
    """A surveillance run: one loop strong with direction arrows, the other loops faint."""
    xy = run.state[:, :2]
    reached = run.events.time_s[run.events.mask("goal_reached")]
    cuts = run.tick_at(reached[loop_goals - 1:: loop_goals]) if reached.size >= loop_goals else np.zeros(0, int)
    bounds = np.r_[0, cuts + 1, xy.shape[0]].astype(int)
    loops = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b - a > 1] or [(0, xy.shape[0])]
    complete = max(len(cuts), 1)
    chosen = complete // 2 if highlight is None else int(highlight) % len(loops)
    color = SERIES_COLORS[0]
    for index, (a, b) in enumerate(loops):
        if index != chosen:
            ax.plot(xy[a:b, 0], xy[a:b, 1], "-", color=color, alpha=FAINT_ALPHA, linewidth=1.2, zorder=3)
    a, b = loops[chosen]
    ax.plot(xy[a:b + 1, 0], xy[a:b + 1, 1], "-", color=color, linewidth=2.4, zorder=4)
    _direction_arrows(ax, xy[a:b + 1], color)
    handles.append(Line2D([], [], color=color, linewidth=2.4, label=f"loop {chosen + 1} of {len(loops)}, "
                          f"{run.t[min(b, run.t.size - 1)] - run.t[a]:.1f} s"))
    handles.append(Line2D([], [], color=color, alpha=FAINT_ALPHA, linewidth=1.2, label="the other loops"))


def _direction_arrows(ax: Axes, xy: np.ndarray, color: str) -> None:
    """Arrowheads at :data:`DIRECTION_ARROWS` points spread by arc length along a path."""
    finite = xy[np.all(np.isfinite(xy), axis=1)]
    if finite.shape[0] < 3:
        return
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(finite, axis=0), axis=1))]
    if arc[-1] <= 0.0:
        return
    for fraction in (np.arange(DIRECTION_ARROWS) + 0.5) / DIRECTION_ARROWS:
        i = int(np.clip(np.searchsorted(arc, fraction * arc[-1]), 1, finite.shape[0] - 1))
        j = int(np.searchsorted(arc, arc[i] + 0.02 * arc[-1]))
        j = min(max(j, i + 1), finite.shape[0] - 1)
        if np.allclose(finite[i], finite[j]):
            continue
        ax.add_patch(FancyArrowPatch(tuple(finite[i]), tuple(finite[j]), arrowstyle="-|>", mutation_scale=14,
                                     color=color, linewidth=0, zorder=6))


def _draw_unpowered(ax: Axes, run: RunArrays, handles: list) -> None:
    """Dashes over the stretches with no policy: grey while balancing, vermillion during approach moves."""
    xy = run.state[:, :2]
    approach = run.approaching()
    balancing = (run.policy < 0) & ~approach
    for mask, color, label in ((balancing, BALANCING_COLOR, "balancing, no policy"),
                               (approach, APPROACH_COLOR, "approach move (unverified, slow)")):
        if not np.any(mask):
            continue
        grown = mask | np.r_[mask[1:], False]
        masked = np.where(grown[:, None], xy, np.nan)
        ax.plot(masked[:, 0], masked[:, 1], "--", color=color, linewidth=2.0, zorder=5)
        if not any(h.get_label() == label for h in handles):
            handles.append(Line2D([], [], color=color, linestyle="--", linewidth=2.0, label=label))


def _draw_ends(ax: Axes, run: RunArrays, color: str) -> None:
    xy = run.state[:, :2]
    ax.plot(xy[[0], 0], xy[[0], 1], "o", color=color, markersize=7, markeredgecolor="white", zorder=7)
    ax.plot(xy[[-1], 0], xy[[-1], 1], "s", color=color, markerfacecolor="white", markersize=6, zorder=7)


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
        ax.add_collection(PolyCollection(shadows, facecolor="none", edgecolor=OKABE_ITO["vermillion"],
                                         linestyle=":", linewidth=1.0, zorder=3))


def _draw_start_goal(
    ax: Axes, data: list[RunArrays], library: Library, tree: PlanTree | None, handles: list
) -> None:
    for run in data:
        active = run.policy[run.policy >= 0]
        if active.size:
            shadow = ellipsoid_shadow(library.start_domain(int(active[0])))
            ax.add_patch(Polygon(shadow, closed=True, facecolor=START_COLOR, edgecolor=START_COLOR,
                                 alpha=0.3, zorder=2))
    handles.append(Patch(facecolor=START_COLOR, alpha=0.3, label="start domain of the first policy"))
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
        handles.append(Line2D([], [], color="0.2", linestyle="--", linewidth=0.9,
                              label="start domain switched into"))
    if any(run.events.mask("domain_exit").any() for run in data):
        handles.append(Line2D([], [], color=OKABE_ITO["vermillion"], linestyle=":", label="D'(t) left at an exit"))


def _draw_goal_states(ax: Axes, goals: np.ndarray, handles: list) -> None:
    """Goal positions (stars) with arrows of their velocities (the distance covered in :data:`VELOCITY_ARROW_S`)."""
    color = OKABE_ITO["green"]
    ax.scatter(goals[:, 0], goals[:, 1], marker="*", s=160, color=OKABE_ITO["yellow"], edgecolors="k",
               linewidths=0.6, zorder=8)
    for index, goal in enumerate(goals):
        if goal.size >= 4 and np.hypot(goal[2], goal[3]) > 0.0:
            tip = goal[:2] + VELOCITY_ARROW_S * goal[2:4]
            ax.add_patch(FancyArrowPatch(tuple(goal[:2]), tuple(tip), arrowstyle="-|>", mutation_scale=16,
                                         color=color, linewidth=2.0, zorder=8))
        ax.annotate(f"goal {index + 1}", tuple(goal[:2]), xytext=(6, 6), textcoords="offset points",
                    fontsize="small", zorder=9)
    speed = float(np.max(np.hypot(goals[:, 2], goals[:, 3]))) if goals.shape[1] >= 4 else 0.0
    handles.append(Line2D([], [], marker="*", color=OKABE_ITO["yellow"], markeredgecolor="k", markersize=11,
                          linestyle="", label="goal state (position)"))
    if speed > 0.0:
        handles.append(Line2D([], [], color=color, linewidth=2.0, marker=">", markevery=[-1],
                              label=f"goal velocity ({speed:g} m/s ≙ arrow of {VELOCITY_ARROW_S * speed:g} m)"))


def _draw_force(ax: Axes, run: RunArrays, force: ForceLike, handles: list) -> None:
    """The path under the force thickened, and an arrow of the force where it started to act."""
    start, end = float(force.start_s), float(force.start_s) + float(force.duration_s)
    inside = (run.t >= start) & (run.t <= end)
    if not np.any(inside):
        return
    xy = run.state[:, :2]
    window = np.where(inside[:, None], xy, np.nan)
    ax.plot(window[:, 0], window[:, 1], "-", color=FORCE_COLOR, linewidth=7.0, alpha=0.35, zorder=3.5,
            solid_capstyle="round")
    vector = np.asarray(force.force_xy, dtype=float)
    origin = xy[int(np.flatnonzero(inside)[0])]
    tip = origin + FORCE_ARROW_M_PER_N * vector
    ax.add_patch(FancyArrowPatch(tuple(origin), tuple(tip), arrowstyle="-|>", mutation_scale=20,
                                 color=FORCE_COLOR, linewidth=2.5, zorder=9))
    magnitude = float(np.hypot(*vector))
    handles.append(Line2D([], [], color=FORCE_COLOR, linewidth=2.5, marker=">", markevery=[-1],
                          label=f"{force.kind}: {magnitude:g} N at t = {start:g}–{end:g} s, applied here"))
    handles.append(Line2D([], [], color=FORCE_COLOR, linewidth=7.0, alpha=0.35, label=f"path during the {force.kind}"))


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
                              markeredgecolor=style.get("edgecolors", style["color"]),
                              label=f"{label} ({xy.shape[0]})"))


def draw_obstacles(ax: Axes, log: ObstacleLog, handles: list | None = None,
                   snapshots: int = OBSTACLE_SNAPSHOTS) -> None:
    """Perceived obstacles: their centres over the run (a dotted track) and outlines at ``snapshots`` times.

    The outlines are drawn at evenly spaced times of the log, fainter for
    earlier ones, each labelled with its time; a legend entry is appended to
    ``handles``.
    """
    ax.plot(log.center[:, 0], log.center[:, 1], linestyle="", marker=".", markersize=1.5, color=OBSTACLE_COLOR,
            alpha=0.6, zorder=5.4)
    times = log.times()
    picked = np.unique(np.linspace(0, times.size - 1, min(snapshots, times.size)).round().astype(int))
    drawn: list[Obstacle] = []
    for rank, index in enumerate(picked):
        alpha = 0.25 + 0.45 * (rank + 1) / picked.size
        for obstacle in log.at(float(times[index])):
            if any(_same_place(obstacle, other) for other in drawn):
                continue  # a standing obstacle: one outline, labelled with the time it was seen
            drawn.append(obstacle)
            ax.add_patch(obstacle_patch(obstacle, alpha))
            ax.annotate(_seen_when(log, obstacle, float(times[index])), obstacle.center, textcoords="offset points",
                        xytext=(6, 6), fontsize=7, color=OBSTACLE_EDGE, zorder=9)
    if handles is not None:
        handles.append(Patch(facecolor=OBSTACLE_COLOR, edgecolor=OBSTACLE_EDGE, alpha=0.6,
                             label="obstacle as perceived, when marked (fainter: earlier)"))


def _same_place(a: Obstacle, b: Obstacle) -> bool:
    return a.box == b.box and a.half_size == b.half_size and float(np.hypot(*np.subtract(a.center, b.center))) < (
        SAME_PLACE_M
    )


def _seen_when(log: ObstacleLog, obstacle: Obstacle, time_s: float) -> str:
    """``"3.2 s"`` for a moving obstacle; ``"0.5–4.0 s"`` for one seen standing there over that window."""
    here = (np.hypot(*(log.center - np.asarray(obstacle.center)).T) < SAME_PLACE_M) & np.all(
        log.half_size == np.asarray(obstacle.half_size), axis=1
    )
    first, last = float(log.time_s[here].min()), float(log.time_s[here].max())
    return f"{first:.1f}–{last:.1f} s" if last - first > 0.5 else f"{time_s:.1f} s"


def obstacle_patch(obstacle: Obstacle, alpha: float) -> Patch:
    """A disc or box patch for an obstacle at its centre."""
    if obstacle.box:
        hx, hy = obstacle.half_size
        return Rectangle((obstacle.center[0] - hx, obstacle.center[1] - hy), 2 * hx, 2 * hy, facecolor=OBSTACLE_COLOR,
                         edgecolor=OBSTACLE_EDGE, alpha=alpha, zorder=5.5)
    return Circle(obstacle.center, obstacle.half_size[0], facecolor=OBSTACLE_COLOR, edgecolor=OBSTACLE_EDGE,
                  alpha=alpha, zorder=5.5)


def _draw_route_before(ax: Axes, run: RunArrays, tree: PlanTree, library: Library, handles: list) -> None:
    """The route the tree planned from the node the first ``blocked`` event stopped (before the repair)."""
    mask = run.events.mask("blocked")
    if not np.any(mask):
        return
    node = int(run.events.node[mask][0])
    if node < 0 or not tree.reachable[node]:
        return
    centres = np.concatenate([library.instance(int(k)).center[:, :2] for k in tree.path_from(node)])
    ax.plot(centres[:, 0], centres[:, 1], linestyle=(0, (1, 1.5)), color=OBSTACLE_EDGE, linewidth=1.8, zorder=4.6)
    handles.append(Line2D([], [], linestyle=(0, (1, 1.5)), color=OBSTACLE_EDGE, linewidth=1.8,
                          label="route planned before the obstacle"))


def _title(data: list[RunArrays], tree: PlanTree | None, loop_goals: int | None = None) -> str:
    switches = _count(sum(int(np.count_nonzero(r.events.mask("switch"))) for r in data), "switch", "switches")
    exits = _count(sum(int(np.count_nonzero(r.events.mask("domain_exit"))) for r in data), "domain exit",
                   "domain exits")
    goal = f" to the goal {format_xy(*tree.goal_state[:2])} m" if tree is not None else ""
    if len(data) == 1 and loop_goals:
        run = data[0]
        reached = int(np.count_nonzero(run.events.mask("goal_reached")))
        return (f"Surveillance: {reached} goal states reached in {run.duration_s:.1f} s, "
                f"{reached // int(loop_goals)} loops through {int(loop_goals)} moving goals; {exits}")
    if len(data) == 1:
        run = data[0]
        outcome = run.outcome.replace("_", " ") if run.outcome else "run"
        return f"Run{goal}: {outcome} after {run.duration_s:.1f} s; {exits}, {switches}"
    outcomes = sorted({r.outcome.replace("_", " ") for r in data if r.outcome})
    summary = f"all {outcomes[0]}" if len(outcomes) == 1 and all(r.outcome for r in data) else ", ".join(outcomes)
    summary = summary or "runs"
    return f"{len(data)} runs{goal} ({summary}); {exits}, {switches}"


def _count(number: int, one: str, many: str) -> str:
    return f"{number} {one if number == 1 else many}"
