"""The policy config sections (``policies``, ``verification``) and the junction tolerance, apart from the code that reads them.

This module imports nothing heavier than numpy, so the whole configuration
(:mod:`ballbotnav.stages.settings`) loads quickly; the modules that do the
work read these classes from here.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Literal

import numpy as np

from ballbotnav.config import MAX_BISECTION_STEPS, MAX_SAMPLES, MAX_WORKERS, setting
from ballbotnav.control.settings import SensorNoise, TrackingConfig
from ballbotnav.types import FloatArray

if TYPE_CHECKING:
    from ballbotnav.policies.policy import SwitchRegion


@dataclasses.dataclass(frozen=True)
class JunctionTolerance:
    """How closely two policies must agree at a junction (a config section)."""

    position: float = setting(1e-6, unit="m", ge=0.0, doc="largest |Δx|, |Δy| at a graceful junction")
    velocity: float = setting(1e-6, unit="m/s", ge=0.0, doc="largest |Δx'|, |Δy'| at a graceful junction")
    acceleration: float = setting(1e-6, unit="m/s^2", ge=0.0, doc="largest |Δx''|, |Δy''| at a graceful junction")
    shape_angle: float = setting(1e-6, unit="rad", ge=0.0, doc="largest |Δroll|, |Δpitch| at a graceful junction")
    shape_rate: float = setting(1e-6, unit="rad/s", ge=0.0, doc="largest |Δroll'|, |Δpitch'| at a graceful junction")
    gain: float = setting(1e-9, ge=0.0, doc="largest entry of |K1(t_f) - K2(0)| (entries in rad/m and rad s/m)")
    containment: float = setting(1e-9, ge=0.0, doc="slack on the start-domain level in the test G1 ⊂ S2")

    def vector(self) -> FloatArray:
        """(10,) per-component tolerance in the order of :data:`JUNCTION_COLUMNS`."""
        return np.repeat(
            [self.position, self.velocity, self.acceleration, self.shape_angle, self.shape_rate], 2
        ).astype(float)


@dataclasses.dataclass(frozen=True)
class DomainConfig:
    """Sizes of the policy domains (part of the ``policies`` config section)."""

    scale_m: float = setting(
        0.15, unit="m", gt=0.0, doc="trim-domain position radius (verification starts its sizing here)"
    )
    goal_ratio: float = setting(
        0.8, gt=0.0, lt=1.0, doc="goal domain = end trim's domain scaled by this"
    )
    outer_ratio: float = setting(1.3, ge=1.0, doc="D'(t) = D(t) scaled by this")


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """Configuration of the ``synthesize-policies`` stage (the ``policies`` config section)."""

    tracking: TrackingConfig = setting(TrackingConfig(), doc="time-varying LQR tracking law")
    domains: DomainConfig = setting(DomainConfig(), doc="trim domains, goal and outer domains")


@dataclasses.dataclass(frozen=True)
class SwitchSampling:
    """The switch family of a sample set: where the robot may be when a policy takes over discretely.

    Attributes
    ----------
    count : int
        Switch samples per orientation besides the 8 axis points of the switch region (0: no family).
    ratio : float
        The switch region's position part is the start domain shrunk by this ratio (0, 1].
    lean_rad, lean_rate_rad_s : float
        Half-widths of the shape box: roll and pitch within ``±lean_rad`` of the
        plan's initial lean, their rates within ``±lean_rate_rad_s``.
    """

    count: int = 0
    ratio: float = 1.0
    lean_rad: float = 0.0
    lean_rate_rad_s: float = 0.0


AXIS_SAMPLES = 8
"""Ends of the principal axes of a 4D start domain, always sampled."""


@dataclasses.dataclass(frozen=True)
class VerificationConfig:
    """Configuration of the ``verify`` stage (the ``verification`` config section)."""

    surface_samples: int = setting(
        92, le=MAX_SAMPLES, ge=0, doc="uniform samples on the start domain's surface, besides its 8 axis points"
    )
    interior_samples: int = setting(20, le=MAX_SAMPLES, ge=0, doc="uniform samples inside the start domain")
    seed: int = setting(0, ge=0, doc="master seed of samples, perturbations and sensor noise")
    noise: SensorNoise = setting(
        SensorNoise(position_std=(0.001, 0.001, 0.005, 0.005), shape_std=(0.0005, 0.0005, 0.002, 0.002)),
        doc="sensor noise seen by both loops",
    )
    lean_offset_deg: float = setting(
        0.2, unit="deg", ge=0.0, doc="initial roll and pitch perturbed uniformly within ± this"
    )
    lean_rate_offset_deg_s: float = setting(
        0.5, unit="deg/s", ge=0.0, doc="initial roll and pitch rates perturbed uniformly within ± this"
    )
    initial_lean: Literal["tracking", "planned"] = setting(
        "tracking",
        doc="initial lean: the planned lean plus the tracking law's correction at the sample ('tracking', "
        "as after a graceful handover) or the planned lean alone",
    )
    switch_samples: int = setting(
        48, ge=0,
        doc="switch samples per policy and orientation besides their 8 axis points: states a policy can be "
        "switched into discretely (after balancing or a push) — position in the start domain shrunk by "
        "switch_ratio, lean at the plan's within the switch box; 0: no switch family",
    )
    switch_ratio: float = setting(
        0.25, gt=0.0, le=1.0, doc="position part of the switch region: the start domain shrunk by this ratio"
    )
    switch_lean_deg: float = setting(
        0.2, unit="deg", ge=0.0, doc="switch box: roll and pitch within ± this of the plan's initial lean"
    )
    switch_lean_rate_deg_s: float = setting(
        0.75, unit="deg/s", ge=0.0, doc="switch box: roll and pitch rates within ± this of the plan's"
    )
    plant_friction: bool = setting(False, doc="simulate ball friction (compensated by the balancing loop)")
    jit: bool = setting(True, doc="JIT-compile the closed-loop step with the system C compiler if there is one")
    min_scale_m: float = setting(0.02, unit="m", gt=0.0, doc="smallest trim-domain scale tried")
    max_scale_m: float = setting(
        0.15, unit="m", gt=0.0, doc="largest trim-domain scale tried (larger domains leave fewer instances near obstacles)"
    )
    bracket_factor: float = setting(2.0, gt=1.0, doc="step between scales while bracketing")
    bisection_steps: int = setting(
        4, le=MAX_BISECTION_STEPS, ge=0, doc="bisection steps once the largest scale is bracketed"
    )
    screening_samples: int = setting(
        32, le=MAX_SAMPLES, ge=0,
        doc="samples per policy and orientation (the first ones) in the search's screening trials; 0: all",
    )
    quarter_turn: bool = setting(
        True,
        doc="also verify every policy turned by 90° (roll and pitch inertias differ; 180° and 270° mirror 0° and 90°)",
    )
    size_domains: bool = setting(True, doc="search the largest scale; false: verify at the policies' scale only")
    ladder: bool = setting(
        True,
        doc="after verifying at the chosen scale, search the largest scale that verifies (up to ladder_max_scale_m) "
        "and the smallest (down to ladder_min_scale_m), and verify every rung between them, evenly spaced and at "
        "most 1/goal_ratio apart",
    )
    ladder_max_scale_m: float = setting(1.0, unit="m", gt=0.0, doc="largest scale the ladder search tries")
    ladder_min_scale_m: float = setting(
        0.05, unit="m", gt=0.0,
        doc="smallest scale the ladder search tries below the chosen scale (small domains fit near obstacles); "
        "at or above the chosen scale: no rungs below it",
    )
    workers: int = setting(2, le=MAX_WORKERS, ge=1, doc="local worker processes (1: run in this process)")

    def __post_init__(self) -> None:
        if self.min_scale_m > self.max_scale_m:
            raise ValueError(
                f"min_scale_m = {self.min_scale_m:g} must not exceed max_scale_m = {self.max_scale_m:g}"
            )
        if AXIS_SAMPLES + self.surface_samples + self.interior_samples < 1:
            raise ValueError("verification needs at least one sample")

    @property
    def orientations(self) -> tuple[int, ...]:
        """Quarter turns each policy is verified in."""
        return (0, 1) if self.quarter_turn else (0,)

    @property
    def samples_per_orientation(self) -> int:
        """Samples per policy and orientation: axis, surface and interior points; switch axis and other points."""
        switch = AXIS_SAMPLES + self.switch_samples if self.switch_samples > 0 else 0
        return AXIS_SAMPLES + self.surface_samples + self.interior_samples + switch

    @property
    def switch_region(self) -> SwitchRegion | None:
        """The switch region a passing verification certifies (None without a switch family)."""
        if self.switch_samples <= 0:
            return None
        from ballbotnav.policies.policy import (
            SwitchRegion,  # the policy module is heavier than a config needs
        )

        return SwitchRegion(
            ratio=self.switch_ratio,
            lean_rad=math.radians(self.switch_lean_deg),
            lean_rate_rad_s=math.radians(self.switch_lean_rate_deg_s),
        )

    @property
    def switch_sampling(self) -> SwitchSampling:
        """The switch family of every policy's samples."""
        return SwitchSampling(
            count=self.switch_samples,
            ratio=self.switch_ratio,
            lean_rad=math.radians(self.switch_lean_deg),
            lean_rate_rad_s=math.radians(self.switch_lean_rate_deg_s),
        )

    @property
    def samples_per_policy(self) -> int:
        """Samples per policy over all its orientations."""
        return self.samples_per_orientation * len(self.orientations)


