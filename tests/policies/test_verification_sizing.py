"""Domain sizing on synthetic trials whose passing window is known."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.policies.sizing import (
    SizingBounds,
    ladder,
    largest_passing_scale,
    rung_scales,
    same_scale,
)

BOUNDS = SizingBounds(min_scale_m=0.02, max_scale_m=1.0, factor=2.0, steps=4)


class Window:
    """Trials that pass on [low, high] (full) and on [low, high * screen_slack] (screening)."""

    def __init__(self, low: float, high: float, screen_slack: float = 1.0) -> None:
        self.low, self.high, self.slack = low, high, screen_slack
        self.calls: list[tuple[float, bool]] = []

    def __call__(self, scale: float, screen: bool) -> bool:
        self.calls.append((scale, screen))
        top = self.high * (self.slack if screen else 1.0)
        return self.low <= scale <= top


@pytest.mark.parametrize("start", [0.05, 0.15, 0.4, 0.9])
def test_finds_the_top_of_the_window_within_the_resolution(start: float) -> None:
    trial = Window(0.1, 0.33)
    scale = largest_passing_scale(trial, start, BOUNDS)
    assert scale is not None
    assert 0.33 / BOUNDS.resolution <= scale <= 0.33
    assert trial.calls[-1] == (scale, False)  # the answer is the last full trial
    assert len(trial.calls) <= 12


def test_a_pass_at_the_maximum_is_final() -> None:
    trial = Window(0.01, 5.0)
    assert largest_passing_scale(trial, 0.15, BOUNDS) == pytest.approx(1.0)
    assert [c for c in trial.calls if not c[1]] == [(1.0, False)]


def test_nothing_passes() -> None:
    trial = Window(2.0, 3.0)
    assert largest_passing_scale(trial, 0.15, BOUNDS) is None
    assert trial.calls[-1] == (BOUNDS.min_scale_m, False)


def test_only_the_minimum_passes() -> None:
    trial = Window(0.0, 0.025)
    assert largest_passing_scale(trial, 0.15, BOUNDS) == pytest.approx(BOUNDS.min_scale_m)


def test_optimistic_screening_is_corrected_by_full_trials() -> None:
    trial = Window(0.05, 0.3, screen_slack=1.15)
    scale = largest_passing_scale(trial, 0.15, BOUNDS)
    assert scale is not None and scale <= 0.3
    assert scale >= 0.3 / BOUNDS.resolution**2
    full = [c for c in trial.calls if not c[1]]
    assert all(not trial(s, False) for s, _ in full[:-1])


def test_without_screening_a_screened_pass_is_final() -> None:
    bounds = SizingBounds(min_scale_m=0.02, max_scale_m=1.0, factor=2.0, steps=3, screening=False)
    trial = Window(0.1, 0.5)
    scale = largest_passing_scale(trial, 0.15, bounds)
    assert 0.5 / bounds.resolution <= scale <= 0.5
    assert all(screen for _, screen in trial.calls)


@given(
    low=st.floats(0.02, 0.2),
    width=st.floats(1.3, 20.0),
    start=st.floats(0.01, 2.0),
)
def test_any_window_wider_than_the_bracket_is_found(low: float, width: float, start: float) -> None:
    high = min(low * width, 1.0)
    trial = Window(low, high)
    scale = largest_passing_scale(trial, start, BOUNDS)
    if scale is None:  # the bracket stepped over a narrow window: only possible below one factor
        assert high / low < BOUNDS.factor
        return
    assert low <= scale <= high
    assert scale >= high / BOUNDS.resolution or same_scale(scale, BOUNDS.max_scale_m) or high / low < BOUNDS.factor


def test_bounds_validation() -> None:
    with pytest.raises(ValueError, match="min_scale_m"):
        SizingBounds(min_scale_m=1.0, max_scale_m=0.5, factor=2.0, steps=2)
    with pytest.raises(ValueError, match="factor"):
        SizingBounds(min_scale_m=0.1, max_scale_m=0.5, factor=1.0, steps=2)
    assert BOUNDS.resolution == pytest.approx(2.0 ** (1 / 16))


GOAL_RATIO = 0.8
RATIO_TOL = 1e-9


@pytest.mark.parametrize("high", [0.33, 0.7, 5.0])
def test_ladder_climbs_to_the_top_and_verifies_every_rung(high: float) -> None:
    trial = Window(0.1, high)
    rungs = ladder(trial, 0.15, GOAL_RATIO, BOUNDS, known={0.15: True})
    scales = [scale for scale, _ in rungs]
    top = min(high, BOUNDS.max_scale_m)
    assert top / BOUNDS.resolution <= scales[0] <= top + RATIO_TOL
    assert scales[-1] == 0.15
    ratios = [lower / upper for upper, lower in zip(scales[:-1], scales[1:])]
    assert all(GOAL_RATIO - RATIO_TOL <= r < 1.0 for r in ratios)  # a goal domain fits the next rung's start
    assert max(ratios) - min(ratios) < RATIO_TOL  # evenly spaced: no near-duplicate rung at the base
    assert min(ratios) ** 2 < GOAL_RATIO  # and the fewest rungs: one fewer would leave a gap too wide
    assert all(passed for _, passed in rungs)
    full = [scale for scale, screen in trial.calls if not screen]
    assert len(full) == len(set(round(s, 12) for s in full))  # no full trial twice at one scale
    assert (0.15, False) not in trial.calls  # the base's known result is reused


@pytest.mark.parametrize(("top", "base", "count"), [(0.727, 0.15, 9), (0.15, 0.15, 1), (0.1875, 0.15, 2), (0.19, 0.15, 3)])
def test_rung_scales_are_the_fewest_evenly_spaced(top: float, base: float, count: int) -> None:
    rungs = rung_scales(top, base, GOAL_RATIO)
    assert len(rungs) == count and rungs[0] == pytest.approx(top) and rungs[-1] == base
    assert all(GOAL_RATIO - RATIO_TOL <= b / a < 1.0 for a, b in zip(rungs, rungs[1:]))
    with pytest.raises(ValueError):
        rung_scales(0.1, 0.15, GOAL_RATIO)


def test_ladder_reports_failing_rungs() -> None:
    """Screening more optimistic than full trials: a rung can fail; it is reported, not hidden."""
    trial = Window(0.1, 0.3, screen_slack=1.5)
    rungs = ladder(trial, 0.15, GOAL_RATIO, BOUNDS, known={0.15: True})
    assert rungs[0][0] <= 0.3 + RATIO_TOL and rungs[0][1]
    assert all(passed == (scale <= 0.3 + RATIO_TOL) for scale, passed in rungs)


def test_ladder_without_room_is_the_base() -> None:
    trial = Window(0.1, 0.33)
    capped = SizingBounds(min_scale_m=0.02, max_scale_m=0.15, factor=2.0, steps=4)
    assert ladder(trial, 0.15, GOAL_RATIO, capped, known={0.15: True}) == [(0.15, True)]
    with pytest.raises(ValueError):
        ladder(trial, 0.15, 1.0, BOUNDS)


@pytest.mark.parametrize("low", [0.02, 0.06, 0.11, 0.149])
def test_ladder_descends_to_the_smallest_passing_scale(low: float) -> None:
    """Below the base the window's lower edge is found like the upper one, and the rungs down to it are spaced alike."""
    trial = Window(low, 0.33)
    floor = 0.04
    rungs = ladder(trial, 0.15, GOAL_RATIO, BOUNDS, known={0.15: True}, floor=floor)
    scales = [scale for scale, _ in rungs]
    assert scales == sorted(scales, reverse=True) and 0.15 in scales
    bottom = scales[-1]
    edge = max(low, floor)
    assert edge - RATIO_TOL <= bottom <= max(edge * BOUNDS.resolution, 0.15) + RATIO_TOL  # within one resolution step
    below = scales[scales.index(0.15):]
    ratios = [lower / upper for upper, lower in zip(below[:-1], below[1:])]
    assert all(GOAL_RATIO - RATIO_TOL <= r < 1.0 for r in ratios)
    assert all(passed for _, passed in rungs)
    full = [scale for scale, screen in trial.calls if not screen]
    assert len(full) == len(set(round(s, 12) for s in full))


def test_ladder_without_a_floor_below_the_base_does_not_descend() -> None:
    trial = Window(0.02, 0.33)
    for floor in (None, 0.15, 0.2):
        rungs = ladder(trial, 0.15, GOAL_RATIO, BOUNDS, known={0.15: True}, floor=floor)
        assert rungs[-1] == (0.15, True)
    assert all(scale >= 0.15 - RATIO_TOL for scale, _ in trial.calls)
