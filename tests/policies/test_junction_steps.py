"""Feed-forward lean steps at the junctions of a palette, against a pair-by-pair recomputation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ballbotnav.policies.junction_steps import junction_lean_steps
from ballbotnav.policies.policy import PolicySet

PERIOD_S = 0.01
"""The default outer period of the tracking law (s)."""

HANDOVER_STEP_LIMIT_RAD = math.radians(0.05)
"""Issue #7: the lean reference may change by at most 0.05° between the two ticks of a handover."""

FEEDBACK_ALLOWANCE_RAD = math.radians(0.005)
"""What the feedback part may add at a graceful junction (the state moves over one tick)."""

STEP_ATOL = 1e-12
"""Rounding between the vectorised and the pair-by-pair computation (rad)."""

VELOCITY_TOL = 1e-6
"""Velocity match of a junction (m/s), as in the module."""


def _brute_force(policies: PolicySet) -> dict[tuple[str, str, int], float]:
    """Every (first, second, turns) junction and its step, from turned copies of the policies."""
    out = {}
    for first, second, turns in itertools.product(policies, policies, range(4)):
        turned = second.placed(turns)
        if np.abs(turned.start_state[2:] - first.end_state[2:]).max() > VELOCITY_TOL:
            continue
        outgoing = first.sample([first.duration_s - PERIOD_S]).lean[0]
        out[(first.name, second.name, turns)] = float(np.linalg.norm(turned.lean[0] - outgoing))
    return out


def test_steps_match_a_pair_by_pair_recomputation(small_policies: PolicySet) -> None:
    steps = junction_lean_steps(small_policies, PERIOD_S)
    found = {
        (steps.names[i], steps.names[j], int(k)): float(s)
        for i, j, k, s in zip(steps.first, steps.second, steps.turns, steps.step_rad)
    }
    expected = _brute_force(small_policies)
    assert found.keys() == expected.keys()
    for key, value in expected.items():
        assert found[key] == pytest.approx(value, abs=STEP_ATOL), key
    # the turn ends at the cruise turned by 90°: junctions in more than one orientation
    assert {int(k) for k in steps.turns} >= {0, 1, 3}
    assert steps.worst[0] == max(expected.values())


def test_trim_to_trim_junctions_do_not_step(small_policies: PolicySet) -> None:
    steps = junction_lean_steps(small_policies, PERIOD_S)
    trims = {p.name for p in small_policies.trims}
    first, second = np.take(steps.names, steps.first), np.take(steps.names, steps.second)
    both_trims = np.array([a in trims and b in trims for a, b in zip(first, second)])
    assert both_trims.any() and np.all(steps.step_rad[both_trims] == 0.0)


@pytest.mark.slow
def test_default_palette_meets_the_handover_bound_at_every_junction(default_policies: PolicySet) -> None:
    steps = junction_lean_steps(default_policies, PERIOD_S)
    assert len(steps) > len(default_policies)  # every maneuver joins several others
    assert steps.worst[0] <= HANDOVER_STEP_LIMIT_RAD - FEEDBACK_ALLOWANCE_RAD, steps.worst
