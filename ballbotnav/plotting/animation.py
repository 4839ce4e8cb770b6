"""An animation of a run: the robot's disc, its active domain and its trail.

:func:`animate_run` builds the animation (a
:class:`matplotlib.animation.FuncAnimation` on a detached Agg figure);
:func:`save_animation` writes it as an animated GIF (Pillow) or, when
``ffmpeg`` is on the PATH, as MP4, atomically (a GIF is blitted: the static
map is drawn once). Frames are taken every
``1 / fps`` seconds of robot time, at most ``max_frames`` of them: a run
longer than ``max_frames / fps`` seconds plays faster than real time, and the
title shows the robot time of every frame.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle
from PIL import Image

from ballbotnav.errors import ConfigError
from ballbotnav.library.instances import Library
from ballbotnav.maps.obstacles import ObstacleLog
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.model.params import BallbotParams
from ballbotnav.plotting.axes import GOAL_COLOR, label_plane, new_figure
from ballbotnav.plotting.mapview import draw_map
from ballbotnav.plotting.run_data import RunArrays, RunLike
from ballbotnav.plotting.save import check_target, write_atomically
from ballbotnav.plotting.shadows import OUTLINE_POINTS, policy_shadows, unit_circle
from ballbotnav.plotting.style import (
    APPROACH_COLOR,
    LEGEND_SIZE,
    OBSTACLE_COLOR,
    OBSTACLE_EDGE,
    OKABE_ITO,
    RC_STYLE,
    TITLE_SIZE,
)

DEFAULT_FPS = 15.0
"""Frames per second of robot time (and of playback)."""

MAX_FRAMES = 200
"""Most frames of one animation."""

GIF_COLORS = 64
"""Palette size of the GIF (a map figure has few colours)."""

PALETTE_SAMPLES = 8
"""Frames the GIF's one palette is computed from."""

ANIMATION_FORMATS = (".gif", ".mp4")
"""Suffixes :func:`save_animation` writes (.mp4 needs ffmpeg)."""

ACTIVE_COLOR = OKABE_ITO["blue"]
BALANCING_COLOR = "0.55"
DOMAIN_COLOR = OKABE_ITO["green"]

FRAME_SIZE_IN = (8.4, 8.4)
FRAME_DPI = 100.0
"""Frames are 840 × 840 px."""

LEAN_INSET = (0.02, 0.02, 0.2, 0.2)
"""Where the lean indicator sits in the map axes (axes fraction: x, y, width, height)."""


@dataclasses.dataclass(frozen=True, eq=False)
class RunAnimation:
    """A run's animation, ready to save.

    Attributes
    ----------
    figure : Figure
        The figure the frames are drawn on.
    draw_frame : callable
        ``draw_frame(i)`` updates the figure's artists to frame ``i`` and returns the
        changed ones: trail, robot disc, active domain, title (the clock),
        domain label, lean marker, then the pool of obstacle patches (those
        not perceived at the frame's time hidden).
    fps : float
        Playback frames per second.
    ticks : ndarray (F,) int
        Run tick shown in each frame.
    times : ndarray (F,)
        Robot time of each frame (s).
    """

    figure: Figure
    draw_frame: Callable[[int], tuple]
    fps: float
    ticks: np.ndarray
    times: np.ndarray

    @property
    def frames(self) -> int:
        """Number of frames F."""
        return int(self.ticks.size)

    def func_animation(self) -> FuncAnimation:
        """A :class:`~matplotlib.animation.FuncAnimation` of the frames, e.g. for ``to_jshtml`` or a GUI canvas."""
        return FuncAnimation(self.figure, self.draw_frame, frames=self.frames, interval=1000.0 / self.fps,
                             blit=False, repeat=False, cache_frame_data=False)


def frame_ticks(t: np.ndarray, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Tick indices (F,) of the frames: one every ``1 / fps`` s of robot time, at most ``max_frames``, ends included."""
    if not fps > 0.0:
        raise ValueError(f"fps must be > 0, got {fps}")
    if int(max_frames) < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames}")
    t = np.asarray(t, dtype=float)
    duration = float(t[-1] - t[0])
    count = int(min(max(np.floor(duration * fps) + 1, 1), int(max_frames)))
    wanted = np.linspace(t[0], t[-1], count) if count > 1 else t[:1]
    ticks = np.minimum(np.searchsorted(t, wanted - 1e-12, side="left"), t.size - 1)
    return np.unique(ticks)


def animate_run(
    run: RunLike,
    library: Library | None = None,
    occupancy: OccupancyMap | None = None,
    *,
    fps: float = DEFAULT_FPS,
    max_frames: int = MAX_FRAMES,
    footprint_radius_m: float | None = None,
    trail_s: float | None = None,
    figsize: tuple[float, float] = FRAME_SIZE_IN,
    dpi: float = FRAME_DPI,
    params: BallbotParams | None = None,
) -> RunAnimation:
    """Build the animation of a run.

    Each frame shows the map, the whole path faintly, the trail travelled so
    far (the last ``trail_s`` seconds, or all of it), the robot as a disc of
    the footprint radius (blue while a policy runs, grey while balancing,
    vermillion on an approach move) and, on top, the XY shadow of the active
    policy's domain ``D(t)`` (green) at the policy's own time, labelled with
    the policy's name. A clock and the activity are in the title; a legend
    explains the artists; an inset shows the lean (roll, pitch) against the
    balancing lean limit.

    Parameters
    ----------
    run
        A run-like object (:class:`~ballbotnav.plotting.run_data.RunLike`).
    library
        The library the run's node ids index; None: no active domain.
    occupancy
        The map; None: no map.
    fps
        Frames per second of robot time, and of playback.
    max_frames
        Cap on the number of frames (longer runs are subsampled more).
    footprint_radius_m
        Radius of the robot disc and of the margin around obstacles (m);
        None: the model's footprint radius.
    trail_s
        Length of the trail (s); None: from the start.
    figsize, dpi
        Size (in) and resolution of the frames (default 840 × 840 px).
    params
        Model parameters (footprint radius, lean limit); None: the defaults.

    Returns
    -------
    RunAnimation
    """
    with matplotlib.rc_context(RC_STYLE):
        return _build(run, library, occupancy, fps, max_frames, footprint_radius_m, trail_s, figsize, dpi,
                      params or BallbotParams())


def _build(run: RunLike, library: Library | None, occupancy: OccupancyMap | None, fps: float, max_frames: int,
           footprint_radius_m: float | None, trail_s: float | None, figsize: tuple[float, float], dpi: float,
           params: BallbotParams) -> RunAnimation:
    data = RunArrays.of(run)
    ticks = frame_ticks(data.t, fps, max_frames)
    radius = params.footprint_radius_m if footprint_radius_m is None else float(footprint_radius_m)
    figure = new_figure(figsize, dpi=dpi, layout=None)
    ax = figure.add_subplot()
    handles: list = []
    if occupancy is not None:
        draw_map(ax, occupancy, footprint_radius_m, legend_handles=handles)
    xy = data.state[:, :2]
    ax.plot(xy[:, 0], xy[:, 1], "-", color="0.7", linewidth=1.0, zorder=2)
    ax.plot(xy[[-1], 0], xy[[-1], 1], "s", color=GOAL_COLOR, markersize=7, zorder=3)
    (trail,) = ax.plot([], [], "-", color=ACTIVE_COLOR, linewidth=2.2, zorder=4)
    domains = _frame_domains(data, ticks, library)
    domain = Polygon(np.zeros((OUTLINE_POINTS, 2)), closed=True, facecolor=DOMAIN_COLOR, edgecolor=DOMAIN_COLOR,
                     alpha=0.45, linewidth=1.2, zorder=6, visible=False)
    ax.add_patch(domain)
    disc = Circle(tuple(xy[0]), radius, facecolor=ACTIVE_COLOR, edgecolor="k", alpha=0.5, zorder=5)
    ax.add_patch(disc)
    label = ax.text(0.0, 0.0, "", fontsize=LEGEND_SIZE + 1, zorder=9, ha="left", va="bottom",
                    bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.8, "linewidth": 0})
    if occupancy is None:
        margin = radius + 0.2
        ax.set_xlim(xy[:, 0].min() - margin, xy[:, 0].max() + margin)
        ax.set_ylim(xy[:, 1].min() - margin, xy[:, 1].max() + margin)
    label_plane(ax)
    handles += [
        Line2D([], [], color="0.7", label="whole path"),
        Line2D([], [], color=ACTIVE_COLOR, linewidth=2.2, label="path so far"),
        Line2D([], [], marker="s", color=GOAL_COLOR, linestyle="", label="end of the run"),
        Patch(facecolor=ACTIVE_COLOR, alpha=0.5, edgecolor="k", label=f"robot ({radius:g} m): policy active"),
        Patch(facecolor=BALANCING_COLOR, alpha=0.5, edgecolor="k", label="robot: balancing"),
        Patch(facecolor=APPROACH_COLOR, alpha=0.5, edgecolor="k", label="robot: approach move"),
    ]
    if library is not None:
        handles.append(Patch(facecolor=DOMAIN_COLOR, alpha=0.45, label="active domain D(τ)"))
    log = getattr(run, "obstacles", None)
    obstacles = _ObstaclePatches(ax, log)
    if obstacles.slots:
        handles.append(Patch(facecolor=OBSTACLE_COLOR, edgecolor=OBSTACLE_EDGE, alpha=0.6,
                             label="obstacle, as perceived now"))
    figure.legend(handles=handles, loc="lower center", ncols=3, fontsize=LEGEND_SIZE, frameon=False)
    title = ax.set_title("", fontsize=TITLE_SIZE)
    lean = _lean_indicator(ax, params.balancing_lean_limit_deg)
    roll, pitch = np.degrees(data.state[:, 4]), np.degrees(data.state[:, 5])
    approaching = data.approaching()
    # Fixed margins and no layout engine: a layout pass would cost a second draw per frame.
    figure.subplots_adjust(left=0.1, right=0.97, bottom=0.16, top=0.94)
    if trail_s is None:
        first = np.zeros_like(ticks)
    else:
        first = np.searchsorted(data.t, data.t[ticks] - float(trail_s), side="left")

    def draw(frame: int) -> tuple:
        tick = int(ticks[frame])
        trail.set_data(xy[first[frame]: tick + 1, 0], xy[first[frame]: tick + 1, 1])
        disc.set_center((float(xy[tick, 0]), float(xy[tick, 1])))
        node = int(data.policy[tick])
        color = ACTIVE_COLOR if node >= 0 else APPROACH_COLOR if approaching[tick] else BALANCING_COLOR
        disc.set_facecolor(color)
        outline = domains[frame]
        domain.set_visible(bool(np.all(np.isfinite(outline))))
        name = _activity(data, library, node, bool(approaching[tick]))
        if domain.get_visible():
            domain.set_xy(outline)
            top = outline[np.argmax(outline[:, 1])]
            label.set_position((float(top[0]), float(top[1]) + 0.03))
            label.set_text(name)
        label.set_visible(domain.get_visible())
        lean.set_data([pitch[tick]], [roll[tick]])
        title.set_text(f"t = {data.t[tick] - data.t[0]:5.2f} s of {data.duration_s:.1f} s: {name}")
        return (trail, disc, domain, title, label, lean, *obstacles.show(float(data.t[tick])))

    return RunAnimation(figure, draw, float(fps), ticks, data.t[ticks].copy())


class _ObstaclePatches:
    """A fixed pool of disc and box patches (blitting needs a fixed set of artists) showing the perceived obstacles."""

    def __init__(self, ax: Axes, log: ObstacleLog | None) -> None:
        self.log = log if log is not None and len(log) else None
        counts = np.unique(self.log.time_s, return_counts=True)[1] if self.log is not None else np.zeros(1, int)
        self.slots = int(counts.max())
        style = {"facecolor": OBSTACLE_COLOR, "edgecolor": OBSTACLE_EDGE, "alpha": 0.6, "zorder": 5.5,
                 "visible": False}
        self.discs = [ax.add_patch(Circle((0.0, 0.0), 0.1, **style)) for _ in range(self.slots)]
        self.boxes = [ax.add_patch(Rectangle((0.0, 0.0), 0.1, 0.1, **style)) for _ in range(self.slots)]

    def show(self, time_s: float) -> list:
        """Place the pool on the obstacles perceived at ``time_s``; returns every patch of the pool."""
        seen = self.log.at(time_s) if self.log is not None else []
        for index, (disc, box) in enumerate(zip(self.discs, self.boxes, strict=True)):
            obstacle = seen[index] if index < len(seen) else None
            disc.set_visible(obstacle is not None and not obstacle.box)
            box.set_visible(obstacle is not None and obstacle.box)
            if obstacle is None:
                continue
            if obstacle.box:
                hx, hy = obstacle.half_size
                box.set_xy((obstacle.center[0] - hx, obstacle.center[1] - hy))
                box.set_width(2 * hx)
                box.set_height(2 * hy)
            else:
                disc.set_center(obstacle.center)
                disc.set_radius(obstacle.half_size[0])
        return [*self.discs, *self.boxes]


def _activity(data: RunArrays, library: Library | None, node: int, approaching: bool) -> str:
    """What the robot does at a tick, in words (a policy's name, never a node id)."""
    if node >= 0:
        return f"policy {library.names[node]}" if library is not None else "running a policy"
    return "approach move" if approaching else "balancing"


def _lean_indicator(ax: Axes, limit_deg: float) -> Line2D:
    """An inset with the lean limit circle; returns the marker that shows the current (pitch, roll) lean."""
    inset = ax.inset_axes(LEAN_INSET)
    circle = limit_deg * unit_circle()
    inset.fill(circle[:, 0], circle[:, 1], color="white", alpha=0.85, zorder=0)
    inset.plot(np.r_[circle[:, 0], circle[:1, 0]], np.r_[circle[:, 1], circle[:1, 1]], color=OKABE_ITO["vermillion"],
               linewidth=1.0)
    inset.axhline(0.0, color="0.6", linewidth=0.5)
    inset.axvline(0.0, color="0.6", linewidth=0.5)
    reach = 1.15 * limit_deg
    inset.set_xlim(-reach, reach)
    inset.set_ylim(-reach, reach)
    inset.set_aspect("equal")
    inset.set_xticks([])
    inset.set_yticks([])
    inset.patch.set_alpha(0.0)
    for spine in inset.spines.values():
        spine.set_visible(False)
    inset.set_title(f"lean (pitch →, roll ↑), limit {limit_deg:g}°", fontsize=LEGEND_SIZE, pad=2,
                    bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.85, "linewidth": 0})
    (marker,) = inset.plot([0.0], [0.0], "o", color=ACTIVE_COLOR, markersize=6)
    return marker


def _frame_domains(data: RunArrays, ticks: np.ndarray, library: Library | None) -> np.ndarray:
    """(F, points, 2) XY shadow of the active domain in each frame (nan while balancing or without a library)."""
    out = np.full((ticks.size, OUTLINE_POINTS, 2), np.nan)
    if library is None:
        return out
    nodes = data.policy[ticks]
    tau = data.timer()[ticks]
    for node in np.unique(nodes[nodes >= 0]):
        frames = np.flatnonzero(nodes == node)
        out[frames] = policy_shadows(library.instance(int(node)), tau[frames])
    return out


def save_animation(animation: RunAnimation, path: str | os.PathLike[str], *, dpi: float | None = None) -> Path:
    """Write an animation as GIF (Pillow) or MP4 (ffmpeg, if installed), chosen by the suffix, atomically.

    Parameters
    ----------
    animation
        From :func:`animate_run`.
    path
        Target file ending in .gif or .mp4. Its folder must exist.
    dpi
        Resolution of the frames; None: the figure's.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ConfigError
        If the suffix is neither .gif nor .mp4, or .mp4 is asked for and
        ``ffmpeg`` is not on the PATH.
    ArtifactError
        If the folder does not exist or the path is a folder.
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        shown = f"'{target.suffix}'" if target.suffix else "no suffix"
        raise ConfigError(f"{target}: unknown animation format {shown} (use {', '.join(ANIMATION_FORMATS)})")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ConfigError(f"{target}: writing MP4 needs ffmpeg on the PATH; use a .gif file name instead")
    target = check_target(target)
    resolution = animation.figure.dpi if dpi is None else float(dpi)
    if suffix == ".gif":
        return write_atomically(target, lambda temporary: _write_gif(animation, temporary, resolution))
    writer = FFMpegWriter(fps=animation.fps)

    def write(temporary: Path) -> None:
        # The writer's own loop: one draw per frame (FuncAnimation.save draws each frame twice).
        with writer.saving(animation.figure, str(temporary), resolution):
            for frame in range(animation.frames):
                animation.draw_frame(frame)
                writer.grab_frame()

    return write_atomically(target, write)


def _write_gif(animation: RunAnimation, path: Path, dpi: float) -> None:
    """Write the frames as an animated GIF, blitting: the static figure is drawn once, each frame only its artists.

    A full redraw of an 840 px map frame costs about ten times the blit; the
    frames are the same.
    """
    figure = animation.figure
    saved_dpi = figure.dpi
    figure.set_dpi(dpi)
    try:
        moving = [artist for artist in animation.draw_frame(0)]
        for artist in moving:
            artist.set_animated(True)
        canvas = figure.canvas
        canvas.draw()
        background = canvas.copy_from_bbox(figure.bbox)
        frames = []
        for frame in range(animation.frames):
            animation.draw_frame(frame)
            canvas.restore_region(background)
            for artist in moving:
                figure.draw_artist(artist)
            frames.append(Image.fromarray(np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[..., :3])))
        # One palette for all frames, from a sample of them: quantizing to a given palette is fast.
        sample = np.linspace(0, len(frames) - 1, min(PALETTE_SAMPLES, len(frames))).astype(int)
        strip = Image.fromarray(np.concatenate([np.asarray(frames[i]) for i in sample], axis=0))
        palette = strip.quantize(GIF_COLORS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        images = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in frames]
        for artist in moving:
            artist.set_animated(False)
        images[0].save(path, format="GIF", save_all=True, append_images=images[1:], loop=0,
                       duration=round(1000.0 / animation.fps), disposal=1)
    finally:
        figure.set_dpi(saved_dpi)
