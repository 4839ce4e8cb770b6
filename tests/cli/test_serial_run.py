"""The serial path end to end: ``run --driver serial`` against the robot emulator on a pseudo-terminal."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.run_io import PARTIAL_SUFFIX, RUNNING
from ballbotnav.drivers.serial.messages import Mode
from ballbotnav.drivers.serial.protocol import ROBOT_WATCHDOG_TIMEOUT_S
from ballbotnav.drivers.settings import PlantConfig
from ballbotnav.emulator.firmware import RobotEmulator
from ballbotnav.emulator.settings import EmulatorConfig
from ballbotnav.maps.obstacles import Obstacle

pytestmark = pytest.mark.realtime  # real pseudo-terminals against the wall clock

START = (3.0, 2.0)
GOAL = (2.0, 2.0)
GOAL_TOL_M = 0.1
LEAN_LIMIT_DEG = 5.0
SCHEDULING_SLACK_S = 0.5
"""Extra wall time allowed on a loaded machine before the emulator must show its fallback."""
HOST_START_TIMEOUT_S = 60.0
KILL_PROGRESS_M = 0.1
"""The host is killed once the robot has moved this far from its start (m): mid-run, its log flushed."""


@pytest.fixture(scope="module")
def tree(small_library) -> Path:
    from ballbotnav.cli.app import main

    _, graph = small_library
    output = graph.parent / "tree_serial.h5"
    with pytest.raises(SystemExit) as exit_info:
        main(["plan", str(graph), "--goal", ",".join(map(str, GOAL)), "-o", str(output)])
    assert exit_info.value.code in (0, None)
    return output


@pytest.fixture
def emulator() -> Iterator[RobotEmulator]:
    initial = (*START, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    config = EmulatorConfig(plant=dataclasses.replace(PlantConfig(), initial_state=initial))
    robot = RobotEmulator(config=config)
    robot.start()
    try:
        yield robot
    finally:
        robot.stop()


@pytest.mark.slow
def test_point_point_over_the_serial_link(run_cli, tree: Path, emulator: RobotEmulator, tmp_path: Path) -> None:
    output = tmp_path / "run.h5"
    result = run_cli("run", tree, "--driver", "serial", "--port", emulator.device_path, "-o", output, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["outcome"] == "reached_goal", summary["message"]
    assert summary["peak_lean_deg"] <= LEAN_LIMIT_DEG
    assert np.hypot(*(np.array(summary["final_state"][:2]) - GOAL)) < GOAL_TOL_M
    with open_artifact(output, "run") as artifact:
        assert artifact.attr("/", "driver") == "serial"


@pytest.mark.slow
def test_killed_host_leaves_the_robot_balancing_and_the_log_readable(
    tree: Path, emulator: RobotEmulator, tmp_path: Path
) -> None:
    output = tmp_path / "run.h5"
    partial = tmp_path / ("run.h5" + PARTIAL_SUFFIX)
    host_log = tmp_path / "host.log"
    with host_log.open("w") as log:
        host = subprocess.Popen(
            [sys.executable, "-m", "ballbotnav", "run", str(tree), "--driver", "serial",
             "--port", str(emulator.device_path), "-o", str(output)],
            stdout=log, stderr=subprocess.STDOUT,
        )
    try:
        deadline = time.monotonic() + HOST_START_TIMEOUT_S
        while emulator.status().mode != Mode.NAVIGATE:
            assert time.monotonic() < deadline and host.poll() is None, "the host never started navigating"
            time.sleep(0.05)
        # mid-run: once the robot is on its way, not after a fixed time (a loaded machine can spend that before
        # this loop sees the mode change, and the host then finished the short run before the kill)
        while abs(float(emulator.status().true_state[0]) - START[0]) < KILL_PROGRESS_M:
            assert time.monotonic() < deadline and host.poll() is None, "the robot never moved"
            time.sleep(0.01)
        # a host that is done already ended it itself (its summary says why)
        assert host.poll() is None, f"host ended early: {host_log.read_text()!r}, {emulator.history().watchdog_trips}"
        host.send_signal(signal.SIGKILL)
        host.wait(timeout=HOST_START_TIMEOUT_S)
        killed_at = time.monotonic()
        while emulator.status().mode != Mode.BALANCE:
            assert time.monotonic() - killed_at < ROBOT_WATCHDOG_TIMEOUT_S + SCHEDULING_SLACK_S
            time.sleep(0.01)
    finally:
        if host.poll() is None:
            host.kill()
    assert not output.exists() and partial.exists()
    with open_artifact(partial, "run") as artifact:
        assert artifact.attr("/", "outcome") == RUNNING
        assert artifact.read("t").size > 0


@pytest.mark.slow
def test_port_vanishing_mid_run_exits_2_and_keeps_the_log(run_cli, tree: Path, tmp_path: Path) -> None:
    from ballbotnav.emulator.settings import LinkFaults

    initial = (*START, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    config = EmulatorConfig(
        plant=dataclasses.replace(PlantConfig(), initial_state=initial),
        faults=LinkFaults(vanish_after_s=1.5, bit_flip_probability=1e-4, drop_probability=0.01),
    )
    robot = RobotEmulator(config=config)
    robot.start()
    try:
        output = tmp_path / "run.h5"
        result = run_cli("run", tree, "--driver", "serial", "--port", robot.device_path, "-o", output)
    finally:
        robot.stop()
    assert result.code == 2, (result.stdout, result.stderr)
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    partial = tmp_path / ("run.h5" + PARTIAL_SUFFIX)
    assert not output.exists() and partial.exists()
    with open_artifact(partial, "run") as artifact:
        assert artifact.attr("/", "outcome") == RUNNING and artifact.read("t").size > 0


OBSTACLE_ON_ROUTE = Obstacle.disc((2.45, 2.0), 0.1, appear_s=0.25, disappear_s=4.0)
"""Dropped between the start and the goal just after the start, taken away later (robot clock).

At 0.25 s the robot has hardly moved, and it stops 0.16 m short of the disc's footprint; dropped at 0.5 s it
stopped 0.03 m short on a quiet machine and touched it by 0.013 m once, in the full suite on two busy cores,
where the host's ticks come late and the robot goes on leaning meanwhile. The test is of the link, not of
braking distances (the obstacle bench draws drops beyond the stopping distance)."""


@pytest.mark.slow
def test_an_obstacle_reported_over_the_link_is_waited_for_and_never_touched(
    run_cli, tree: Path, tmp_path: Path
) -> None:
    from ballbotnav.maps.obstacles import clearance
    from ballbotnav.model.params import BallbotParams

    initial = (*START, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    config = EmulatorConfig(plant=dataclasses.replace(PlantConfig(), initial_state=initial))
    robot = RobotEmulator(config=config, obstacles=[OBSTACLE_ON_ROUTE])
    robot.start()
    try:
        output = tmp_path / "run.h5"
        result = run_cli("run", tree, "--driver", "serial", "--port", robot.device_path, "-o", output, "--json")
    finally:
        robot.stop()
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["outcome"] == "reached_goal", summary["message"]
    assert summary["events"].get("obstacle", 0) >= 2 and summary["events"].get("repair", 0) >= 2  # seen, gone
    with open_artifact(output, "run") as artifact:
        t, state = artifact.read("t"), artifact.read("state")
        kinds = [kind.decode() for kind in artifact.read("events")["kind"]]
    assert "blocked" in kinds  # the active policy was blocked: the robot balanced until the route was clear
    gap = clearance([OBSTACLE_ON_ROUTE], t, state[:, :2]) - BallbotParams().footprint_radius_m
    assert gap.min() > 0.0, f"the footprint touched the obstacle (clearance {gap.min():.3f} m)"
    assert robot.status().obstacle_reports_sent > 0
