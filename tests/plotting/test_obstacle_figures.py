"""Dynamic obstacles in the run figure, the animation and the run log they are read from."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from matplotlib.colors import to_rgba
from matplotlib.patches import Circle, Rectangle

from ballbotnav.artifacts import open_artifact, structure_problems
from ballbotnav.artifacts.run_io import RunLogWriter, read_run
from ballbotnav.maps.obstacles import Obstacle, ObstacleLog
from ballbotnav.plotting import animate_run, plot_run
from ballbotnav.plotting.style import OBSTACLE_COLOR
from ballbotnav.runtime.execution import EventTable
from ballbotnav.runtime.supervisor import Event

CENTRE_TOL_M = 1e-9


def _walker_and_crate(t: np.ndarray) -> ObstacleLog:
    """A person crossing at 1 m/s over the first half of the run, and a crate standing from a third of it on."""
    ticks = []
    for time_s in t[::10]:
        seen = []
        if time_s < t[t.size // 2]:
            seen.append(Obstacle.disc((1.0 + (time_s - t[0]), 1.0), 0.25, appear_s=float(time_s), velocity=(1.0, 0.0)))
        if time_s >= t[t.size // 3]:
            seen.append(Obstacle(center=(2.5, 2.5), half_size=(0.2, 0.1), box=True, appear_s=float(time_s)))
        ticks.append((float(time_s), tuple(seen)))
    return ObstacleLog.collect(ticks)


def _obstacle_patches(ax) -> list:
    return [p for p in ax.patches if isinstance(p, (Circle, Rectangle)) and p.get_facecolor()[:3] == to_rgba(
        OBSTACLE_COLOR)[:3]]


def test_the_run_log_keeps_what_the_robot_perceived(tmp_path: Path, run_result) -> None:
    log = _walker_and_crate(run_result.t)
    writer = RunLogWriter(tmp_path / "run.h5", driver="sim", config_yaml="{}\n", flush_every=13)
    for k, t in enumerate(run_result.t):
        writer.tick(t, run_result.state[k], run_result.lean_ref[k], int(run_result.policy[k]), log.at(t) if np.any(
            log.time_s == t) else ())
    writer.finish("reached_goal", arrival_s=float(run_result.t[-1] - run_result.t[0]))
    with open_artifact(tmp_path / "run.h5", "run") as artifact:
        back = read_run(artifact).obstacles
        assert structure_problems(artifact) == []
    assert len(back) == len(log)
    for name in ("time_s", "center", "half_size", "box", "velocity"):
        np.testing.assert_allclose(getattr(back, name), getattr(log, name), atol=CENTRE_TOL_M)


def test_the_run_figure_outlines_the_obstacles_and_the_route_planned_before(
    run_result, library, lab, tree
) -> None:
    blocked_at = float(run_result.t[run_result.t.size // 3])
    node = int(run_result.policy[run_result.t.size // 3])
    events = [*(Event(t, k, n, "") for t, k, n in zip(run_result.events.time_s, run_result.events.kind,
                                                        run_result.events.node, strict=True)),
              Event(blocked_at, "blocked", node, "blocked by an obstacle")]
    events.sort(key=lambda e: e.time_s)
    run = dataclasses.replace(run_result, obstacles=_walker_and_crate(run_result.t),
                              events=EventTable.from_events(events))
    figure = plot_run(run, library, lab, tree=tree)
    ax = figure.axes[0]
    patches = _obstacle_patches(ax)
    crates = [p for p in patches if isinstance(p, Rectangle)]
    assert len(crates) == 1, "a standing obstacle is outlined once"
    assert 2 <= len([p for p in patches if isinstance(p, Circle)]) <= 4, "the walker at a few times"
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert any(label.startswith("obstacle as perceived") for label in labels)
    assert "route planned before the obstacle" in labels
    assert any(label.startswith("active policy blocked by an obstacle") for label in labels)
    annotations = [child.get_text() for child in ax.texts]
    assert any("–" in text for text in annotations), "the crate is labelled with the time it stood there"


def test_a_run_without_obstacles_draws_none(run_result, library, lab) -> None:
    figure = plot_run(run_result, library, lab)
    assert _obstacle_patches(figure.axes[0]) == []


def test_the_animation_shows_the_obstacles_perceived_at_each_frame(run_result, library, lab) -> None:
    run = dataclasses.replace(run_result, obstacles=_walker_and_crate(run_result.t))
    animation = animate_run(run, library, lab, max_frames=12)
    ax = animation.figure.axes[0]
    for frame in range(animation.frames):
        animation.draw_frame(frame)
        visible = [p for p in _obstacle_patches(ax) if p.get_visible()]
        expected = run.obstacles.at(float(animation.times[frame]))
        assert len(visible) == len(expected)
        for obstacle in expected:
            if not obstacle.box:
                assert any(isinstance(p, Circle) and np.allclose(p.center, obstacle.center) for p in visible)
    assert any(run.obstacles.at(float(t)) for t in animation.times), "some frame shows an obstacle"
    labels = [text.get_text() for text in animation.figure.legends[0].get_texts()]
    assert "obstacle, as perceived now" in labels
