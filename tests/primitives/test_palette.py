"""The palette configuration: default coverage, YAML round trip, one-line rejections."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from ballbotnav.config import dump_yaml, parse_section, to_plain
from ballbotnav.errors import ConfigError
from ballbotnav.primitives.palette import PaletteConfig, PlannerSettings, PrimitiveSpec

MIN_PALETTE = 39
"""The paper's palette size; ours must be at least as large (docs/method.md §4.3)."""

FAMILIES = ("rest", "cruise_x", "cruise_diag", "move_", "start_", "stop_", "speed_up", "slow_down",
            "turn_", "uturn_", "lane_change")


def test_default_palette_is_large_unique_and_first_quadrant() -> None:
    config = PaletteConfig()
    specs = config.primitives
    assert len(specs) >= MIN_PALETTE
    assert len({s.name for s in specs}) == len(specs)
    assert all(i >= 0 and j >= 0 for s in specs for i, j in [s.steps])
    for family in FAMILIES:
        assert any(s.name.startswith(family) for s in specs), family
    # knight moves, diagonals, 90 degree turns are all there
    assert any(s.steps in ((2, 1), (1, 2)) and s.role == "maneuver" and s.speed == 0 for s in specs)
    turns = [s for s in specs if s.name.startswith("turn_")]
    assert all(abs(np.dot(s.start_velocity, s.end_velocity)) < 1e-9 for s in turns)


def test_moving_trims_cover_one_grid_step() -> None:
    config = PaletteConfig()
    for spec in config.primitives:
        if spec.role == "trim" and spec.speed > 0:
            covered = np.asarray(spec.start_velocity) * config.duration_of(spec)
            np.testing.assert_allclose(covered, config.displacement_of(spec), atol=1e-12)
            assert max(spec.steps) == 1


def test_bridging_moves_join_every_refinement_sub_lattice() -> None:
    """Rest-to-rest moves of d/2, d/4, d/8 and d/16 along both axis directions (by the four turns) and the diagonal."""
    config = PaletteConfig()
    bridges = [s for s in config.primitives if s.divisor > 1]
    assert {s.divisor for s in bridges} == {2, 4, 8, 16}
    for spec in bridges:
        assert spec.role == "maneuver" and spec.speed == 0.0 and not any(spec.end_velocity)
    steps = {tuple(config.displacement_of(s) / config.distance_parameter_m) for s in bridges}
    assert {(0.5, 0.0), (0.25, 0.0), (0.125, 0.0), (0.0625, 0.0)} <= steps
    assert {(0.5, 0.5), (0.25, 0.25), (0.125, 0.125), (0.0625, 0.0625)} <= steps


def test_round_trips_through_yaml() -> None:
    config = PaletteConfig()
    again = parse_section(PaletteConfig, yaml.safe_load(dump_yaml(config)), source="palette.yaml")
    assert again == config
    assert to_plain(again) == to_plain(config)


def test_partial_yaml_keeps_defaults() -> None:
    config = parse_section(
        PaletteConfig, {"planner": {"intervals_per_second": 20}, "lean_bound_deg": 4}, source="p.yaml"
    )
    assert config.planner.intervals_per_second == 20.0
    assert config.lean_bound_deg == 4.0
    assert config.primitives == PaletteConfig().primitives
    assert config.lean_bound_rad(5.0) == pytest.approx(np.radians(4.0))
    assert PaletteConfig().lean_bound_rad(5.0) == pytest.approx(np.radians(5.0))


def _with(*specs: dict) -> dict:
    base = [{"name": "rest", "role": "trim"}, {"name": "cruise", "role": "trim", "steps": [1, 0],
                                              "start_velocity": [0.5, 0], "end_velocity": [0.5, 0]}]
    return {"primitives": base + list(specs)}


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        (_with({"name": "rest", "role": "trim"}), "repeated: rest"),
        (_with({"name": "bad name", "duration_s": 1}), "must start with a letter"),
        (_with({"name": "m", "steps": [1, 0]}), "needs duration_s"),
        (_with({"name": "m", "steps": [-1, 0], "duration_s": 2}), "must be >= 0"),
        (_with({"name": "fast", "role": "trim", "steps": [2, 0], "start_velocity": [0.5, 0],
                "end_velocity": [0.5, 0]}), "one grid step"),
        (_with({"name": "odd", "role": "trim", "steps": [1, 0], "start_velocity": [0.3, 0],
                "end_velocity": [0.3, 0], "duration_s": 1}), "does not cover"),
        (_with({"name": "m", "steps": [1, 0], "end_velocity": [0.3, 0], "duration_s": 2}),
         "not the velocity of any trim"),
        (_with({"name": "a", "steps": [1, 0], "duration_s": 2}, {"name": "b", "steps": [0, 1], "duration_s": 2}),
         "same motion up to a rotation by 90"),
        (_with({"name": "cruise_y", "role": "trim", "steps": [0, 1], "start_velocity": [0, 0.5],
                "end_velocity": [0, 0.5]}), "rotation"),
        ({"primitives": [{"name": "m", "steps": [1, 0], "duration_s": 2}]}, "at least one trim"),
        (_with({"name": "b", "steps": [1, 0], "duration_s": 2, "divisor": 3}), "must be one of [1, 2, 4, 8, 16]"),
        (_with({"name": "b", "steps": [1, 0], "duration_s": 2, "divisor": 32}), "must be <= 16"),
        (_with({"name": "b", "steps": [1, 0], "end_velocity": [0.5, 0], "duration_s": 2, "divisor": 2}),
         "only a rest-to-rest maneuver may use divisor 2"),
        (_with({"name": "a", "steps": [1, 0], "duration_s": 2}, {"name": "b", "steps": [2, 0], "duration_s": 2,
                                                                  "divisor": 2}), "same motion up to a rotation by 0"),
        ({"planner": {"samples_per_interval": 4}}, "must be >= 12"),
        ({"planner": {"colour": 1}}, "unknown key 'planner.colour'"),
    ],
)
def test_bad_palettes_are_rejected_in_one_line(data: dict, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_section(PaletteConfig, data, source="palette.yaml")
    message = str(info.value)
    assert message.startswith("palette.yaml: ")
    assert fragment in message
    assert "\n" not in message


def test_mesh_size_rounds_up() -> None:
    settings = PlannerSettings(intervals_per_second=16, min_intervals=16, interval_multiple=4)
    assert settings.mesh_intervals(0.5) == 16
    assert settings.mesh_intervals(2.0) == 32
    assert settings.mesh_intervals(2.01) == 36
    assert dataclasses.replace(settings, interval_multiple=1).mesh_intervals(2.01) == 33


def test_spec_speed() -> None:
    assert PrimitiveSpec("c", "trim", (1, 0), (0.3, 0.4), (0.3, 0.4)).speed == pytest.approx(0.5)
