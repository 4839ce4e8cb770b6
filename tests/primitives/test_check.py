"""Validation of primitive sets catches each broken invariant, and only that one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.primitives import (
    PaletteConfig,
    Primitive,
    PrimitiveSet,
    SolveReport,
    design_palette,
    sample_state,
    shape_residual,
    validate_primitive_set,
)
from ballbotnav.primitives.check import refined_times

NAMES = ("rest", "cruise_x_fast", "start_x_fast", "turn_left_fast", "bridge_x_quarter")
EXACT_TOL = 1e-9
"""Interpolating the stored samples reproduces them (and the planner) to round-off."""


@pytest.fixture(scope="module")
def params() -> BallbotParams:
    return BallbotParams()


@pytest.fixture(scope="module")
def model(params: BallbotParams) -> Ballbot3D:
    return Ballbot3D(params)


@pytest.fixture(scope="module")
def small_set(params: BallbotParams) -> PrimitiveSet:
    specs = tuple(s for s in PaletteConfig().primitives if s.name in NAMES)
    return design_palette(PaletteConfig(primitives=specs), params, workers=1)


def _replace(pset: PrimitiveSet, name: str, **changes) -> PrimitiveSet:
    return dataclasses.replace(
        pset, primitives=tuple(dataclasses.replace(p, **changes) if p.name == name else p for p in pset)
    )


def _problems(pset: PrimitiveSet, params: BallbotParams, model: Ballbot3D) -> list[str]:
    return validate_primitive_set(pset, params, model=model)


def test_designed_set_is_valid(small_set: PrimitiveSet, params: BallbotParams, model: Ballbot3D) -> None:
    assert _problems(small_set, params, model) == []


def test_interpolation_reproduces_samples(small_set: PrimitiveSet) -> None:
    p = small_set["turn_left_fast"]
    state, derivative = sample_state(p, p.t)
    np.testing.assert_allclose(state, p.full_state, atol=EXACT_TOL)
    np.testing.assert_allclose(derivative, p.full_state_derivative, atol=EXACT_TOL)
    assert refined_times(p.t, 3).size == 3 * (p.t.size - 1) + 1


def test_trims_have_no_residual(small_set: PrimitiveSet, model: Ballbot3D) -> None:
    for trim in small_set.trims:
        assert shape_residual(trim, model, refine=4).max_ratio < 1e-10


def _shifted_end(p: Primitive) -> dict:
    position = p.position.copy()
    position[:, 0] += 0.01 * p.t / p.duration_s
    return {"position": position}


def _lean_at_end(p: Primitive) -> dict:
    shape = p.shape.copy()
    shape[-1, 1] = 1e-3
    return {"shape": shape}


def _acceleration_step(p: Primitive) -> dict:
    acc = p.acceleration.copy()
    acc[p.samples // 2 :, 0] += 0.5
    return {"acceleration": acc}


def _more_lean(p: Primitive) -> dict:
    return {"shape": p.shape * 1.2, "shape_acceleration": p.shape_acceleration * 1.2}


def _huge_lean(p: Primitive) -> dict:
    return {"shape": p.shape * 3.0, "shape_acceleration": p.shape_acceleration * 3.0}


def _failed(p: Primitive) -> dict:
    return {"report": dataclasses.replace(p.report, status="Maximum_Iterations_Exceeded")}


def _off_grid(p: Primitive) -> dict:
    position = p.position.copy()
    position[:, 0] += 0.1 * p.t / p.duration_s
    return {"position": position, "displacement_m": position[-1, :2]}


def _half_step(p: Primitive) -> dict:
    position = p.position.copy()
    position[:, 0] += 0.25 * p.t / p.duration_s
    return {"position": position, "displacement_m": position[-1, :2]}


def _moved_start(p: Primitive) -> dict:
    position = p.position.copy()
    position[:, 1] += 0.2
    return {"position": position, "displacement_m": p.displacement_m + [0.0, 0.2]}


@pytest.mark.parametrize(
    ("name", "corrupt", "fragment"),
    [
        ("turn_left_fast", _shifted_end, "not at its displacement"),
        ("turn_left_fast", _off_grid, "not a multiple of d"),
        ("turn_left_fast", _half_step, "only rest-to-rest bridging moves may take finer steps"),
        ("bridge_x_quarter", _off_grid, "not a multiple of d / 16"),
        ("turn_left_fast", _moved_start, "does not start at the origin"),
        ("start_x_fast", _lean_at_end, "not zero at the ends"),
        ("start_x_fast", _acceleration_step, "not one continuous trajectory"),
        ("start_x_fast", _more_lean, "shape residual"),
        ("turn_left_fast", _huge_lean, "exceeds the bound"),
        ("turn_left_fast", _failed, "solver status Maximum_Iterations_Exceeded"),
    ],
)
def test_each_corruption_is_reported(
    small_set: PrimitiveSet, params: BallbotParams, model: Ballbot3D, name, corrupt, fragment: str
) -> None:
    broken = _replace(small_set, name, **corrupt(small_set[name]))
    problems = _problems(broken, params, model)
    assert problems, "corruption went unnoticed"
    assert any(fragment in line and f"'{name}'" in line for line in problems), problems
    assert all("\n" not in line for line in problems)


def test_trim_covering_two_steps_is_reported(
    small_set: PrimitiveSet, params: BallbotParams, model: Ballbot3D
) -> None:
    long_cruise = Primitive.trim("cruise_x_fast", np.array([0.5, 0.0]), 2.0, 101)
    broken = dataclasses.replace(
        small_set, primitives=tuple(long_cruise if p.name == "cruise_x_fast" else p for p in small_set)
    )
    assert any("exactly one grid step" in line for line in _problems(broken, params, model))


def test_maneuver_without_matching_trim_is_reported(
    small_set: PrimitiveSet, params: BallbotParams, model: Ballbot3D
) -> None:
    broken = dataclasses.replace(small_set, primitives=tuple(p for p in small_set if p.name != "cruise_x_fast"))
    problems = _problems(broken, params, model)
    assert any("'start_x_fast': end velocity" in line for line in problems)
    assert any("'turn_left_fast': start velocity" in line for line in problems)


def test_set_level_problems(params: BallbotParams, model: Ballbot3D) -> None:
    assert validate_primitive_set(PrimitiveSet(0.0, ()), params, model=model) == [
        "distance_parameter_m = 0.0 must be > 0"
    ]
    assert validate_primitive_set(PrimitiveSet(0.5, ()), params, model=model) == ["the set has no trim primitive"]


def test_value_types_are_immutable_and_checked(small_set: PrimitiveSet) -> None:
    p = small_set["start_x_fast"]
    with pytest.raises(ValueError):
        p.position[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.name = "other"  # type: ignore[misc]
    with pytest.raises(ValueError, match="torque must have shape"):
        dataclasses.replace(p, torque=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="role"):
        dataclasses.replace(p, role="dance")
    with pytest.raises(ValueError, match="repeated: rest"):
        PrimitiveSet(0.5, (small_set["rest"], small_set["rest"]))
    with pytest.raises(KeyError, match="no primitive named 'nope'"):
        small_set["nope"]
    assert "rest" in small_set and "nope" not in small_set
    assert [t.name for t in small_set.trims] == ["rest", "cruise_x_fast"]
    assert SolveReport("Solve_Succeeded", 3, 1.0, 0.1, 1e-5).success
    assert not SolveReport("Infeasible_Problem_Detected", 3, 1.0, 0.1, 1e-5).success
    np.testing.assert_allclose(p.end_state, [1.0, 0.0, 0.5, 0.0], atol=EXACT_TOL)
    assert p.full_state.shape == (p.samples, 8)


def test_free_end_sets_skip_only_the_maneuvers_end_shape_check(
    small_set: PrimitiveSet, params: BallbotParams, model: Ballbot3D
) -> None:
    # a lean shape-consistent with a free end is accepted, a leaning trim is not
    maneuver = _replace(small_set, "start_x_fast", **_lean_at_end(small_set["start_x_fast"]))
    lines = validate_primitive_set(maneuver, params, model=model, trim_ends=False)
    assert not any("not zero at the ends" in line for line in lines), lines
    trim = small_set.trims[0]
    leaning = trim.shape.copy()
    leaning[:, 1] = 1e-3
    broken = _replace(small_set, trim.name, shape=leaning)
    lines = validate_primitive_set(broken, params, model=model, trim_ends=False)
    assert any("not zero at the ends" in line and f"'{trim.name}'" in line for line in lines), lines
