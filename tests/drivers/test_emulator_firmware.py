"""The robot side of the protocol without I/O: modes, Acks, watchdog, faults (docs/serial-protocol.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.serial.protocol import (
    ROBOT_WATCHDOG_TIMEOUT_S,
    Ack,
    AckStatus,
    Direction,
    Fault,
    FaultFlag,
    FrameDecoder,
    Heartbeat,
    LeanCommand,
    Message,
    MessageType,
    Mode,
    ModeCommand,
    SequenceCounter,
    StateReport,
    encode,
)
from ballbotnav.drivers.settings import PlantConfig
from ballbotnav.drivers.sim import SimulatedRobot
from ballbotnav.emulator.firmware import RobotFirmware
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import DriverMode

PARAMS = BallbotParams()
TIME_TOL_S = 1e-9


class Host:
    """Encodes host frames and feeds them to the firmware through a real decoder."""

    def __init__(self, firmware: RobotFirmware) -> None:
        self.firmware = firmware
        self.seq = SequenceCounter()
        self.decoder = FrameDecoder(accept=Direction.HOST_TO_ROBOT)
        self.last_frame = b""

    def send(self, message: Message, now: float, *, seq: int | None = None) -> list[Message]:
        self.last_frame = encode(message, self.seq.next() if seq is None else seq)
        return self.raw(self.last_frame, now)

    def raw(self, data: bytes, now: float) -> list[Message]:
        for frame in self.decoder.feed(data):
            self.firmware.handle(frame, now)
        return self.firmware.take_outbox()


def make(**plant: object) -> tuple[RobotFirmware, Host]:
    plant_config = PlantConfig(**plant)  # type: ignore[arg-type]
    robot = SimulatedRobot(PARAMS, BalancingConfig(), plant_config, step_s=PARAMS.inner_period_s)
    firmware = RobotFirmware(robot)
    return firmware, Host(firmware)


def only(messages: list[Message], kind: type) -> list:
    return [m for m in messages if isinstance(m, kind)]


def test_until_the_first_host_frame_reports_say_no_command() -> None:
    firmware, host = make()
    report = firmware.report(rx_dropped=0)
    assert report.mode is Mode.BALANCE and report.faults == FaultFlag.NO_COMMAND
    assert report.robot_time == 0.0
    host.send(Heartbeat(1.0), 0.0, seq=77)
    report = firmware.report(rx_dropped=0)
    assert report.faults == FaultFlag(0) and report.ack_seq == 77


def test_heartbeat_is_acknowledged_with_its_seq_type_and_host_time() -> None:
    firmware, host = make()
    (ack,) = host.send(Heartbeat(123.25), 0.0, seq=9)
    assert ack == Ack(robot_time=0.0, host_time=123.25, acked_seq=9, acked_type=MessageType.HEARTBEAT)


def test_mode_commands_follow_the_transition_table() -> None:
    firmware, host = make()
    steps = [
        (Mode.NAVIGATE, AckStatus.ACCEPTED, Mode.NAVIGATE),
        (Mode.NAVIGATE, AckStatus.ACCEPTED, Mode.NAVIGATE),  # repeating is harmless
        (Mode.BALANCE, AckStatus.ACCEPTED, Mode.BALANCE),
        (Mode.STOP, AckStatus.ACCEPTED, Mode.STOP),
        (Mode.NAVIGATE, AckStatus.REJECTED_STATE, Mode.STOP),
        (Mode.BALANCE, AckStatus.ACCEPTED, Mode.BALANCE),
        (Mode.NAVIGATE, AckStatus.ACCEPTED, Mode.NAVIGATE),
    ]
    for k, (requested, status, after) in enumerate(steps):
        (ack,) = host.send(ModeCommand(float(k), requested), 0.0)
        assert (ack.acked_type, ack.status, ack.host_time) == (MessageType.MODE_COMMAND, status, float(k))
        assert firmware.mode is after
    assert [m[2] for m in firmware.history().mode_commands] == [s[1] for s in steps]


def test_lean_commands_act_only_in_navigate_but_always_count_in_ack_seq() -> None:
    firmware, host = make()
    host.send(LeanCommand(0.0, (0.01, 0.02)), 0.0, seq=5)
    np.testing.assert_array_equal(firmware.robot.lean_reference, [0.0, 0.0])
    assert firmware.report(0).ack_seq == 5
    host.send(ModeCommand(0.0, Mode.NAVIGATE), 0.0, seq=6)
    np.testing.assert_array_equal(firmware.robot.lean_reference, [0.0, 0.0])  # zero until the first lean
    command = LeanCommand(0.0, (0.01, -0.02))
    host.send(command, 0.001, seq=7)
    np.testing.assert_array_equal(firmware.robot.lean_reference, command.lean)
    assert firmware.history().applied_leans == ((7, command.lean),)


def test_duplicate_frames_are_ignored() -> None:
    firmware, host = make()
    first = host.send(ModeCommand(0.0, Mode.NAVIGATE), 0.0)
    again = host.raw(host.last_frame, 0.0)
    assert len(only(first, Ack)) == 1 and again == []
    assert firmware.frames_received["ModeCommand"] == 1


def test_a_restarted_host_is_followed() -> None:
    firmware, host = make()
    host.send(Heartbeat(0.0), 0.0, seq=40000)
    (ack,) = host.send(Heartbeat(0.0), 0.0, seq=0)  # went backwards: RESET, processed
    assert ack.acked_seq == 0 and firmware.report(0).ack_seq == 0


def test_watchdog_falls_back_to_balance_100_ms_after_the_last_lean() -> None:
    firmware, host = make()
    host.send(ModeCommand(0.0, Mode.NAVIGATE), 0.0)
    host.send(LeanCommand(0.05, (0.0, 0.01)), 0.05)
    last_lean = 0.05
    firmware.poll(last_lean + ROBOT_WATCHDOG_TIMEOUT_S - 1e-3)
    assert firmware.mode is Mode.NAVIGATE and firmware.take_outbox() == []
    assert firmware.watchdog_deadline() == pytest.approx(last_lean + ROBOT_WATCHDOG_TIMEOUT_S, abs=TIME_TOL_S)
    firmware.poll(last_lean + ROBOT_WATCHDOG_TIMEOUT_S)
    assert firmware.mode is Mode.BALANCE
    (fault,) = only(firmware.take_outbox(), Fault)
    assert fault.raised == FaultFlag.WATCHDOG and fault.mode is Mode.BALANCE
    assert firmware.report(0).faults & FaultFlag.WATCHDOG
    np.testing.assert_array_equal(firmware.robot.hold_position, firmware.robot.true_state[:2])
    host.send(LeanCommand(0.2, (0.0, 0.01)), 0.2)  # a late lean does not bring NAVIGATE back
    assert firmware.mode is Mode.BALANCE
    host.send(ModeCommand(0.3, Mode.NAVIGATE), 0.3)
    assert firmware.mode is Mode.NAVIGATE and not firmware.faults & FaultFlag.WATCHDOG


def test_watchdog_is_armed_by_the_mode_change_itself() -> None:
    firmware, host = make()
    host.send(ModeCommand(0.0, Mode.NAVIGATE), 1.0)
    firmware.poll(1.0 + ROBOT_WATCHDOG_TIMEOUT_S)
    assert firmware.mode is Mode.BALANCE
    assert firmware.history().watchdog_trips == ((1.0, 1.0 + ROBOT_WATCHDOG_TIMEOUT_S),)


def test_leans_beyond_the_limit_are_clipped_and_flagged() -> None:
    firmware, host = make(lean_limit_deg=2.0)
    host.send(ModeCommand(0.0, Mode.NAVIGATE), 0.0)
    replies = host.send(LeanCommand(0.0, (0.0, math.radians(5.0))), 0.0)
    assert only(replies, Fault)[0].raised == FaultFlag.LEAN_LIMITED
    np.testing.assert_allclose(firmware.robot.lean_reference, [0.0, math.radians(2.0)])
    assert firmware.report(0).faults & FaultFlag.LEAN_LIMITED
    host.send(LeanCommand(0.0, (0.0, math.radians(1.0))), 0.0)
    assert not firmware.report(0).faults & FaultFlag.LEAN_LIMITED


def test_rx_errors_flag_the_report_after_dropped_bytes_only() -> None:
    firmware, _ = make()
    firmware.report(rx_dropped=0)
    firmware.take_outbox()
    report = firmware.report(rx_dropped=12)
    assert report.faults & FaultFlag.RX_ERRORS
    assert only(firmware.take_outbox(), Fault)[0].raised == FaultFlag.RX_ERRORS
    assert not firmware.report(rx_dropped=12).faults & FaultFlag.RX_ERRORS


def test_tilt_beyond_the_balancing_domain_blocks_navigate() -> None:
    tilted = (0.0, 0.0, 0.0, 0.0, 0.0, math.radians(12.0), 0.0, 0.0)
    firmware, host = make(initial_state=tilted)
    firmware.poll(0.0)
    assert firmware.faults & FaultFlag.TILT_LIMIT
    assert only(firmware.take_outbox(), Fault)[0].raised == FaultFlag.TILT_LIMIT
    (ack,) = host.send(ModeCommand(0.0, Mode.NAVIGATE), 0.0)
    assert ack.status is AckStatus.REJECTED_FAULT and firmware.mode is Mode.BALANCE


def test_reports_carry_the_measured_state_at_float32() -> None:
    state = (1.0, 2.0, 0.5, -0.25, 0.0078125, -0.015625, 0.0, 0.125)
    firmware, _ = make(initial_state=state)
    report = firmware.report(0)
    assert isinstance(report, StateReport)
    np.testing.assert_array_equal(report.full_state, state)
    assert firmware.history().reports == (report,)


def test_protocol_modes_and_driver_modes_correspond_by_name() -> None:
    assert {m.name for m in Mode} == {m.name for m in DriverMode}
