"""Domain sizing: the largest common trim-domain scale at which a trial passes.

The search only sees a trial function ``trial(scale, screen) -> passed``; the
verification stage supplies one that simulates every policy
(:mod:`ballbotnav.policies.verification`). A *screening* trial
(``screen=True``) may use fewer samples and stop at the first failure; a
*full* trial uses every sample. Only a full pass counts.

A scale can fail for being too large (lean limit, nonlinearity) or too small
(sensor noise and the nominal tracking error do not shrink with the domains),
so the passing scales form a window. :func:`largest_passing_scale`:

1. screens ``start · f^k`` upwards (up to the maximum) until a scale fails
   after one passed; if none passes (the start and everything above it
   fail), ``start / f^k`` downwards until one passes;
2. bisects the bracket between the largest screened pass and the failure
   above it geometrically, ``steps`` times, down to the ratio
   ``f^(1 / 2^steps)``;
3. runs full trials from the result downwards in steps of that ratio until
   one passes (fewer samples can miss a failure; each failing full trial
   stops at its first failure, so this is cheap).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

Trial = Callable[[float, bool], bool]
"""``trial(scale_m, screen) -> passed``."""

SCALE_RTOL = 1e-9
"""Two scales this close (relative) are the same scale."""


@dataclasses.dataclass(frozen=True)
class SizingBounds:
    """Where and how finely to search.

    Attributes
    ----------
    min_scale_m, max_scale_m : float
        Bounds of the scale (m).
    factor : float
        Step between scales while bracketing (> 1).
    steps : int
        Bisection steps once bracketed.
    screening : bool
        Whether screening trials differ from full ones (if not, a screened
        pass is final).
    """

    min_scale_m: float
    max_scale_m: float
    factor: float
    steps: int
    screening: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.min_scale_m <= self.max_scale_m:
            raise ValueError(f"need 0 < min_scale_m <= max_scale_m, got {self.min_scale_m}, {self.max_scale_m}")
        if not self.factor > 1.0:
            raise ValueError(f"bracketing factor must be > 1, got {self.factor}")
        if self.steps < 0:
            raise ValueError(f"bisection steps must be >= 0, got {self.steps}")

    @property
    def resolution(self) -> float:
        """Ratio between neighbouring scales after bisection, ``factor^(1 / 2^steps)``."""
        return self.factor ** (0.5**self.steps)


def same_scale(a: float, b: float) -> bool:
    """Whether two scales are equal up to :data:`SCALE_RTOL`."""
    return abs(a - b) <= SCALE_RTOL * max(abs(a), abs(b))


def largest_passing_scale(trial: Trial, start: float, bounds: SizingBounds) -> float | None:
    """The largest scale found whose full trial passes, or None if the minimum fails.

    Parameters
    ----------
    trial
        ``trial(scale, screen) -> passed``.
    start
        First scale to screen (clipped to the bounds).
    bounds
        Scale bounds, bracketing factor, bisection steps.

    Returns
    -------
    float or None
        A scale whose full trial passed (the last full trial run is at this
        scale), or None if the full trial at the minimum scale failed.
    """
    lo = bounds.min_scale_m
    scale = min(max(float(start), lo), bounds.max_scale_m)
    found = _screened(lambda s: trial(s, True), scale, bounds)
    if found is None or same_scale(found, lo):
        return lo if trial(lo, False) else None
    if not bounds.screening:
        return found
    passed = _first_full_pass(trial, found, lo, lambda scale: max(scale / bounds.resolution, lo))
    if passed is not None:
        return passed
    return lo if trial(lo, False) else None


def _first_full_pass(trial: Trial, start: float, stop: float, step: Callable[[float], float]) -> float | None:
    """Full trials from ``start`` on towards ``stop`` (``step`` gives the next scale): the first that passes.

    None if none passes before ``stop`` (which is not tried).
    """
    candidate = start
    while not same_scale(candidate, stop):
        if trial(candidate, False):
            return candidate
        candidate = step(candidate)
    return None


def _screened(screen: Callable[[float], bool], start: float, bounds: SizingBounds) -> float | None:
    """Largest screened pass, bracketed and bisected; None if nothing passes above the minimum."""
    lo, hi, factor = bounds.min_scale_m, bounds.max_scale_m, bounds.factor
    lower: float | None = None
    upper: float | None = None
    candidate = start
    while True:  # upwards: until a failure after a pass (or the maximum)
        if screen(candidate):
            lower = candidate
        elif lower is not None:
            upper = candidate
            break
        if same_scale(candidate, hi):
            break
        candidate = min(candidate * factor, hi)
    candidate = start
    if lower is None:
        upper = start
    while lower is None:  # nothing passed at or above the start: downwards
        if same_scale(candidate, lo):
            return None
        candidate = max(candidate / factor, lo)
        if same_scale(candidate, lo):
            return lo  # the caller runs the full trial at the minimum
        if screen(candidate):
            lower = candidate
        else:
            upper = candidate
    if upper is not None:
        lower = _bisect(screen, lower, upper, bounds.steps)
    return lower


def _bisect(screen: Callable[[float], bool], passing: float, failing: float, steps: int) -> float:
    """The passing end of the bracket ``[passing, failing]`` (either order) after ``steps`` geometric bisections."""
    for _ in range(steps):
        middle = math.sqrt(passing * failing)
        if screen(middle):
            passing = middle
        else:
            failing = middle
    return passing


LADDER_RTOL = 1e-6
"""A rung within this (relative) of the base scale is the base scale."""


def ladder(
    trial: Trial,
    base: float,
    goal_ratio: float,
    bounds: SizingBounds,
    known: dict[float, bool] | None = None,
    floor: float | None = None,
) -> list[tuple[float, bool]]:
    """The rungs from the largest passing scale above ``base`` down to ``base``, with their full trials.

    The top is found by :func:`largest_passing_scale` on ``[base, bounds.max_scale_m]``
    (started one bracketing factor above ``base``); from it down to ``base``
    the rungs are :func:`rung_scales`: evenly spaced in ratio and never more
    than ``1 / goal_ratio`` apart, so a goal domain of one rung fits the start
    domain of the next smaller one. With a ``floor`` below ``base`` the ladder
    also descends: to the smallest passing scale in ``[floor, base]``
    (:func:`smallest_passing_scale`), with rungs spaced the same way.
    Every rung gets a full trial; no full trial runs twice at one scale.

    Parameters
    ----------
    trial
        ``trial(scale, screen) -> passed``.
    base
        The scale already chosen (the ladder's bottom rung), m.
    goal_ratio
        Ratio between neighbouring rungs, in (0, 1).
    bounds
        Its ``min_scale_m`` is replaced by ``base``; the rest (maximum,
        factor, bisection steps, screening) is used as given.
    known
        Full-trial results already known, by scale (e.g. ``{base: True}``).
    floor
        Smallest scale the descent tries (m); None or not below ``base``: no
        rungs below ``base``.

    Returns
    -------
    list of (float, bool)
        ``(scale, passed)`` per rung, top first (``base`` among them).
    """
    if not 0.0 < goal_ratio < 1.0:
        raise ValueError(f"goal_ratio must lie in (0, 1), got {goal_ratio}")
    results = dict(known or {})

    def once(scale: float, screen: bool) -> bool:
        if screen:
            return trial(scale, True)
        for done, passed in results.items():
            if same_scale(done, scale):
                return passed
        results[scale] = trial(scale, False)
        return results[scale]

    ceiling = max(bounds.max_scale_m, base)
    top = base
    if not same_scale(ceiling, base):
        climb = dataclasses.replace(bounds, min_scale_m=base, max_scale_m=ceiling)
        top = largest_passing_scale(once, min(base * bounds.factor, ceiling), climb) or base
    rungs = rung_scales(top, base, goal_ratio)
    if floor is not None and floor < base and not same_scale(floor, base):
        descent = dataclasses.replace(bounds, min_scale_m=floor, max_scale_m=base)
        bottom = smallest_passing_scale(once, base, descent)
        rungs += rung_scales(base, bottom, goal_ratio)[1:]
    return [(rung, once(rung, False)) for rung in rungs]


def smallest_passing_scale(trial: Trial, base: float, bounds: SizingBounds) -> float:
    """The smallest scale found in ``[bounds.min_scale_m, base]`` whose full trial passes (``base`` itself passes).

    The mirror of :func:`largest_passing_scale` below a passing scale (domains
    too small fail for sensor noise and the nominal tracking error, which do
    not shrink with them): screens ``base / f^k`` downwards until one fails
    (or the minimum), bisects between the smallest screened pass and that
    failure ``steps`` times, then runs full trials from the result upwards in
    steps of the resolution until one passes — at worst ``base``.

    Parameters
    ----------
    trial
        ``trial(scale, screen) -> passed``; ``trial(base, False)`` is known to pass.
    base
        A passing scale (m), the top of the search.
    bounds
        Its ``min_scale_m`` is the floor; factor, steps and screening as in
        :func:`largest_passing_scale` (``max_scale_m`` is not used).
    """
    lo = bounds.min_scale_m
    passed, failed = base, None
    candidate = base
    while failed is None and not same_scale(candidate, lo):
        candidate = max(candidate / bounds.factor, lo)
        if trial(candidate, True):
            passed = candidate
        else:
            failed = candidate
    if failed is not None:
        passed = _bisect(lambda scale: trial(scale, True), passed, failed, bounds.steps)
    if not bounds.screening:
        return passed
    found = _first_full_pass(trial, passed, base, lambda scale: min(scale * bounds.resolution, base))
    return base if found is None else found


def rung_scales(top: float, base: float, goal_ratio: float) -> list[float]:
    """Rungs from ``top`` down to ``base``, evenly spaced in ratio, neighbours at most ``1 / goal_ratio`` apart.

    The fewest rungs that keep every neighbouring ratio within
    ``[goal_ratio, 1]``: ``n = ceil(log(top / base) / log(1 / goal_ratio))``
    steps of the common ratio ``(base / top)^(1 / n)``. The first rung is
    ``top`` and the last is ``base`` exactly.

    Examples
    --------
    >>> [round(s, 3) for s in rung_scales(0.6, 0.15, 0.5)]
    [0.6, 0.3, 0.15]
    """
    if not 0.0 < goal_ratio < 1.0:
        raise ValueError(f"goal_ratio must lie in (0, 1), got {goal_ratio}")
    if not 0.0 < base <= top * (1.0 + LADDER_RTOL):
        raise ValueError(f"rungs need 0 < base <= top, got base {base}, top {top}")
    if same_scale(top, base):
        return [base]
    steps = max(1, math.ceil(math.log(top / base) / math.log(1.0 / goal_ratio) - LADDER_RTOL))
    ratio = (base / top) ** (1.0 / steps)
    return [top * ratio**k for k in range(steps)] + [base]
