"""A run's derived columns: the body quaternion, the node timers, the activations and the events per tick."""

from __future__ import annotations

import types

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ballbotnav.export.series import lean_quaternion, run_series

ANGLE_TOL = 1e-12
LEANS = [(0.0, 0.0), (0.1, 0.0), (0.0, 0.1), (-0.07, 0.05), (0.3, -0.2)]


@pytest.mark.parametrize(("roll", "pitch"), LEANS)
def test_lean_quaternion_is_the_body_rotation(roll: float, pitch: float) -> None:
    q = lean_quaternion([roll], [pitch])[0]
    expected = Rotation.from_euler("y", pitch) * Rotation.from_euler("x", -roll)
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), expected.as_matrix(), atol=ANGLE_TOL)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=ANGLE_TOL)


def test_positive_pitch_leans_towards_x_and_positive_roll_towards_y() -> None:
    axis_pitch = Rotation.from_quat(lean_quaternion([0.0], [0.2])[0]).apply([0.0, 0.0, 1.0])
    axis_roll = Rotation.from_quat(lean_quaternion([0.2], [0.0])[0]).apply([0.0, 0.0, 1.0])
    assert axis_pitch[0] > 0 and abs(axis_pitch[1]) < ANGLE_TOL
    assert axis_roll[1] > 0 and abs(axis_roll[0]) < ANGLE_TOL


def _run(policy: list[int], events: list[tuple[float, str, int]]) -> types.SimpleNamespace:
    count = len(policy)
    t = 0.1 * np.arange(count)
    table = types.SimpleNamespace(
        time_s=np.array([e[0] for e in events]), kind=[e[1] for e in events], node=np.array([e[2] for e in events]),
        reason=["why"] * len(events),
    )
    return types.SimpleNamespace(t=t, state=np.zeros((count, 8)), lean_ref=np.zeros((count, 2)),
                                 policy=np.array(policy), events=table)


def test_timers_restart_at_changes_and_at_switches_into_the_same_node() -> None:
    run = _run([4, 4, 4, 4, -1, 7, 7], [(0.0, "start", 4), (0.2, "switch", 4), (0.4, "balancing", -1),
                                         (0.5, "resume", 7)])
    series = run_series(run)
    np.testing.assert_allclose(series.timer[:4], [0.0, 0.1, 0.0, 0.1], atol=ANGLE_TOL)
    assert np.isnan(series.timer[4])
    np.testing.assert_allclose(series.timer[5:], [0.0, 0.1], atol=ANGLE_TOL)
    assert series.activations() == [(0, 4), (2, 4), (4, -1), (5, 7)]
    assert series.events_by_tick() == [[0], [], [1], [], [2], [3], []]
    assert not series.has_reference and set(series.node_names) == {""}


def test_arrays_that_disagree_are_refused() -> None:
    run = _run([1, 1], [])
    run.state = np.zeros((3, 8))
    with pytest.raises(ValueError, match="disagree"):
        run_series(run)


@pytest.mark.parametrize("field", ["t", "event"])
def test_times_that_are_not_finite_are_refused(field: str) -> None:
    run = _run([1, 1, 1], [(0.0, "start", 1)])
    if field == "t":
        run.t = np.array([0.0, np.nan, 0.2])
    else:
        run.events.time_s = np.array([np.inf])
    with pytest.raises(ValueError, match="finite"):
        run_series(run)


def test_a_state_that_stopped_being_finite_is_kept() -> None:
    run = _run([1, 1], [])
    run.state[-1, 4] = np.nan
    assert np.isnan(run_series(run).state[-1, 4])


def test_obstacle_markers_clear_once_the_last_obstacle_is_gone() -> None:
    from ballbotnav.export.topics import OBSTACLES, run_records, time_ns
    from ballbotnav.maps.obstacles import Obstacle, ObstacleLog

    run = _run([-1] * 10, [])
    seen = Obstacle.disc((1.0, 1.0), 0.2)
    run.obstacles = ObstacleLog.collect([(float(t), (seen,)) for t in run.t[3:6]])
    records = [r for r in run_records(run_series(run), ball_radius_m=0.1) if r.topic == OBSTACLES]
    assert [r.log_time_ns for r in records] == [time_ns(t) for t in run.t[3:7]]
    assert [len(r.message["markers"]) for r in records] == [2, 2, 2, 1]  # DELETEALL + outline; then DELETEALL alone
