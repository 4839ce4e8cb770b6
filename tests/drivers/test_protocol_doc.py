"""docs/serial-protocol.md and the code must agree: examples, tables, CRC parameters, timing."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import pytest

from ballbotnav.drivers.serial import protocol
from ballbotnav.drivers.serial.crc import CRC32
from ballbotnav.drivers.serial.protocol import (
    CRC_SIZE,
    HEADER_SIZE,
    MESSAGE_CLASSES,
    SYNC,
    AckStatus,
    Direction,
    FaultFlag,
    Mode,
    decode_frame,
    encode,
    frame_size,
)

DOC = Path(__file__).resolve().parents[2] / "docs" / "serial-protocol.md"
WIRE_CODES = {"u8": "B", "u16": "H", "u32": "I", "f32": "f", "f64": "d"}
DIRECTIONS = {"host → robot": Direction.HOST_TO_ROBOT, "robot → host": Direction.ROBOT_TO_HOST}


@pytest.fixture(scope="module")
def doc() -> str:
    return DOC.read_text(encoding="utf-8")


def section(text: str, heading: str) -> str:
    """The body of the section with this exact heading, up to the next heading of its level or above."""
    match = re.search(rf"^(#+) {re.escape(heading)}\s*$", text, flags=re.MULTILINE)
    assert match, f"heading {heading!r} missing from {DOC}"
    level = len(match.group(1))
    end = re.compile(rf"^#{{1,{level}}} ", flags=re.MULTILINE).search(text, match.end())
    return text[match.end() : end.start() if end else len(text)]


def table_rows(body: str) -> list[list[str]]:
    """Cells of the first Markdown table in ``body``, without its header and separator rows."""
    rows, started = [], False
    for line in body.splitlines():
        if line.startswith("|"):
            started = True
            rows.append([cell.strip() for cell in line.strip().strip("|").split("|")])
        elif started:
            break
    assert len(rows) >= 3, "table missing"
    return rows[2:]


def expand(fmt: str) -> str:
    """A struct format without its byte-order prefix and repeat counts: '<d4f' -> 'dffff'."""
    return re.sub(r"(\d+)(\D)", lambda m: m.group(2) * int(m.group(1)), fmt.lstrip("<>=!@"))


# ----------------------------------------------------------------------------- worked examples


@pytest.mark.parametrize("name", ["lean-command", "state-report"])
def test_worked_examples_match_the_encoder(doc: str, name: str) -> None:
    pattern = rf"<!-- example: {name} -->\s*```python\n(.*?)\n```\s*```text\n(.*?)\n```"
    match = re.search(pattern, doc, flags=re.DOTALL)
    assert match, f"example {name!r} missing from {DOC}"
    expression, hex_text = match.groups()
    namespace = {key: getattr(protocol, key) for key in protocol.__all__}
    frame = eval(expression, namespace)  # the expression is the doc's own, shown to readers
    assert bytes.fromhex(hex_text) == frame
    message, seq = decode_frame(bytes.fromhex(hex_text))
    assert encode(message, seq) == frame


def test_lean_example_byte_breakdown(doc: str) -> None:
    body = section(doc, "Worked example")
    frame = encode(protocol.LeanCommand(host_time=12.5, lean=(0.015625, -0.03125)), seq=42)
    rows = table_rows(body)
    assert bytes.fromhex("".join(row[0].strip("`") for row in rows)) == frame
    crc = struct.unpack_from("<I", frame, len(frame) - CRC_SIZE)[0]
    assert f"0x{crc:08X}" in rows[-1][2]


# ----------------------------------------------------------------------------- tables


def test_frame_header_table(doc: str) -> None:
    rows = table_rows(section(doc, "Frame"))
    assert [row[3] for row in rows] == ["sync", "version", "type", "seq", "length", "payload", "crc"]
    header = rows[:5]
    sizes = [int(row[1]) for row in header]
    assert [int(row[0]) for row in header] == [sum(sizes[:k]) for k in range(len(sizes))]
    assert sum(sizes) == HEADER_SIZE == int(rows[5][0]) == struct.calcsize(protocol.HEADER_FORMAT)
    assert rows[6][0] == f"{HEADER_SIZE}+N" and int(rows[6][1]) == CRC_SIZE
    assert " ".join(f"0x{b:02X}" for b in SYNC) in rows[0][4]
    assert f"`{protocol.PROTOCOL_VERSION}`" in rows[1][4]
    assert "<2s" + "".join(WIRE_CODES[row[2]] for row in header[1:]) == protocol.HEADER_FORMAT
    assert rows[6][2] == f"u{8 * CRC_SIZE}"


def test_crc_parameter_table(doc: str) -> None:
    params = {row[0]: row[1] for row in table_rows(section(doc, "CRC"))}
    assert int(params["width"]) == CRC32.width
    for key, attribute in (("poly", "poly"), ("init", "init"), ("xorout", "xor_out"), ("check", "check")):
        assert int(params[key], 16) == getattr(CRC32, attribute), key
    assert params["refin"] == str(CRC32.reflect_in).lower()
    assert params["refout"] == str(CRC32.reflect_out).lower()
    assert CRC32.name in params["name"]


def test_message_type_table(doc: str) -> None:
    rows = table_rows(section(doc, "Message types"))
    documented = {int(row[0], 16): row for row in rows}
    assert set(documented) == {int(t) for t in MESSAGE_CLASSES}
    for message_type, cls in MESSAGE_CLASSES.items():
        code, name, direction, payload, total = documented[int(message_type)]
        assert name == cls.__name__
        assert DIRECTIONS[direction] is message_type.direction
        assert int(payload) == cls.WIRE.size
        assert int(total) == frame_size(message_type)


@pytest.mark.parametrize("message_type", list(MESSAGE_CLASSES), ids=lambda t: t.name)
def test_payload_layout_tables(doc: str, message_type) -> None:
    cls = MESSAGE_CLASSES[message_type]
    rows = table_rows(section(doc, f"0x{int(message_type):02X} {cls.__name__}"))
    offsets = [int(row[0]) for row in rows]
    codes = [WIRE_CODES[row[1]] for row in rows]
    assert "".join(codes) == expand(cls.WIRE.format)
    assert offsets == [struct.calcsize("<" + "".join(codes[:k])) for k in range(len(codes))]
    field_names = {name for name in cls.__dataclass_fields__}
    for row in rows:
        assert row[2].split("[")[0].split(" ")[0] in field_names, row


@pytest.mark.parametrize(
    ("heading", "enum_type"), [("Mode", Mode), ("AckStatus", AckStatus), ("FaultFlag", FaultFlag)]
)
def test_enum_tables(doc: str, heading: str, enum_type) -> None:
    rows = table_rows(section(doc, heading))
    documented = {int(row[0], 0): row[1] for row in rows}
    assert documented == {int(member): member.name for member in enum_type}


def test_blocking_faults_are_documented(doc: str) -> None:
    body = section(doc, "FaultFlag")
    names = " and ".join(", ".join(f.name for f in protocol.BLOCKING_FAULTS).rsplit(", ", 1))
    assert f"{names} are *blocking*" in body.replace("\n", " ")


def test_timing_table(doc: str) -> None:
    rows = table_rows(section(doc, "Timing and behaviour"))
    documented = {row[0].strip("`"): row[1] for row in rows}
    names = [name for name in protocol.__all__ if name.endswith(("_PERIOD_S", "_TIMEOUT_S", "_ATTEMPTS"))]
    assert set(documented) == set(names)
    for name in names:
        value = float(documented[name].removesuffix(" s"))
        assert value == getattr(protocol, name), name


def test_sequence_table_matches_the_tracker(doc: str) -> None:
    rows = table_rows(section(doc, "Sequence numbers"))
    tracker = protocol.SequenceTracker()
    for distance, status, *_ in rows:
        low, _, high = distance.partition(" … ")
        for d in {int(low), int(high or low)}:
            tracker.reset()
            tracker.classify(1000)
            assert tracker.classify((1000 + d) % protocol.SEQ_MODULUS)[0].name == status, distance
