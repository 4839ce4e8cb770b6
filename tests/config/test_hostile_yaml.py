"""Hostile YAML and command-line values: bounded, typed as people write them, one-line errors."""

from __future__ import annotations

import math
import time
import tracemalloc
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.config import read_yaml
from ballbotnav.errors import ConfigError
from ballbotnav.safe_yaml import (
    MAX_SHOWN_CHARS,
    MAX_YAML_NODES,
    YamlProblem,
    load_yaml,
    short_repr,
)
from ballbotnav.stages.execute import parse_force
from ballbotnav.stages.settings import load_config

BOMB_LEVELS = 9
BOMB_SECONDS = 2.0
"""An alias bomb is refused in well under this."""
BOMB_MEMORY_BYTES = 50 * 1024 * 1024
"""...and with well under this much memory."""
NESTING = 20_000


def alias_bomb(levels: int = BOMB_LEVELS) -> str:
    lines = [f'l0: &l0 [{", ".join(["lol"] * 9)}]']
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, levels + 1)]
    return "\n".join([*lines, f"model: *l{levels}", ""])


def test_alias_bomb_fails_fast_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb())
    tracemalloc.start()
    started = time.perf_counter()
    try:
        with pytest.raises(ConfigError, match="expands to more than"):
            load_config(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - started < BOMB_SECONDS
    assert peak < BOMB_MEMORY_BYTES


def test_shared_structure_below_the_node_limit_still_loads() -> None:
    assert load_yaml("a: &a [1, 2]\nb: [*a, *a]\n") == {"a": [1, 2], "b": [[1, 2], [1, 2]]}
    with pytest.raises(YamlProblem):
        load_yaml(alias_bomb(levels=int(math.log(MAX_YAML_NODES, 9)) + 1))


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("model:\n  ball_radius_m: !!float abc\n", "could not convert"),
        ("[" * NESTING + "\n", "nested too deeply"),
        ("{" * NESTING + "\n", "nested too deeply"),
        ("a: !!python/object:os.system x\n", "malformed YAML"),
        ("plan:\n  criterion: 2001-02-30\n", "criterion"),
        ("plan:\n  criterion: 2001-02-03\n", "must be one of"),
        ("\x00", "malformed YAML"),
    ],
)
def test_hostile_config_text_is_one_config_error(tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as failure:
        load_config(path)
    message = str(failure.value)
    assert "\n" not in message and str(path) in message and fragment in message, message
    assert len(message) < len(str(path)) + 300


@pytest.mark.parametrize("spelling", ["1e-09", "1E-9", "+1e-9", "1.e-9", "10e-10"])
def test_scientific_notation_is_a_float(tmp_path: Path, spelling: str) -> None:
    path = tmp_path / "sci.yaml"
    path.write_text(f"primitives:\n  planner:\n    tolerance: {spelling}\n")
    assert load_config(path).primitives.planner.tolerance == pytest.approx(1e-9)


def test_quoted_numbers_stay_strings_and_dates_are_strings() -> None:
    assert load_yaml("a: '1e-09'\nb: 2001-02-03\nc: 1e5\n") == {"a": "1e-09", "b": "2001-02-03", "c": 1e5}


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("instantiate:\n  coverage_samples: 100000000000000\n", "instantiate.coverage_samples"),
        ("verification:\n  workers: 257\n", "verification.workers"),
        ("verification:\n  surface_samples: 100001\n", "verification.surface_samples"),
        ("execution:\n  timeout_s: 1e9\n", "execution.timeout_s"),
        ("model:\n  inner_loop_rate_hz: 1e7\n", "model.inner_loop_rate_hz"),
        ("emulator:\n  history_limit: 100000000\n", "emulator.history_limit"),
    ],
)
def test_sizes_counts_and_workers_have_upper_bounds(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "big.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"{key} = .*must be <="):
        load_config(path)


def test_too_many_list_items_are_refused_before_conversion(tmp_path: Path) -> None:
    path = tmp_path / "long.yaml"
    goals = ", ".join("{position: [1.0, 1.0]}" for _ in range(1001))
    path.write_text(f"demo:\n  surveillance:\n    goals: [{goals}]\n")
    with pytest.raises(ConfigError, match="at most 1000 items"):
        load_config(path)


def test_a_config_that_is_not_a_regular_file_is_refused() -> None:
    with pytest.raises(ConfigError, match="not a regular file"):
        read_yaml("/dev/zero")


@given(st.text(max_size=200))
def test_any_text_loads_or_raises_yaml_problem(text: str) -> None:
    try:
        load_yaml(text)
    except YamlProblem as exc:
        assert "\n" not in str(exc)


@given(st.recursive(st.integers() | st.text(max_size=300), lambda inner: st.lists(inner, max_size=30), max_leaves=200))
def test_short_repr_is_bounded(value: object) -> None:
    assert len(short_repr(value)) <= MAX_SHOWN_CHARS


def test_short_repr_of_an_astronomical_shared_structure_is_instant() -> None:
    value: list[object] = ["lol"] * 9
    for _ in range(30):
        value = [value] * 9  # 9^30 leaves when expanded
    started = time.perf_counter()
    assert len(short_repr(value)) <= MAX_SHOWN_CHARS
    assert time.perf_counter() - started < BOMB_SECONDS


@given(st.floats(allow_nan=False, allow_infinity=False, width=64))
def test_every_float_dumped_by_yaml_reads_back(number: float) -> None:
    assert load_yaml(yaml.safe_dump(number)) == number


@given(st.text(max_size=80))
def test_any_force_text_parses_or_is_one_config_error(text: str) -> None:
    try:
        force = parse_force(text, "push")
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("--push")
        return
    assert force.start_s >= 0.0 and force.duration_s > 0.0
    assert all(math.isfinite(v) and abs(v) <= 1000.0 for v in force.force_xy)


@given(
    st.floats(0.0, 86_400.0), st.floats(-1000.0, 1000.0), st.floats(-1000.0, 1000.0),
    st.floats(1e-3, 3_600.0),
)
def test_forces_in_range_parse(start: float, fx: float, fy: float, duration: float) -> None:
    force = parse_force(f"{start!r}:{fx!r},{fy!r}:{duration!r}", "drag")
    assert force.kind == "drag" and force.force_xy == (fx, fy) and force.duration_s == duration
