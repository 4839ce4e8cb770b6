"""The Policy value type: the tracking law, interpolation, turns and translations, composition data."""

from __future__ import annotations

import dataclasses
import pickle
import tracemalloc

import numpy as np
import pytest

from ballbotnav.control.tracking import (
    design_tracking_law,
    lean_quarter_turn,
    linearize_reduced,
)
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.policies.composition import JunctionData
from ballbotnav.policies.policy import (
    Policy,
    PolicySet,
    scaled_policies,
    turn_accelerations,
    turn_gains,
    turn_leans,
    turn_shape_states,
    turn_shapes,
    turn_states,
)
from ballbotnav.policies.settings import PolicyConfig
from ballbotnav.policies.synthesis import trim_law
from ballbotnav.policies.trim_domain import quarter_turn

EXACT = 1e-12
TURN_ATOL = 1e-12
ANISOTROPY_RTOL = 0.02  # I_xx and I_yy differ by 0.9 %: a 90° turn changes the designed gain by about that


def test_lean_reference_is_the_tracking_law(small_policies: PolicySet) -> None:
    policy = small_policies["start_x_slow"]
    rng = np.random.default_rng(0)
    times = rng.uniform(0.0, policy.duration_s, size=25)
    states = rng.normal(scale=0.2, size=(25, 4))
    out = policy.lean_reference(times, states)
    for t, s, lean in zip(times, states, out, strict=True):
        k = np.searchsorted(policy.t, t, side="right") - 1
        w = (t - policy.t[k]) / (policy.t[k + 1] - policy.t[k])
        centre = (1 - w) * policy.center[k] + w * policy.center[k + 1]
        gain = (1 - w) * policy.gain[k] + w * policy.gain[k + 1]
        feedforward = (1 - w) * policy.lean[k] + w * policy.lean[k + 1]
        np.testing.assert_allclose(lean, feedforward + gain @ (centre - s), atol=EXACT)
    # a scalar time for a batch, a single state, and clamping outside [0, t_f]
    np.testing.assert_allclose(policy.lean_reference(1.0, states[:3]), [policy.lean_reference(1.0, s) for s in states[:3]])
    np.testing.assert_allclose(policy.lean_reference(-5.0, states[0]), policy.lean_reference(0.0, states[0]))
    np.testing.assert_allclose(
        policy.lean_reference(policy.duration_s + 3.0, states[0]), policy.lean_reference(policy.duration_s, states[0])
    )


def test_zero_error_gives_the_feedforward(small_policies: PolicySet) -> None:
    policy = small_policies["move_x1"]
    np.testing.assert_allclose(policy.lean_reference(policy.t, policy.center), policy.lean, atol=EXACT)


@pytest.mark.parametrize("turns", [0, 1, 2, 3])
def test_placed_policy_is_the_turned_and_moved_law(small_policies: PolicySet, turns: int) -> None:
    policy = small_policies["turn_left_slow"]
    origin = np.array([1.5, -2.0])
    placed = policy.placed(turns, origin)
    rng = np.random.default_rng(turns)
    times = rng.uniform(0.0, policy.duration_s, size=30)
    states = policy.sample(times).center + rng.normal(scale=0.1, size=(30, 4))
    moved = turn_states(states, turns) + np.r_[origin, 0.0, 0.0]
    # the placed law answers the turned, moved state with the turned lean
    np.testing.assert_allclose(
        placed.lean_reference(times, moved), turn_leans(policy.lean_reference(times, states), turns), atol=1e-12
    )
    # and measures it with the same levels
    np.testing.assert_allclose(placed.levels(times, moved), policy.levels(times, states), rtol=1e-10)
    np.testing.assert_allclose(placed.levels(times, moved, outer=True), policy.levels(times, states, outer=True),
                               rtol=1e-10)
    np.testing.assert_allclose(placed.center[0], np.r_[origin, turn_states(policy.center[0], turns)[2:]])


def test_four_quarter_turns_are_the_identity(small_policies: PolicySet) -> None:
    policy = small_policies["turn_left_slow"]
    turned = policy
    for _ in range(4):
        turned = turned.placed(1)
    for name in ("center", "gain", "lean", "domain_P", "outer_P", "shape", "acceleration"):
        np.testing.assert_allclose(getattr(turned, name), getattr(policy, name), atol=TURN_ATOL)


def test_turn_functions_compose() -> None:
    rng = np.random.default_rng(3)
    gain, states, leans = rng.normal(size=(2, 4)), rng.normal(size=(5, 4)), rng.normal(size=(5, 2))
    shape = rng.normal(size=(4, 4))
    shape = shape @ shape.T + np.eye(4)
    for k1 in range(4):
        for k2 in range(4):
            np.testing.assert_allclose(turn_gains(turn_gains(gain, k1), k2), turn_gains(gain, k1 + k2), atol=TURN_ATOL)
            np.testing.assert_allclose(turn_shapes(turn_shapes(shape, k1), k2), turn_shapes(shape, k1 + k2),
                                       atol=TURN_ATOL)
    # K' R e = Rl K e for every e
    for k in range(4):
        np.testing.assert_allclose(turn_gains(gain, k) @ (quarter_turn(k) @ states.T),
                                   lean_quarter_turn(k) @ gain @ states.T, atol=TURN_ATOL)
    np.testing.assert_allclose(turn_shape_states(np.r_[leans[0], leans[1]], 1), np.r_[turn_leans(leans[0], 1),
                                                                                    turn_leans(leans[1], 1)])
    np.testing.assert_allclose(turn_accelerations([1.0, 0.0], 1), [0.0, 1.0], atol=TURN_ATOL)


def _turned_primitive_law(policy: Policy, primitive, turns: int, params, config: PolicyConfig) -> np.ndarray:  # noqa: ANN001
    """Gains designed directly on the turned primitive (not by turning the gains)."""
    model = Ballbot3D(params)
    x = primitive.full_state
    xdot = primitive.full_state_derivative
    x_turned = np.hstack([turn_states(x[:, :4], turns), turn_shape_states(x[:, 4:], turns)])
    xdot_turned = np.hstack([turn_states(xdot[:, :4], turns), turn_shape_states(xdot[:, 4:], turns)])
    a, b = linearize_reduced(model, x_turned, xdot_turned)
    law = trim_law(model, config.tracking)
    pins = (law.gain, law.riccati)
    return design_tracking_law(primitive.t, a, b, config.tracking, pins, pins).gain


def test_turned_gains_match_a_design_on_the_turned_primitive(small_policies, small_primitives, params) -> None:  # noqa: ANN001
    """The 3D model is symmetric under 180° turns; a 90° turn swaps I_xx and I_yy (0.9 % apart)."""
    name = "turn_left_slow"
    policy, primitive = small_policies[name], small_primitives[name]
    config = PolicyConfig()
    for turns, rtol in ((2, 1e-9), (1, ANISOTROPY_RTOL)):
        direct = _turned_primitive_law(policy, primitive, turns, params, config)
        scale = np.abs(policy.gain).max()
        assert np.abs(direct - turn_gains(policy.gain, turns)).max() <= rtol * scale


def test_domains_and_junction_data(small_policies: PolicySet) -> None:
    policy = small_policies["move_x1"]
    start, goal = policy.start_domain, policy.goal_domain
    np.testing.assert_array_equal(start.shape, policy.domain_P[0])
    np.testing.assert_array_equal(goal.center, policy.center[-1])
    junction = policy.junction_data()
    assert isinstance(junction, JunctionData)
    np.testing.assert_array_equal(junction.start_gain, policy.gain[0])
    np.testing.assert_array_equal(junction.end_gain, policy.gain[-1])
    np.testing.assert_array_equal(junction.end_shape, policy.shape[-1])
    np.testing.assert_array_equal(junction.start_acceleration, policy.acceleration[0])
    assert policy.outer_domain(3).volume > policy.domain(3).volume


def test_scaling_resizes_every_domain(small_policies: PolicySet) -> None:
    bigger = small_policies.rescaled(2.0 * small_policies.domain_scale_m)
    assert bigger.domain_scale_m == pytest.approx(2.0 * small_policies.domain_scale_m)
    for old, new in zip(small_policies, bigger, strict=True):
        np.testing.assert_allclose(new.domain_P, old.domain_P / 4.0, rtol=EXACT)
        np.testing.assert_allclose(new.outer_P, old.outer_P / 4.0, rtol=EXACT)
        np.testing.assert_array_equal(new.gain, old.gain)
    trim = bigger.trim_domain(np.zeros(4))
    np.testing.assert_allclose(trim.project([0, 1]).radii, [bigger.domain_scale_m] * 2, rtol=1e-12)
    with pytest.raises(ValueError, match="scale factor"):
        small_policies["rest"].scaled(0.0)


def test_batched_scaling_equals_one_policy_at_a_time(small_policies: PolicySet) -> None:
    factors = [0.5, 1.0, 3.0]
    names = [[f"{p.name}@{f}" for p in small_policies] for f in factors]
    blocks = scaled_policies(small_policies.policies, factors, names)
    assert len(blocks) == len(factors)
    for factor, block, row in zip(factors, blocks, names, strict=True):
        for old, new, name in zip(small_policies, block, row, strict=True):
            one = old.scaled(factor, name=name)
            assert new.name == one.name == name
            np.testing.assert_array_equal(new.domain_P, one.domain_P)
            np.testing.assert_array_equal(new.outer_P, one.outer_P)
            np.testing.assert_array_equal(new.domain_P, old.domain_P / factor**2)  # independently of Policy.scaled
            assert not new.domain_P.flags.writeable and not new.outer_P.flags.writeable
            assert new.gain is old.gain and new.t is old.t
    unnamed = scaled_policies(small_policies.policies, [2.0])[0]
    assert [p.name for p in unnamed] == list(small_policies.names)
    with pytest.raises(ValueError, match="scale factor"):
        scaled_policies(small_policies.policies, [1.0, -1.0])
    with pytest.raises(ValueError, match="non-finite"):
        scaled_policies(small_policies.policies, [1e-200])
    with pytest.raises(ValueError, match="names"):
        scaled_policies(small_policies.policies, [1.0], [["rest"]])


def test_batched_scaling_divides_on_first_read_once_for_every_copy(small_policies: PolicySet) -> None:
    factors = [0.25 * (k + 1) for k in range(8)]
    field_bytes = sum(p.domain_P.nbytes for p in small_policies) * len(factors)  # one resized field of every copy
    tracemalloc.start()
    try:
        blocks = scaled_policies(small_policies.policies, factors)
        made, _ = tracemalloc.get_traced_memory()
        first = blocks[3][1].domain_P  # one read divides the field of every copy
        read, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert made < field_bytes / 4  # nothing divided before a read (``plan`` reads none)
    assert read - made >= field_bytes
    again = blocks[5][2].domain_P  # another copy's field: a view into the same array, no new division
    assert np.shares_memory(first.base, again) and blocks[3][1].domain_P is first
    np.testing.assert_array_equal(again, small_policies.policies[2].domain_P / factors[5] ** 2)


def test_a_rescaled_policy_pickles_its_own_domains_not_every_copy(small_policies: PolicySet) -> None:
    blocks = scaled_policies(small_policies.policies, [0.5 * (k + 1) for k in range(10)])
    policy = blocks[4][1]
    alone = len(pickle.dumps(small_policies.policies[1]))
    restored = pickle.loads(pickle.dumps(policy))
    assert len(pickle.dumps(policy)) < 2 * alone  # not the other 10 x P copies' domains
    np.testing.assert_array_equal(restored.domain_P, policy.domain_P)
    np.testing.assert_array_equal(restored.outer_P, policy.outer_P)
    assert restored.name == policy.name and restored.duration_s == policy.duration_s


def test_policy_copies_writable_arrays_and_shares_read_only_ones(small_policies: PolicySet) -> None:
    policy = small_policies["move_x1"]
    writable = policy.gain.copy()
    frozen = policy.lean.copy()
    frozen.setflags(write=False)
    made = dataclasses.replace(policy, gain=writable, lean=frozen)
    writable[0, 0, 0] += 1.0  # the caller's array changes; the policy's copy does not
    assert made.gain[0, 0, 0] == policy.gain[0, 0, 0] and not made.gain.flags.writeable
    assert np.shares_memory(made.lean, frozen) and not made.lean.flags.writeable


def test_policy_set_access_and_validation(small_policies: PolicySet) -> None:
    assert small_policies.names[0] == "rest"
    assert "move_x1" in small_policies and "fly" not in small_policies
    assert [p.name for p in small_policies.trims] == ["rest", "cruise_x_slow"]
    assert small_policies.subset(["move_x1", "rest"]).names == ("move_x1", "rest")
    with pytest.raises(KeyError, match="no policy named 'fly'"):
        small_policies["fly"]
    with pytest.raises(ValueError, match="unique"):
        dataclasses.replace(small_policies, policies=small_policies.policies + (small_policies["rest"],))
    with pytest.raises(ValueError, match="goal_ratio"):
        dataclasses.replace(small_policies, goal_ratio=1.0)


def test_policy_validates_its_arrays(small_policies: PolicySet) -> None:
    policy = small_policies["rest"]
    with pytest.raises(ValueError, match="gain must have shape"):
        dataclasses.replace(policy, gain=policy.gain[:-1])
    with pytest.raises(ValueError, match="non-finite"):
        dataclasses.replace(policy, lean=np.full_like(policy.lean, np.nan))
    with pytest.raises(ValueError, match="start at 0"):
        dataclasses.replace(policy, t=policy.t + 1.0)
    assert not policy.gain.flags.writeable
