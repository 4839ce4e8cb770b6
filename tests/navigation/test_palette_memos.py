"""Memos keyed by palette: templates, margin levels and assembled unturned runs never answer for another palette.

Each test asks the memo about one palette, then about another one that a memo
keyed by anything but the palette object (its names, its length, the spacing)
would confuse with it, and compares both answers with a computation that
bypasses the memo.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ballbotnav.library import instantiation
from ballbotnav.library.footprint import Footprints
from ballbotnav.library.templates import TURNS, PaletteTemplates
from ballbotnav.policies.policy import PolicySet

D_M = 0.5
"""The default palette's grid step d (m)."""
REGULAR_M = D_M / 4
"""The last regular grid of three: the margin grids follow it."""
EIGHTH_BRIDGES = ("bridge_x_eighth", "bridge_diag_eighth")
"""Without these the default palette has no margin grid (see tests/navigation/test_margin_grid.py)."""
RESOLUTION_M = 0.05
PHASE = (0.25, 0.5)


def _assert_same_templates(got: PaletteTemplates, expected: PaletteTemplates) -> None:
    for field in dataclasses.fields(PaletteTemplates):
        a, b = getattr(got, field.name), getattr(expected, field.name)
        if isinstance(b, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=field.name)
        else:
            assert a == b, field.name


def test_templates_are_memoised_per_palette_object(lab_policies: PolicySet) -> None:
    """Same palette: the same object; a palette with the same names and other domains: its own templates."""
    first = PaletteTemplates.from_policies(lab_policies)
    assert PaletteTemplates.from_policies(lab_policies) is first
    _assert_same_templates(first, PaletteTemplates._computed(lab_policies))
    larger = lab_policies.rescaled(2.0 * lab_policies.domain_scale_m)
    assert larger.names == lab_policies.names
    other = PaletteTemplates.from_policies(larger)
    assert other is not first
    _assert_same_templates(other, PaletteTemplates._computed(larger))
    assert not np.array_equal(other.start_shape, first.start_shape)
    assert not first.start_shape.flags.writeable


def test_margin_levels_are_memoised_per_palette_and_spacing(lab_policies: PolicySet) -> None:
    """A palette without the d/8 bridges has no margin grid, whatever was asked for the full palette before."""
    levels = instantiation._margin_levels(lab_policies, REGULAR_M)
    assert len(levels) == 2
    levels.append(np.zeros(0, dtype=np.int64))  # the caller's list: the memo keeps its own
    again = instantiation._margin_levels(lab_policies, REGULAR_M)
    assert len(again) == 2 and not again[0].flags.writeable
    for got, expected in zip(again, instantiation._margin_levels_of(lab_policies, REGULAR_M)):
        np.testing.assert_array_equal(got, expected)
    no_eighths = lab_policies.subset([n for n in lab_policies.names if n not in EIGHTH_BRIDGES])
    assert instantiation._margin_levels(no_eighths, REGULAR_M) == []
    assert instantiation._margin_levels(lab_policies, D_M) == []  # one grid: no margin grid


def test_unturned_runs_of_another_policy_set_are_its_own(lab_policies: PolicySet) -> None:
    """The assembled runs are memoised per phase and policy tuple: another tuple gets its own runs."""
    footprints = Footprints(lab_policies, "outer")
    every = np.arange(len(lab_policies))
    some, others = every[::3], every[1::3]
    first = footprints.unturned_runs(RESOLUTION_M, [PHASE], some)[0]
    assert footprints.unturned_runs(RESOLUTION_M, [PHASE], some)[0] is first
    for chosen in (others, some, every):
        got = footprints.unturned_runs(RESOLUTION_M, [PHASE], chosen)[0]
        expected = Footprints(lab_policies, "outer").runs_many(RESOLUTION_M, [PHASE], chosen * TURNS)[0]
        for name in ("template_ids", "row", "col", "length", "offsets"):
            np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)


@pytest.mark.parametrize("finest", [REGULAR_M, REGULAR_M / 2])
def test_margin_levels_follow_the_spacing(lab_policies: PolicySet, finest: float) -> None:
    """Asked at two spacings, the memo answers each as computing it afresh does."""
    got = instantiation._margin_levels(lab_policies, finest)
    expected = instantiation._margin_levels_of(lab_policies, finest)
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        np.testing.assert_array_equal(a, b)
