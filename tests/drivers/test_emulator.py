"""The robot emulator's serving loop on a pseudo-terminal, and its command line."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.cli.emulator import robot_emulator
from ballbotnav.config import parse_section
from ballbotnav.drivers.serial.driver import SerialDriver
from ballbotnav.drivers.serial.protocol import (
    STATE_REPORT_MAX_PERIOD_S,
    Ack,
    Direction,
    FaultFlag,
    FrameDecoder,
    Heartbeat,
    Mode,
    ModeCommand,
    StateReport,
    encode,
)
from ballbotnav.drivers.settings import SerialDriverConfig
from ballbotnav.emulator.firmware import RobotEmulator
from ballbotnav.emulator.settings import EmulatorConfig
from ballbotnav.errors import ConfigError, DriverError
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import DriverMode
from ballbotnav.stages.settings import load_config

pytestmark = pytest.mark.realtime  # real pseudo-terminals against the wall clock

PARAMS = BallbotParams()
TIME_SCALE = 0.5
EVENT_TIMEOUT_S = 10.0
PROCESS_START_TIMEOUT_S = 60.0  # a cold interpreter importing casadi on a loaded machine
STEP_TOL_S = 0.002 + 1e-9  # one inner step of the robot clock
COLLECT_S = 0.5


class RawClient:
    """The host end of the pseudo-terminal without any driver: raw bytes in and out."""

    def __init__(self, path: str) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        self.decoder = FrameDecoder(accept=Direction.ROBOT_TO_HOST)
        self.seq = 0

    def send(self, message: object) -> None:
        os.write(self.fd, encode(message, self.seq))  # type: ignore[arg-type]
        self.seq += 1

    def collect(self, duration_s: float) -> list[tuple[float, object]]:
        """(arrival time, message) of every frame received over ``duration_s``."""
        out: list[tuple[float, object]] = []
        end = time.monotonic() + duration_s
        while (left := end - time.monotonic()) > 0:
            ready, _, _ = select.select([self.fd], [], [], left)
            if ready:
                now = time.monotonic()
                out += [(now, f.message) for f in self.decoder.feed(os.read(self.fd, 4096))]
        return out

    def until(self, kind: type, timeout_s: float = EVENT_TIMEOUT_S) -> object:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for _, message in self.collect(0.01):
                if isinstance(message, kind):
                    return message
        raise AssertionError(f"no {kind.__name__} within {timeout_s} s")

    def close(self) -> None:
        os.close(self.fd)


@pytest.fixture
def emulator() -> Iterator[RobotEmulator]:
    emu = RobotEmulator(PARAMS, config=EmulatorConfig(time_scale=TIME_SCALE, history_limit=50))
    emu.start()
    yield emu
    emu.stop()


@pytest.fixture
def client(emulator: RobotEmulator) -> Iterator[RawClient]:
    assert emulator.device_path is not None
    raw = RawClient(emulator.device_path)
    yield raw
    raw.close()


def test_reports_flow_at_least_at_100_hz_on_the_robot_clock(client: RawClient) -> None:
    reports = [m for _, m in client.collect(COLLECT_S) if isinstance(m, StateReport)]
    assert len(reports) > 10
    times = np.array([r.robot_time for r in reports])
    assert np.all(np.diff(times) >= 0)
    # robot-clock spacing over the time scale is the wall-clock period; the median ignores a stalled machine
    assert np.median(np.diff(times)) / TIME_SCALE <= STATE_REPORT_MAX_PERIOD_S + STEP_TOL_S
    assert all(r.mode is Mode.BALANCE and r.faults == FaultFlag.NO_COMMAND for r in reports)


def test_the_robot_clock_never_runs_ahead_of_the_scaled_wall_clock(emulator: RobotEmulator) -> None:
    start_robot, start_wall = emulator.status().robot_time_s, time.monotonic()
    time.sleep(COLLECT_S)
    advanced = emulator.status().robot_time_s - start_robot
    # it may have been up to max_lag_s behind at the start and caught up since
    assert 0 < advanced <= TIME_SCALE * (time.monotonic() - start_wall) + emulator.config.max_lag_s + STEP_TOL_S


def test_answers_heartbeats_and_mode_commands_over_the_pty(client: RawClient, emulator: RobotEmulator) -> None:
    client.send(Heartbeat(host_time=4.5))
    ack = client.until(Ack)
    assert isinstance(ack, Ack) and ack.host_time == 4.5 and ack.acked_seq == 0
    client.send(ModeCommand(host_time=5.0, mode=Mode.NAVIGATE))
    ack = client.until(Ack)
    assert isinstance(ack, Ack) and ack.acked_seq == 1
    assert emulator.status().mode is Mode.NAVIGATE
    assert emulator.status().session_started


def test_garbage_on_the_line_sets_rx_errors(client: RawClient, emulator: RobotEmulator) -> None:
    client.send(Heartbeat(0.0))
    os.write(client.fd, bytes(range(256)))
    deadline = time.monotonic() + EVENT_TIMEOUT_S
    while time.monotonic() < deadline:
        if any(isinstance(m, StateReport) and m.faults & FaultFlag.RX_ERRORS for _, m in client.collect(0.05)):
            break
    else:
        raise AssertionError("no report with RX_ERRORS")
    assert emulator.status().decoder.bytes_dropped > 0


def test_history_is_bounded(emulator: RobotEmulator) -> None:
    time.sleep(COLLECT_S)
    assert len(emulator.history().reports) == 50
    assert emulator.status().reports_sent > 50


def test_vanish_removes_the_device(emulator: RobotEmulator) -> None:
    path = emulator.device_path
    assert path is not None and Path(path).exists()
    emulator.vanish()
    assert not Path(path).exists()
    assert emulator.status().vanished


def test_stop_is_idempotent_and_closes_the_pty() -> None:
    emu = RobotEmulator(PARAMS)
    path = emu.start()
    emu.stop()
    emu.stop()
    assert not Path(path).exists()


def test_emulator_config_section() -> None:
    config = parse_section(
        EmulatorConfig,
        {"time_scale": 0.25, "plant": {"seed": 2}, "faults": {"bit_flip_probability": 1e-3}},
        source="robot.yaml",
        path="emulator",
    )
    assert config.time_scale == 0.25 and config.faults.bit_flip_probability == 1e-3
    with pytest.raises(ConfigError, match=r"emulator\.report_period_s"):
        parse_section(EmulatorConfig, {"report_period_s": 0.02}, source="robot.yaml", path="emulator")


# --------------------------------------------------------------------------- command line


def test_cli_settings_come_from_the_config_file(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text("model:\n  body_mass_kg: 50.0\nemulator:\n  time_scale: 0.5\nprimitives: {}\n", encoding="utf-8")
    loaded = load_config(path)
    assert loaded.model.body_mass_kg == 50.0 and loaded.emulator.time_scale == 0.5
    path.write_text("emulater:\n  time_scale: 0.5\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="unknown key 'emulater'"):
        load_config(path)


@pytest.mark.parametrize(
    ("options", "fragment"),
    [({"time_scale": -1.0}, "--time-scale"), ({"seed": -3}, "--seed"), ({"faults": "flip=7"}, "--faults")],
)
def test_cli_rejects_bad_options_before_serving(options: dict, fragment: str) -> None:
    arguments = {"config": None, "time_scale": None, "seed": None, "faults": None} | options
    with pytest.raises(ConfigError, match=fragment):
        robot_emulator(**arguments)


EMULATOR_COMMAND = "import typer; from ballbotnav.cli.emulator import robot_emulator; typer.run(robot_emulator)"


@pytest.mark.slow
def test_cli_prints_the_device_serves_and_stops_on_sigterm() -> None:
    process = subprocess.Popen(
        [sys.executable, "-c", EMULATOR_COMMAND, "--time-scale", str(TIME_SCALE), "--seed", "3"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ready, _, _ = select.select([process.stdout], [], [], PROCESS_START_TIMEOUT_S)
        assert ready, "robot-emulator printed no device path"
        assert process.stdout is not None
        path = process.stdout.readline().strip()
        assert path.startswith("/dev/") and Path(path).exists()
        with SerialDriver(path, SerialDriverConfig(connect_timeout_s=EVENT_TIMEOUT_S)) as driver:
            assert driver.set_mode(DriverMode.NAVIGATE)
            for _ in range(20):
                driver.send_lean_reference(np.zeros(2))
                driver.wait_next_tick()
            process.send_signal(signal.SIGTERM)
            assert process.wait(EVENT_TIMEOUT_S) == 0
            assert not Path(path).exists()
            with pytest.raises(DriverError):
                deadline = time.monotonic() + EVENT_TIMEOUT_S
                while time.monotonic() < deadline:
                    driver.read_state()
                    time.sleep(0.01)
        assert process.stderr is not None and "serving on" in process.stderr.read()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        for stream in (process.stdout, process.stderr):
            if stream is not None:
                stream.close()
