"""The fast palette (issue #17): its config file, its trims' speeds, its lean bound and its junctions."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.errors import ConfigError
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.junction_steps import junction_lean_steps
from ballbotnav.policies.policy import PolicySet
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.fast_palette import (
    FAST_LEAN_BOUND_DEG,
    FAST_SPEED_M_S,
    RAPID_SPEED_M_S,
    fast_palette_config,
    fast_primitive_specs,
)
from ballbotnav.primitives.palette import PaletteConfig
from ballbotnav.primitives.primitive import PrimitiveSet
from ballbotnav.stages.settings import Config, fast_config, fast_yaml, load_config

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

SPEED_TOL_M_S = 1e-9
"""Trim speeds are exact (m/s)."""

LEAN_BOUND_SLACK_RAD = 1e-6
"""The planner's lean constraint holds at the collocation points; the stored samples may exceed it by rounding."""

PERIOD_S = 0.01
"""The default outer period of the tracking law (s)."""

HANDOVER_STEP_LIMIT_RAD = math.radians(0.05)
"""Issue #17: the lean reference may change by at most 0.05° at a handover."""

FEEDBACK_ALLOWANCE_RAD = math.radians(0.005)
"""What the feedback part may add at a graceful junction (as in tests/policies/test_junction_steps.py)."""

SQRT_HALF = math.sqrt(0.5)


def _trim_velocities(specs) -> set[tuple[float, float]]:
    return {tuple(round(v, 12) for v in s.start_velocity) for s in specs if s.role == "trim"}


def test_fast_yaml_is_current_and_loads_to_the_fast_config() -> None:
    path = CONFIGS / "fast.yaml"
    assert path.read_text() == fast_yaml(), (
        "configs/fast.yaml is stale: python -m ballbotnav.stages.settings --fast > configs/fast.yaml"
    )
    loaded = load_config(path)
    assert loaded == fast_config()
    assert loaded.primitives == fast_palette_config()
    # only the palette and the trim speed limit differ from the defaults
    defaults = Config()
    assert dataclasses.replace(loaded, model=defaults.model, primitives=defaults.primitives) == defaults
    assert loaded.model.trim_speed_limit_m_s == RAPID_SPEED_M_S


def test_fast_trims_cruise_at_the_configured_speeds_along_x_and_the_diagonal_only() -> None:
    expected = {
        (0.0, 0.0),
        (FAST_SPEED_M_S, 0.0),
        (round(FAST_SPEED_M_S * SQRT_HALF, 12),) * 2,
        (round(RAPID_SPEED_M_S * SQRT_HALF, 12),) * 2,
    }
    assert _trim_velocities(fast_primitive_specs()) == expected
    assert max(s.speed for s in fast_primitive_specs()) == pytest.approx(RAPID_SPEED_M_S, abs=SPEED_TOL_M_S)


def test_fast_palette_has_every_family_and_rest_to_rest_moves_up_to_eight_steps() -> None:
    specs = fast_primitive_specs()
    names = {s.name for s in specs}
    for family in ("start_x_", "stop_x_", "start_diag_", "stop_diag_", "speed_up_diag", "slow_down_diag", "bend_",
                   "bridge_"):
        assert any(n.startswith(family) for n in names), family
    rest_to_rest = {s.steps for s in specs if s.role == "maneuver" and s.divisor == 1
                    and not any(s.start_velocity) and not any(s.end_velocity)}
    # (0, j) is (j, 0) turned by 90°; every other first-quadrant displacement up to (8, 8) is its own move
    assert {(i, j) for i in range(1, 9) for j in range(9)} == rest_to_rest


def test_default_trim_speed_limit_refuses_the_fast_palette() -> None:
    with pytest.raises(ConfigError, match="trim_speed_limit_m_s"):
        design_palette(fast_palette_config(), BallbotParams(), workers=1)


def test_fast_palette_is_opt_in() -> None:
    assert PaletteConfig() != fast_palette_config()
    assert _trim_velocities(PaletteConfig().primitives).isdisjoint(
        _trim_velocities(fast_primitive_specs()) - {(0.0, 0.0)}
    )


@pytest.mark.slow
def test_designed_fast_palette_keeps_its_speeds_and_its_lean_bound(fast_primitives: PrimitiveSet) -> None:
    specs = {s.name: s for s in fast_primitive_specs()}
    assert {p.name for p in fast_primitives.primitives} == set(specs)
    bound = math.radians(FAST_LEAN_BOUND_DEG)
    for primitive in fast_primitives.primitives:
        spec = specs[primitive.name]
        np.testing.assert_allclose(primitive.start_velocity, spec.start_velocity, atol=SPEED_TOL_M_S)
        np.testing.assert_allclose(primitive.end_velocity, spec.end_velocity, atol=SPEED_TOL_M_S)
        assert primitive.peak_lean_rad <= bound + LEAN_BOUND_SLACK_RAD, primitive.name


@pytest.mark.slow
def test_fast_palette_meets_the_handover_bound_at_every_junction(fast_policies: PolicySet) -> None:
    steps = junction_lean_steps(fast_policies, PERIOD_S)
    assert len(steps) > len(fast_policies)
    assert steps.worst[0] <= HANDOVER_STEP_LIMIT_RAD - FEEDBACK_ALLOWANCE_RAD, steps.worst
