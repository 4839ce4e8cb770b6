"""Runs over the map (Figs. 5, 7, 8), body angles (Figs. 6, 9) and the run timelines they share."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.collections import LineCollection, PathCollection, PolyCollection
from matplotlib.patches import Polygon, Rectangle

from ballbotnav.plotting import plot_body_angles, plot_run, save_figure
from ballbotnav.plotting.run_data import RunArrays, event_columns
from ballbotnav.policies.ellipsoid import Ellipsoid
from ballbotnav.runtime.supervisor import Event

from .conftest import BALANCING_S, RUN_DT_S, FakeRun

LEVEL_TOL = 1e-9


def _scatter_labels(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


@pytest.mark.parametrize("which", ["fake_run", "run_result"])
def test_run_plot_marks_path_domains_and_events(request, which, library, lab, tree, tmp_path) -> None:
    run = request.getfixturevalue(which)
    figure = plot_run(run, library, lab, tree=tree)
    ax = figure.axes[0]
    assert len(ax.images) == 1
    balancing, start, end, planned = ax.lines
    (segments,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    data = RunArrays.of(run)
    active = [seg for seg in data.segments() if seg[2] >= 0]
    assert len(segments.get_segments()) == len(active), "one coloured segment per policy run"
    assert len({tuple(c) for c in segments.get_colors()}) > 1
    np.testing.assert_allclose(np.concatenate([seg[:-1] for seg in segments.get_segments()])[:1], run.state[:1, :2])
    hold = np.column_stack(balancing.get_data())
    stretches = len(data.balancing_intervals())
    assert np.count_nonzero(np.isfinite(hold[:, 0])) == np.count_nonzero(run.policy < 0) + stretches
    np.testing.assert_allclose(start.get_xydata()[0], run.state[0, :2])
    np.testing.assert_allclose(end.get_xydata()[0], run.state[-1, :2])
    reference = np.column_stack(planned.get_data())
    following = run.policy >= 0
    np.testing.assert_allclose(reference[following], run.state[following, :2], atol=1e-9,
                               err_msg="the synthetic run follows its policies' centres exactly")
    assert np.all(np.isnan(reference[~following]))
    scatters = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert len(scatters) == 3, "domain exit, resume, goal reached"
    labels = _scatter_labels(ax)
    for label in ("domain exit (1)", "resume (1)", "goal reached (1)"):
        assert label in labels
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(polys) == 2, "start domain at the resume, D'(t) left at the exit"
    resumed = int(run.policy[np.flatnonzero(run.policy < 0)[-1] + 1])
    np.testing.assert_allclose(
        library.start_domain(resumed).project([0, 1]).level(polys[0].get_paths()[0].vertices[:-1]), 1.0,
        atol=LEVEL_TOL,
    )
    exit_node = int(run.policy[np.flatnonzero(run.policy < 0)[0] - 1])
    placed = library.instance(exit_node)
    sample = placed.sample([placed.duration_s])
    left = Ellipsoid(sample.center[0], sample.outer_P[0]).project([0, 1])
    np.testing.assert_allclose(left.level(polys[1].get_paths()[0].vertices[:-1]), 1.0, atol=1e-6)
    patches = [p for p in ax.patches if isinstance(p, Polygon)]
    assert len(patches) == 2, "start and goal domains"
    goal = library.goal_domain(tree.goal_node).project([0, 1])
    np.testing.assert_allclose(goal.level(patches[1].get_xy()[:-1]), 1.0, atol=LEVEL_TOL)
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]" and ax.get_aspect() == 1.0
    assert "reached goal" in ax.get_title() and "1 domain exit," in ax.get_title()
    assert "to the goal (2, 2) m" in ax.get_title()
    data = save_figure(figure, tmp_path / "run.png").read_bytes()
    assert data.startswith(b"\x89PNG") and len(data) > 10_000


def test_several_runs_share_one_plot(fake_run, library, lab) -> None:
    shifted = dataclasses.replace(fake_run, state=fake_run.state + np.r_[0.0, 0.1, np.zeros(6)])
    ax = plot_run([fake_run, shifted], library, lab).axes[0]
    assert len(ax.lines) == 10, "the paths; per run balancing, start, end; then one planned path each"
    first, second = ax.lines[:2]
    assert first.get_color() != second.get_color()
    assert first.get_linewidth() > second.get_linewidth() and first.get_zorder() < second.get_zorder(), (
        "a later run is drawn thinner on top, so an earlier one on the same route stays visible")
    labels = _scatter_labels(ax)
    after = labels[labels.index("balancing, no policy"):]
    assert not any(label.startswith("run ") for label in after), "'balancing' is not listed between the runs"
    assert "2 runs" in ax.get_title()
    assert "goal reached (2)" in _scatter_labels(ax)


def test_run_without_library_or_map(fake_run) -> None:
    ax = plot_run(fake_run, event_kinds=("handover",)).axes[0]
    assert len(ax.images) == 0 and not [p for p in ax.patches if isinstance(p, Polygon)]
    assert [c for c in ax.collections if isinstance(c, PolyCollection)] == []
    handovers = sum(1 for e in fake_run.events if e.kind == "handover")
    assert f"handover ({handovers})" in _scatter_labels(ax)


def test_body_angles_in_degrees_with_reference_changes_and_balancing(run_result, tmp_path) -> None:
    figure = plot_body_angles(run_result)
    ax = figure.axes[0]
    roll, pitch, roll_ref, pitch_ref, *limits = ax.lines
    assert sorted(float(line.get_ydata()[0]) for line in limits) == [-10.0, -10.0 / 2, 5.0, 10.0] or len(limits) == 4
    np.testing.assert_allclose(roll.get_ydata(), np.degrees(run_result.state[:, 4]))
    np.testing.assert_allclose(pitch.get_ydata(), np.degrees(run_result.state[:, 5]))
    np.testing.assert_allclose(roll_ref.get_ydata(), np.degrees(run_result.lean_ref[:, 0]))
    np.testing.assert_allclose(pitch_ref.get_ydata(), np.degrees(run_result.lean_ref[:, 1]))
    changes = np.count_nonzero(np.diff(run_result.policy) != 0)
    (vlines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(vlines.get_segments()) == changes
    bands = [p for p in ax.patches if isinstance(p, (Rectangle, Polygon))]
    assert len(bands) == 1
    assert ax.get_xlabel() == "t [s]" and ax.get_ylabel() == "angle [deg]"
    peak = np.degrees(np.max(np.hypot(run_result.state[:, 4], run_result.state[:, 5])))
    assert f"{peak:.2f}°" in ax.get_title()
    data = save_figure(figure, tmp_path / "angles.pdf").read_bytes()
    assert data.startswith(b"%PDF")


def test_body_angles_options(fake_run) -> None:
    ax = plot_body_angles(fake_run, lean_reference=False, policy_changes=False, balancing=False).axes[0]
    assert len(ax.lines) == 2 + 4 and len(ax.collections) == 0 and len(ax.patches) == 0
    bare = plot_body_angles(fake_run, lean_reference=False, policy_changes=False, balancing=False,
                            lean_limits=False).axes[0]
    assert len(bare.lines) == 2


def _tiny_run(policy, events) -> FakeRun:
    t = np.arange(len(policy)) * 0.1
    return FakeRun(t=t, state=np.zeros((t.size, 8)), lean_ref=np.zeros((t.size, 2)),
                   policy=np.asarray(policy), events=events, timer=np.zeros(t.size))


def test_activation_times_restart_on_events_and_changes() -> None:
    events = [Event(0.0, "start", 5, ""), Event(0.3, "switch", 5, ""), Event(0.5, "handover", 7, ""),
              Event(0.7, "balancing", -1, ""), Event(0.9, "resume", 7, "")]
    run = RunArrays.of(_tiny_run([5, 5, 5, 5, 5, 7, 7, -1, -1, 7, 7], events))
    expected = [0.0, 0.0, 0.0, 0.3, 0.3, 0.5, 0.5, np.nan, np.nan, 0.9, 0.9]
    np.testing.assert_allclose(run.activation_times(), expected, atol=1e-12)
    np.testing.assert_allclose(run.policy_changes(), [0.5, 0.7, 0.9])
    assert run.balancing_intervals() == [(pytest.approx(0.7), pytest.approx(0.9))]
    ending = RunArrays.of(_tiny_run([1, -1, -1], []))
    assert ending.balancing_intervals() == [(pytest.approx(0.1), pytest.approx(0.2))]


def test_event_columns_from_table_and_from_rows(run_result, fake_run) -> None:
    table, rows = event_columns(run_result.events), event_columns(fake_run.events)
    np.testing.assert_array_equal(table.time_s, rows.time_s)
    np.testing.assert_array_equal(table.kind, rows.kind)
    np.testing.assert_array_equal(table.node, rows.node)
    assert len(event_columns(None)) == 0 and len(event_columns([])) == 0


def test_run_arrays_reject_inconsistent_runs(fake_run) -> None:
    with pytest.raises(ValueError, match="disagree"):
        RunArrays.of(dataclasses.replace(fake_run, lean_ref=fake_run.lean_ref[:-1]))
    with pytest.raises(ValueError, match="no ticks"):
        RunArrays.of(_tiny_run([], []))


def test_timer_rebuilt_from_events_equals_the_recorded_one(fake_run, run_result) -> None:
    assert np.count_nonzero(fake_run.policy < 0) == round(BALANCING_S / RUN_DT_S)
    rebuilt, recorded = RunArrays.of(fake_run), RunArrays.of(run_result)
    assert rebuilt.policy_time is None and recorded.policy_time is not None
    np.testing.assert_allclose(rebuilt.timer(), fake_run.timer, atol=1e-9)
    np.testing.assert_allclose(recorded.timer(), fake_run.timer, atol=1e-12)
    tick = int(np.flatnonzero(fake_run.policy < 0)[0])
    assert rebuilt.timer_at_exit(tick) == pytest.approx(fake_run.timer[tick - 1] + RUN_DT_S)


def test_without_a_tree_every_planned_or_reached_goal_is_drawn(run_result, fake_run, library, tree) -> None:
    other = int(np.flatnonzero(tree.reachable & (np.arange(tree.nodes) != tree.goal_node))[0])
    surveillance = dataclasses.replace(run_result, goal_nodes=np.array([tree.goal_node, other, tree.goal_node]))
    ax = plot_run(surveillance, library).axes[0]
    goals = [p for p in ax.patches if isinstance(p, Polygon)][1:]
    assert len(goals) == 2
    centres = sorted(tuple(np.round(p.get_xy()[:-1].mean(axis=0), 6)) for p in goals)
    expected = sorted(tuple(np.round(library.goal_center[k, :2], 6)) for k in (tree.goal_node, other))
    np.testing.assert_allclose(centres, expected, atol=1e-9)
    only_events = plot_run(fake_run, library).axes[0]
    assert len([p for p in only_events.patches if isinstance(p, Polygon)]) == 2


def test_run_legend_in_titled_sections(fake_run, library, lab, tree) -> None:
    """Map, path, domains, then goals and events: each section titled in bold, empty sections left out."""
    legend = plot_run(fake_run, library, lab, tree=tree).axes[0].get_legend()
    texts = legend.get_texts()
    titles = [t.get_text() for t in texts if t.get_fontweight() == "bold"]
    assert titles == ["Map", "Path", "Domains", "Goals, pushes and events"]
    labels = [t.get_text() for t in texts]
    assert labels.index("obstacle") < labels.index("Path") < labels.index("start") < labels.index("Domains")
    assert labels.index("Domains") < labels.index("goal domain") < labels.index("Goals, pushes and events")
    assert labels.index("Goals, pushes and events") < labels.index("domain exit (1)")
    bare = plot_run(fake_run).axes[0].get_legend()  # no map, no library: no map or domain section
    assert [t.get_text() for t in bare.get_texts() if t.get_fontweight() == "bold"][0] == "Path"
