"""Fault injector and fault spec: flips, drops, duplicates, blackouts, parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballbotnav.config import parse_section
from ballbotnav.drivers.serial.protocol import (
    Direction,
    FrameDecoder,
    LeanCommand,
    encode,
)
from ballbotnav.emulator.link_faults import FaultInjector, parse_fault_spec
from ballbotnav.emulator.settings import Blackout, LinkFaults
from ballbotnav.errors import ConfigError

BINOMIAL_SIGMAS = 5.0  # statistical checks allow this many standard deviations
N_FRAMES = 2000


def frames(n: int = N_FRAMES) -> list[bytes]:
    return [encode(LeanCommand(host_time=0.01 * k, lean=(1e-3 * k, -1e-3 * k)), seq=k % 65536) for k in range(n)]


def injector(leg: str = "to_robot", seed: int = 0, **faults: object) -> FaultInjector:
    return FaultInjector(LinkFaults(**faults), leg, np.random.default_rng(seed))  # type: ignore[arg-type]


def run(inj: FaultInjector, data: list[bytes], now: float = 0.0) -> bytes:
    for frame in data:
        inj.push(frame, now)
    return inj.pop(now)


def assert_binomial(count: int, n: int, p: float) -> None:
    sigma = math.sqrt(n * p * (1 - p))
    assert abs(count - n * p) <= BINOMIAL_SIGMAS * sigma + 1, (count, n * p)


def test_no_faults_is_the_identity() -> None:
    data = frames(50)
    inj = injector()
    assert run(inj, data) == b"".join(data)
    assert inj.stats.frames_in == inj.stats.frames_out == 50


def test_faults_of_the_other_direction_do_not_apply() -> None:
    data = frames(200)
    inj = injector("to_host", bit_flip_probability=1.0, drop_probability=0.5, direction="to_robot")
    assert run(inj, data) == b"".join(data)


def test_drop_probability_one_loses_everything_and_zero_nothing() -> None:
    assert run(injector(drop_probability=1.0), frames(20)) == b""
    assert run(injector(drop_probability=0.0), frames(20)) == b"".join(frames(20))


def test_drop_rate_matches_the_probability() -> None:
    inj = injector(drop_probability=0.1)
    run(inj, frames())
    assert_binomial(inj.stats.dropped, N_FRAMES, 0.1)
    assert inj.stats.frames_out == N_FRAMES - inj.stats.dropped


def test_duplicates_are_byte_identical_copies_in_place() -> None:
    data = frames(300)
    inj = injector(duplicate_probability=0.2)
    out = run(inj, data)
    decoder = FrameDecoder(accept=Direction.HOST_TO_ROBOT)
    decoded = decoder.feed(out)
    assert decoder.stats.duplicates == inj.stats.duplicated > 0
    assert decoder.stats.rejected == 0
    unique = [f.raw for f in decoded if f.status.value != "duplicate"]
    assert unique == data


def test_bit_flip_rate_per_byte_matches_the_probability() -> None:
    data = frames()
    p = 0.01
    inj = injector(bit_flip_probability=p)
    out = run(inj, data)
    clean = b"".join(data)
    assert len(out) == len(clean)
    diff = np.frombuffer(out, np.uint8) ^ np.frombuffer(clean, np.uint8)
    changed_bytes = int(np.count_nonzero(diff))
    assert_binomial(changed_bytes, len(clean), p)
    assert all(bin(int(d)).count("1") == 1 for d in diff[diff != 0])  # exactly one bit per hit byte
    assert inj.stats.bits_flipped == changed_bytes


def test_every_corrupted_frame_is_rejected_by_the_decoder() -> None:
    data = frames()
    inj = injector(bit_flip_probability=0.005, seed=3)
    out = run(inj, data)
    decoded = FrameDecoder(accept=Direction.HOST_TO_ROBOT).feed(out)
    delivered = {f.raw for f in decoded}
    assert delivered <= set(data)  # nothing corrupted gets through
    assert len(delivered) >= N_FRAMES - inj.stats.corrupted
    assert inj.stats.corrupted > 0


def test_same_seed_same_faults() -> None:
    spec = {"bit_flip_probability": 0.01, "drop_probability": 0.05, "duplicate_probability": 0.05}
    assert run(injector(seed=7, **spec), frames(300)) == run(injector(seed=7, **spec), frames(300))
    assert run(injector(seed=7, **spec), frames(300)) != run(injector(seed=8, **spec), frames(300))


def test_delaying_blackout_holds_frames_until_its_end_in_order() -> None:
    inj = injector()
    inj.add_blackout(1.0, 1.5, "delay")
    data = frames(6)
    inj.push(data[0], 0.9)
    assert inj.pop(0.9) == data[0]
    inj.push(data[1], 1.0)
    inj.push(data[2], 1.2)
    assert inj.pop(1.49) == b""
    assert inj.next_release() == 1.5
    inj.push(data[3], 1.6)  # after the blackout, but behind the held frames
    assert inj.pop(1.6) == data[1] + data[2] + data[3]
    assert inj.stats.delayed == 2


def test_dropping_blackout_loses_frames_inside_it_only() -> None:
    inj = injector()
    inj.add_blackout(1.0, 2.0, "drop")
    data = frames(3)
    for frame, t in zip(data, (0.5, 1.5, 2.0), strict=True):
        inj.push(frame, t)
    assert inj.pop(2.0) == data[0] + data[2]
    assert inj.stats.dropped == 1


def test_configured_blackouts_start_with_the_session() -> None:
    inj = injector("to_host", blackouts=(Blackout(start_s=1.0, duration_s=0.5, direction="to_host", action="drop"),))
    inj.start_session(10.0)
    data = frames(2)
    inj.push(data[0], 10.9)
    inj.push(data[1], 11.2)
    assert inj.pop(12.0) == data[0]


def test_fault_spec_parses_every_key() -> None:
    faults = parse_fault_spec(
        "flip=1e-3, drop=0.01,dup=0.02,dir=to_host,delay=2:0.3,blackout=5:0.5:to_robot,vanish=10,seed=4"
    )
    assert faults.bit_flip_probability == pytest.approx(1e-3)
    assert faults.drop_probability == pytest.approx(0.01)
    assert faults.duplicate_probability == pytest.approx(0.02)
    assert faults.direction == "to_host"
    assert faults.blackouts == (
        Blackout(start_s=2.0, duration_s=0.3, direction="both", action="delay"),
        Blackout(start_s=5.0, duration_s=0.5, direction="to_robot", action="drop"),
    )
    assert faults.vanish_after_s == 10.0
    assert faults.seed == 4


def test_fault_spec_adds_to_a_base() -> None:
    base = LinkFaults(drop_probability=0.5, blackouts=(Blackout(),))
    faults = parse_fault_spec("flip=0.1,delay=1:1", base=base)
    assert faults.drop_probability == 0.5 and faults.bit_flip_probability == pytest.approx(0.1)
    assert len(faults.blackouts) == 2
    assert parse_fault_spec("", base=base) == base


@pytest.mark.parametrize(
    ("spec", "fragment"),
    [
        ("flip", "expected key=value"),
        ("wobble=1", "unknown fault 'wobble'"),
        ("flip=lots", "'lots' is not a number"),
        ("flip=2", "bit_flip_probability"),
        ("drop=-0.1", "drop_probability"),
        ("delay=1", "START:DURATION"),
        ("delay=1:0", "duration_s"),
        ("dir=sideways", "direction"),
        ("vanish=-1", "vanish_after_s"),
    ],
)
def test_fault_spec_errors_are_one_line_and_name_the_culprit(spec: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_fault_spec(spec)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("--faults")
    assert fragment in message


def test_link_faults_is_a_config_section() -> None:
    faults = parse_section(
        LinkFaults,
        {"bit_flip_probability": 0.001, "blackouts": [{"start_s": 1.0, "duration_s": 0.2, "action": "drop"}]},
        source="test.yaml",
        path="emulator.faults",
    )
    assert faults.blackouts[0].action == "drop"
    assert faults.affects("to_robot") and faults.affects("to_host")
    with pytest.raises(ConfigError, match=r"emulator\.faults\.blackouts\[0\]\.action"):
        parse_section(LinkFaults, {"blackouts": [{"action": "eat"}]}, source="test.yaml", path="emulator.faults")
