"""Validation of typed config sections: unknown keys, wrong types, ranges, precedence."""

from __future__ import annotations

import dataclasses
from typing import Literal

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.config import (
    dump_yaml,
    override,
    parse_section,
    read_yaml,
    setting,
    to_plain,
)
from ballbotnav.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Wheel:
    radius_m: float = setting(0.1, unit="m", gt=0.0)
    weights: tuple[float, ...] = setting((1.0, 2.0), ge=0.0, min_items=1)


@dataclasses.dataclass(frozen=True)
class Robot:
    wheel: Wheel = setting(Wheel())
    count: int = setting(3, ge=1, le=10)
    mode: Literal["fast", "slow"] = setting("fast")
    name: str = setting("bot")
    enabled: bool = setting(True)
    limit_deg: float | None = setting(None, gt=0.0)

    def __post_init__(self) -> None:
        if self.mode == "slow" and self.count > 5:
            raise ValueError("mode 'slow' allows at most 5 robots")


def test_absent_keys_take_defaults() -> None:
    assert parse_section(Robot, {}, source="f.yaml") == Robot()
    assert parse_section(Robot, None, source="f.yaml") == Robot()


def test_values_are_coerced_and_nested() -> None:
    cfg = parse_section(Robot, {"wheel": {"radius_m": 1, "weights": [0, 3]}, "count": 4}, source="f.yaml")
    assert cfg.wheel.radius_m == 1.0 and isinstance(cfg.wheel.radius_m, float)
    assert cfg.wheel.weights == (0.0, 3.0)
    assert cfg.count == 4


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        ({"colour": 1}, "unknown key 'colour'"),
        ({"wheel": {"diameter": 1}}, "unknown key 'wheel.diameter'"),
        ({"wheel": {"radius_m": -1}}, "wheel.radius_m = -1: must be > 0"),
        ({"wheel": {"radius_m": "big"}}, "wheel.radius_m = 'big': must be a number"),
        ({"wheel": {"radius_m": float("nan")}}, "must be finite"),
        ({"wheel": {"weights": []}}, "at least 1 items"),
        ({"wheel": {"weights": [1, -2]}}, "wheel.weights = [1, -2]: must be >= 0"),
        ({"wheel": 5}, "wheel = 5: must be a mapping"),
        ({"count": 2.5}, "count = 2.5: must be an integer"),
        ({"count": True}, "count = True: must be an integer"),
        ({"count": 11}, "count = 11: must be <= 10"),
        ({"mode": "medium"}, "mode = 'medium': must be one of 'fast', 'slow'"),
        ({"enabled": "yes"}, "enabled = 'yes': must be true or false"),
        ({"name": 3}, "name = 3: must be a string"),
        ({"limit_deg": 0}, "limit_deg = 0: must be > 0"),
        ({"mode": "slow", "count": 6}, "at most 5 robots"),
    ],
)
def test_bad_values_name_file_key_and_value(data: dict, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_section(Robot, data, source="robot.yaml")
    message = str(info.value)
    assert message.startswith("robot.yaml: ")
    assert fragment in message
    assert "\n" not in message


def test_round_trip_through_yaml() -> None:
    cfg = parse_section(Robot, {"count": 7, "limit_deg": 4.0}, source="f.yaml")
    assert parse_section(Robot, yaml.safe_load(dump_yaml(cfg)), source="dump") == cfg


def test_override_takes_precedence_and_is_validated() -> None:
    base = parse_section(Robot, {"wheel": {"radius_m": 0.3}}, source="f.yaml")
    changed = override(base, "wheel.radius_m", 0.5, source="--radius")
    assert changed.wheel.radius_m == 0.5 and base.wheel.radius_m == 0.3
    with pytest.raises(ConfigError, match="--radius: wheel.radius_m = 0: must be > 0"):
        override(base, "wheel.radius_m", 0, source="--radius")
    with pytest.raises(ConfigError, match="unknown key 'wheel.spokes'"):
        override(base, "wheel.spokes", 3, source="--spokes")


def test_read_yaml_reports_file_and_line(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("model:\n  a: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: malformed YAML at line \d+"):
        read_yaml(bad)
    with pytest.raises(ConfigError, match="no such file"):
        read_yaml(tmp_path / "absent.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        read_yaml(tmp_path / "list.yaml")


_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
_values = st.recursive(
    _scalars,
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=12,
)


@given(st.dictionaries(st.sampled_from(["wheel", "count", "mode", "name", "enabled", "limit_deg", "extra"]), _values))
def test_any_mapping_is_accepted_valid_or_rejected_with_config_error(data: dict) -> None:
    try:
        cfg = parse_section(Robot, data, source="fuzz.yaml")
    except ConfigError as exc:
        assert str(exc).startswith("fuzz.yaml: ")
        assert "\n" not in str(exc)
        return
    assert isinstance(cfg, Robot)
    assert cfg.wheel.radius_m > 0 and 1 <= cfg.count <= 10
    assert parse_section(Robot, to_plain(cfg), source="again") == cfg


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_range_boundary_is_exact(radius: float) -> None:
    try:
        cfg = parse_section(Wheel, {"radius_m": radius}, source="f.yaml")
    except ConfigError:
        assert radius <= 0
    else:
        assert radius > 0 and cfg.radius_m == radius
