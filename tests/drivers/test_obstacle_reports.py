"""Obstacles over the serial link: the emulator perceives and reports them, the serial driver hands them on."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.serial.driver import SerialDriver
from ballbotnav.drivers.serial.messages import ObstacleReport, ObstacleShape
from ballbotnav.drivers.settings import PlantConfig, SerialDriverConfig
from ballbotnav.drivers.sim import SimulatedRobot
from ballbotnav.emulator.firmware import RobotEmulator, RobotFirmware
from ballbotnav.emulator.settings import EmulatorConfig
from ballbotnav.maps.obstacles import Obstacle, perceive
from ballbotnav.model.params import BallbotParams

FLOAT32_TOL = 1e-6
"""Positions and sizes travel as float32: about 1e-7 relative at a few metres."""
WAIT_S = 10.0
"""Longest a test waits for the emulator (wall clock; generous for a loaded machine)."""


def _firmware(x: float = 0.0) -> RobotFirmware:
    plant = dataclasses.replace(PlantConfig(), initial_state=(x, 0.0, 0, 0, 0, 0, 0, 0))
    params = BallbotParams()
    robot = SimulatedRobot(params, BalancingConfig(), plant, step_s=params.inner_period_s)
    return RobotFirmware(robot)


def _advance(firmware: RobotFirmware, seconds: float) -> None:
    robot = firmware.robot
    for _ in range(round(seconds / robot.step_s)):
        robot.advance()


def test_perceive_reports_the_obstacle_as_seen_now() -> None:
    walker = Obstacle.disc((1.0, 0.0), 0.2, appear_s=1.0, disappear_s=5.0, velocity=(0.0, 1.0))
    assert perceive([walker], 0.5, np.zeros(2)) == []
    ((index, seen),) = perceive([walker], 3.0, np.zeros(2))
    assert index == 0 and seen.center == (1.0, 2.0) and seen.appear_s == 3.0 and math.isinf(seen.disappear_s)
    assert seen.velocity == walker.velocity and seen.half_size == walker.half_size
    assert perceive([walker], 3.0, np.zeros(2), range_m=1.0) == []  # 2.24 m away, less its radius: beyond 1 m
    assert len(perceive([walker], 1.5, np.zeros(2), range_m=1.0)) == 1
    assert perceive([walker], 5.0, np.zeros(2)) == []


def test_firmware_reports_tracks_and_then_their_loss() -> None:
    firmware = _firmware()
    script = [
        Obstacle.disc((1.0, 0.0), 0.2, appear_s=0.02, disappear_s=0.1),
        Obstacle(center=(-2.0, 1.0), half_size=(0.5, 0.25), box=True, velocity=(0.5, 0.0)),
    ]
    first = firmware.report_obstacles(script, None)
    assert [(r.obstacle_id, r.shape, r.gone) for r in first] == [(1, ObstacleShape.BOX, False)]
    assert first[0].half_size == (0.5, 0.25) and first[0].velocity == (0.5, 0.0)
    _advance(firmware, 0.04)
    both = firmware.report_obstacles(script, None)
    assert [(r.obstacle_id, r.shape, r.gone) for r in both] == [(0, ObstacleShape.DISC, False), (1, ObstacleShape.BOX, False)]
    box = both[1]
    assert box.center[0] == pytest.approx(-2.0 + 0.5 * box.robot_time, abs=FLOAT32_TOL)
    _advance(firmware, 0.1)
    lost = firmware.report_obstacles(script, None)
    assert [(r.obstacle_id, r.gone) for r in lost] == [(1, False), (0, True)]
    assert lost[1].center == both[0].center  # a gone report repeats the track's last observation
    assert [(r.obstacle_id, r.gone) for r in firmware.report_obstacles(script, None)] == [(1, False)]
    outbox = [m for m in firmware.take_outbox() if isinstance(m, ObstacleReport)]
    assert len(outbox) == firmware.obstacle_reports_sent == 6


def test_firmware_reports_only_within_its_detection_range() -> None:
    firmware = _firmware(x=0.0)
    far = Obstacle.disc((3.0, 0.0), 0.25)
    assert firmware.report_obstacles([far], 2.0) == []
    assert [r.obstacle_id for r in firmware.report_obstacles([far], 2.8)] == [0]
    assert [(r.obstacle_id, r.gone) for r in firmware.report_obstacles([far], 2.0)] == [(0, True)]


@pytest.mark.slow
@pytest.mark.realtime
def test_serial_driver_sees_what_the_emulator_reports() -> None:
    walker = Obstacle.disc((1.0, 0.5), 0.3, appear_s=0.3, disappear_s=1.5, velocity=(0.0, -0.5))
    emulator = RobotEmulator(config=EmulatorConfig(), obstacles=[walker])
    emulator.start()
    try:
        with SerialDriver(emulator.device_path, SerialDriverConfig()) as driver:
            deadline = time.monotonic() + WAIT_S
            state = driver.read_state()
            while not state.obstacles:
                assert time.monotonic() < deadline, "no obstacle reached the host"
                state = driver.wait_next_tick()
            (seen,) = state.obstacles
            assert not seen.box and seen.half_size == pytest.approx((0.3, 0.3), abs=FLOAT32_TOL)
            assert seen.velocity == pytest.approx((0.0, -0.5), abs=FLOAT32_TOL)
            assert seen.appear_s >= walker.appear_s - 1e-9  # observed once there, stamped with the robot clock
            assert seen.center_at(state.time_s) == pytest.approx(walker.center_at(state.time_s), abs=0.03)
            while state.time_s < 1.7:  # gone 0.2 s after the obstacle vanished (the next perception tick)
                assert time.monotonic() < deadline, "the robot clock did not advance"
                state = driver.wait_next_tick()
            assert state.obstacles == ()
            assert driver.link_stats().obstacle_reports >= 2
    finally:
        emulator.stop()
    assert emulator.status().obstacle_reports_sent >= 2


@pytest.mark.realtime
def test_a_silent_track_is_forgotten_after_the_timeout() -> None:
    emulator = RobotEmulator(config=EmulatorConfig())
    emulator.start()
    try:
        config = SerialDriverConfig(obstacle_timeout_s=0.2)
        with SerialDriver(emulator.device_path, config) as driver:
            report = driver.read_state()
            stale = ObstacleReport(report.time_s, 7, ObstacleShape.DISC, False, (1.0, 1.0), (0.2, 0.2))
            with driver._cond:  # as if the I/O thread had decoded it: the timeout is the driver's rule
                driver._obstacles[7] = stale
            assert len(driver.read_state().obstacles) == 1
            deadline = time.monotonic() + WAIT_S
            state = driver.read_state()
            while state.time_s < report.time_s + 0.25:
                assert time.monotonic() < deadline
                state = driver.wait_next_tick()
            assert state.obstacles == ()
    finally:
        emulator.stop()


@pytest.mark.realtime
def test_a_report_reordered_behind_a_gone_report_does_not_revive_the_track() -> None:
    from ballbotnav.drivers.serial.protocol import DecodedFrame, SequenceStatus

    emulator = RobotEmulator(config=EmulatorConfig())
    emulator.start()
    try:
        with SerialDriver(emulator.device_path, SerialDriverConfig()) as driver:
            now = driver.read_state().time_s
            seen = ObstacleReport(now, 3, ObstacleShape.DISC, False, (1.0, 1.0), (0.2, 0.2))
            lost = dataclasses.replace(seen, robot_time=now + 0.05, gone=True)
            with driver._cond:  # as the I/O thread hands decoded frames over: the newer report, then the older one
                for seq, message in enumerate((seen, lost, seen)):
                    driver._handle(DecodedFrame(message, seq, SequenceStatus.NEW, 0, b""), 0.0)
            assert driver.read_state().obstacles == ()
            assert driver.link_stats().obstacle_reports == 3
    finally:
        emulator.stop()
