"""The palette configuration: which primitives to design and how to plan them.

A palette is a list of :class:`PrimitiveSpec`, each a trim or a maneuver in
the first quadrant, with a displacement of whole grid steps of the distance
parameter d. The default palette (:func:`default_primitive_specs`) has 50
primitives: rest and cruise trims along +x and the diagonal at two speeds,
rest-to-rest moves (straight, diagonal, knight), starts, stops, speed changes,
90° and 45° turns, U-turns and lane changes, and eight *bridging* moves.

**Bridging moves** are short rest-to-rest moves of d/2, d/4, d/8 and d/16
(``divisor`` 2, 4, 8 and 16) along +x and the diagonal. Every other primitive
moves by whole multiples of d, so an instance placed on a refinement grid of
spacing d/2 or d/4 (where the grid refinement of ``instantiate`` puts small
domains near obstacles) could otherwise only ever reach goals on its own
sub-lattice; a bridging move joins the sub-lattices, so every instance can
reach a goal on any of them. The d/8 and d/16 ones serve the margin grids
(spacings d/8 and d/16, rest trims near obstacles only), taking a robot held
there onto the next coarser grid.

Velocities are given in m/s, so a palette is tied to its distance parameter:
the checks in :class:`PaletteConfig` reject a moving trim that does not cover
exactly one grid step and a maneuver that does not start and end at a trim's
velocity (up to a rotation by a multiple of 90°, since the library places
every primitive in four orientations).
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Literal

import numpy as np

from ballbotnav.bounds import BRIDGE_DIVISORS
from ballbotnav.config import (
    MAX_DISTANCE_PARAMETER_M,
    MAX_DURATION_S,
    MAX_LIST_ITEMS,
    MAX_MESH_INTERVALS,
    MAX_RATE_HZ,
    MAX_SAMPLES_PER_INTERVAL,
    MAX_SOLVER_ITERATIONS,
    setting,
)
from ballbotnav.types import FloatArray

VELOCITY_MATCH_TOL = 1e-6
"""Two velocities (m/s) or durations (s) closer than this count as equal."""

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")

_ROTATIONS = tuple(np.linalg.matrix_power(np.array([[0.0, -1.0], [1.0, 0.0]]), k) for k in range(4))
"""Rotation matrices by 0°, 90°, 180°, 270° (exact integers)."""


@dataclasses.dataclass(frozen=True)
class PrimitiveSpec:
    """One primitive of the palette.

    A trim has equal start and end velocities; a rest trim has zero velocity
    and zero steps, a moving trim covers exactly one grid step (its duration
    follows from the speed unless given). A maneuver needs a duration. A
    rest-to-rest maneuver may take its steps on a finer grid of d /
    ``divisor`` (a bridging move between refinement sub-lattices).
    """

    name: str = setting("", doc="unique name (letters, digits, '_'), e.g. 'turn_left_fast'")
    role: Literal["trim", "maneuver"] = setting("maneuver", doc="'trim' (steady state) or 'maneuver'")
    steps: tuple[int, int] = setting((0, 0), ge=0, doc="net displacement [i, j] in grid steps of d")
    start_velocity: tuple[float, float] = setting((0.0, 0.0), unit="m/s", doc="[vx, vy] at the start")
    end_velocity: tuple[float, float] = setting((0.0, 0.0), unit="m/s", doc="[vx, vy] at the end")
    duration_s: float | None = setting(
        None, le=MAX_DURATION_S, unit="s", gt=0.0, doc="length; required for maneuvers, derived for trims if absent"
    )
    divisor: int = setting(
        1, ge=1, le=max(BRIDGE_DIVISORS), doc="steps are of d / divisor (1, 2, 4, 8 or 16; > 1: a rest-to-rest bridging move)"
    )

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ValueError(
                f"primitive name {self.name!r} must start with a letter and use only letters, digits and '_'"
            )
        if self.divisor not in BRIDGE_DIVISORS:
            raise ValueError(f"primitive '{self.name}': divisor {self.divisor} must be one of {list(BRIDGE_DIVISORS)}")
        if self.divisor != 1 and (self.role != "maneuver" or any(self.start_velocity) or any(self.end_velocity)):
            raise ValueError(
                f"primitive '{self.name}': only a rest-to-rest maneuver may use divisor {self.divisor} "
                "(a bridging move between grid refinements)"
            )
        if self.role == "maneuver" and self.duration_s is None:
            raise ValueError(f"primitive '{self.name}': a maneuver needs duration_s")
        if self.role == "trim" and not np.allclose(
            self.start_velocity, self.end_velocity, atol=VELOCITY_MATCH_TOL, rtol=0.0
        ):
            raise ValueError(f"primitive '{self.name}': a trim must have start_velocity == end_velocity")

    @property
    def speed(self) -> float:
        """Trim speed |v| (m/s) (start speed for a maneuver)."""
        return float(np.hypot(*self.start_velocity))


EndConditions = Literal["smooth", "trim", "free"]
"""How a maneuver's ends are pinned (:attr:`PlannerSettings.end_conditions`)."""


@dataclasses.dataclass(frozen=True)
class PlannerSettings:
    """Settings of the optimal shape trajectory planner (direct collocation, IPOPT).

    The cost is ``(1/T) ∫ (w_p |p - p_d|² + w_v |v - v_d|² + w_c |a - a_d|²
    + w_l |lean|² + w_r |lean rate|² + w_a |lean acc.|² + w_j |lean jerk|²
    + w_s |p⁽⁴⁾|²) dt``
    with ``p_d`` the desired nonic (``v``, ``a``: velocity, acceleration).

    The lean-jerk term makes the problem well posed: without it the optimum
    sets the lean at the ends by ever sharper ball "kicks" as the mesh is
    refined (10-25 m/s² for a few hundredths of a second on a 2 s move); with
    it the trajectory converges with the mesh and stays gentle, at the price of
    somewhat more lean on short, aggressive moves.

    End conditions. A trim end (zero lean, lean rate and accelerations) makes
    position, velocity and acceleration continuous at every junction, which is
    what the gracefully-prepares relation asks. It leaves the ball's jerk free,
    and the optimum starts a sharp maneuver with a ball "kick" whose jerk is
    largest right at the junction; the lean reference that reproduces the plan
    (the inverse feed-forward, which follows the torque and so the jerk) then
    changes by up to 0.4° in the first 10 ms outer period, and a junction of two
    maneuvers adds both ends (0.78° on the default palette). ``'smooth'`` (the
    default) makes the ball trajectory C³ (continuous jerk) with zero jerk at
    both ends, like the desired nonic, and the snap term ``w_s |p⁽⁴⁾|²`` sets
    how fast the jerk may build up, independently of the mesh: the largest
    lean-reference step at any junction of the default palette is then 0.03°,
    for ~20 % more peak lean on the fastest move (4.1° instead of 3.5°).
    ``'free'`` pins only the positions and velocities, so the primitives do not
    join gracefully; it exists to measure what graceful composition buys (with
    ``graph.relation: prepares``).
    """

    intervals_per_second: float = setting(
        10.0, le=MAX_RATE_HZ, unit="1/s", gt=0.0, doc="collocation mesh intervals per second of primitive"
    )
    min_intervals: int = setting(16, le=MAX_MESH_INTERVALS, ge=4, doc="fewest mesh intervals of a maneuver")
    interval_multiple: int = setting(
        4, le=MAX_MESH_INTERVALS, ge=1,
        doc="round the mesh size up to a multiple of this, so similar primitives share one NLP",
    )
    samples_per_interval: int = setting(
        16, le=MAX_SAMPLES_PER_INTERVAL, ge=12, doc="stored samples per mesh interval (>= 4x the 3 collocation points)"
    )
    tracking_weight: float = setting(1.0e4, unit="1/m^2", gt=0.0, doc="weight w_p of the position error")
    velocity_tracking_weight: float = setting(
        100.0, unit="s^2/m^2", ge=0.0, doc="weight w_v of the velocity error"
    )
    acceleration_tracking_weight: float = setting(
        0.0, unit="s^4/m^2", ge=0.0, doc="weight w_c of the acceleration error"
    )
    lean_weight: float = setting(0.0, unit="1/rad^2", ge=0.0, doc="weight w_l of the lean (effort)")
    lean_rate_weight: float = setting(1.0, unit="s^2/rad^2", ge=0.0, doc="weight w_r of the lean rate")
    lean_acceleration_weight: float = setting(
        0.1, unit="s^4/rad^2", ge=0.0, doc="weight w_a of the lean acceleration"
    )
    lean_jerk_weight: float = setting(
        0.01, unit="s^6/rad^2", ge=0.0, doc="weight w_j of the lean jerk (keeps accelerations smooth at the ends)"
    )
    end_conditions: EndConditions = setting(
        "smooth",
        doc=(
            "ends of a maneuver: 'smooth' (trim states, and a C3 ball trajectory with zero jerk at the ends), "
            "'trim' (trim states: zero lean, lean rate and accelerations) or 'free' (only position "
            "and velocity fixed; not graceful, for the plain-prepares comparison)"
        ),
    )
    snap_weight: float = setting(
        1.0e-4,
        unit="s^8/m^2",
        ge=0.0,
        doc="weight w_s of the ball (position) snap; sets how gently 'smooth' ends start",
    )
    max_iterations: int = setting(300, le=MAX_SOLVER_ITERATIONS, ge=1, doc="IPOPT iteration limit")
    tolerance: float = setting(1.0e-9, gt=0.0, lt=1.0, doc="IPOPT convergence tolerance")
    max_residual_ratio: float = setting(
        1.0e-3,
        gt=0.0,
        doc="largest dynamic residual on the fine grid, as a fraction of m_b g l, before a design fails",
    )
    expand: bool = setting(False, doc="expand the NLP to SX before solving (slower to build, faster to solve)")
    warm_start: bool = setting(
        False, doc="start each solve from the most similar solved primitive of the same mesh size"
    )

    def mesh_intervals(self, duration_s: float) -> int:
        """Number of mesh intervals for a maneuver of ``duration_s`` seconds."""
        n = max(self.min_intervals, math.ceil(duration_s * self.intervals_per_second - 1e-9))
        return int(self.interval_multiple * math.ceil(n / self.interval_multiple))


def _equal(a: FloatArray, b: FloatArray) -> bool:
    return bool(np.allclose(a, b, atol=VELOCITY_MATCH_TOL, rtol=0.0))


def _default_palette() -> tuple[PrimitiveSpec, ...]:
    slow, fast = 0.25, 0.5
    d = 0.5
    r2 = math.sqrt(0.5)

    def x(v: float) -> tuple[float, float]:
        return (v, 0.0)

    def y(v: float) -> tuple[float, float]:
        return (0.0, v)

    def diag(v: float) -> tuple[float, float]:
        return (v * r2, v * r2)

    zero = (0.0, 0.0)
    m = "maneuver"
    diag_step = d * math.sqrt(2.0)
    specs = [
        # trims
        PrimitiveSpec("rest", "trim", (0, 0), zero, zero),
        PrimitiveSpec("cruise_x_slow", "trim", (1, 0), x(slow), x(slow)),
        PrimitiveSpec("cruise_x_fast", "trim", (1, 0), x(fast), x(fast)),
        PrimitiveSpec("cruise_diag_slow", "trim", (1, 1), diag(slow), diag(slow)),
        PrimitiveSpec("cruise_diag_fast", "trim", (1, 1), diag(fast), diag(fast)),
        # rest-to-rest moves: straight, diagonal, knight
        PrimitiveSpec("move_x1", m, (1, 0), zero, zero, 2.5),
        PrimitiveSpec("move_x2", m, (2, 0), zero, zero, 3.5),
        PrimitiveSpec("move_x3", m, (3, 0), zero, zero, 4.5),
        PrimitiveSpec("move_diag1", m, (1, 1), zero, zero, 3.0),
        PrimitiveSpec("move_diag2", m, (2, 2), zero, zero, 4.5),
        PrimitiveSpec("move_knight_x", m, (2, 1), zero, zero, 3.5),
        PrimitiveSpec("move_knight_y", m, (1, 2), zero, zero, 3.5),
        # bridging moves onto the refinement grids' sub-lattices (d/2, d/4) and from the margin grids (d/8, d/16)
        PrimitiveSpec("bridge_x_half", m, (1, 0), zero, zero, 2.0, divisor=2),
        PrimitiveSpec("bridge_x_quarter", m, (1, 0), zero, zero, 1.5, divisor=4),
        PrimitiveSpec("bridge_diag_half", m, (1, 1), zero, zero, 2.25, divisor=2),
        PrimitiveSpec("bridge_diag_quarter", m, (1, 1), zero, zero, 1.75, divisor=4),
        PrimitiveSpec("bridge_x_eighth", m, (1, 0), zero, zero, 1.25, divisor=8),
        PrimitiveSpec("bridge_diag_eighth", m, (1, 1), zero, zero, 1.4, divisor=8),
        PrimitiveSpec("bridge_x_sixteenth", m, (1, 0), zero, zero, 1.0, divisor=16),
        PrimitiveSpec("bridge_diag_sixteenth", m, (1, 1), zero, zero, 1.15, divisor=16),
        # starts (rest -> moving) and stops (moving -> rest): distance = mean speed x time
        PrimitiveSpec("start_x_slow", m, (1, 0), zero, x(slow), 2 * d / slow),
        PrimitiveSpec("start_x_fast", m, (2, 0), zero, x(fast), 4 * d / fast),
        PrimitiveSpec("start_diag_slow", m, (1, 1), zero, diag(slow), 2 * diag_step / slow),
        PrimitiveSpec("start_diag_fast", m, (1, 1), zero, diag(fast), 2 * diag_step / fast),
        PrimitiveSpec("stop_x_slow", m, (1, 0), x(slow), zero, 2 * d / slow),
        PrimitiveSpec("stop_x_fast", m, (2, 0), x(fast), zero, 4 * d / fast),
        PrimitiveSpec("stop_diag_slow", m, (1, 1), diag(slow), zero, 2 * diag_step / slow),
        PrimitiveSpec("stop_diag_fast", m, (1, 1), diag(fast), zero, 2 * diag_step / fast),
        # speed changes
        PrimitiveSpec("speed_up_x", m, (1, 0), x(slow), x(fast), 2 * d / (slow + fast)),
        PrimitiveSpec("slow_down_x", m, (1, 0), x(fast), x(slow), 2 * d / (slow + fast)),
        PrimitiveSpec("speed_up_diag", m, (1, 1), diag(slow), diag(fast), 2 * diag_step / (slow + fast)),
        PrimitiveSpec("slow_down_diag", m, (1, 1), diag(fast), diag(slow), 2 * diag_step / (slow + fast)),
        # 90 degree turns (left: heading +x to +y; right: heading +y to +x)
        PrimitiveSpec("turn_left_slow", m, (1, 1), x(slow), y(slow), 2 * d / slow),
        PrimitiveSpec("turn_left_fast", m, (1, 1), x(fast), y(fast), 2 * d / fast),
        PrimitiveSpec("turn_right_slow", m, (1, 1), y(slow), x(slow), 2 * d / slow),
        PrimitiveSpec("turn_right_fast", m, (1, 1), y(fast), x(fast), 2 * d / fast),
        PrimitiveSpec("turn_diag_left_fast", m, (0, 2), diag(fast), (-fast * r2, fast * r2), 2 * d / (fast * r2)),
        PrimitiveSpec("turn_diag_right_fast", m, (2, 0), diag(fast), (fast * r2, -fast * r2), 2 * d / (fast * r2)),
        # 45 degree bends between the axis and the diagonal
        PrimitiveSpec("bend_x_to_diag", m, (2, 1), x(fast), diag(fast), 2.5),
        PrimitiveSpec("bend_diag_to_x", m, (2, 1), diag(fast), x(fast), 2.5),
        PrimitiveSpec("bend_y_to_diag", m, (1, 2), y(fast), diag(fast), 2.5),
        PrimitiveSpec("bend_diag_to_y", m, (1, 2), diag(fast), y(fast), 2.5),
        # U-turns (left: heading +x, come back along -x one or two grid steps to the left;
        # right: heading -x, come back along +x to its right)
        PrimitiveSpec("uturn_left_slow", m, (0, 1), x(slow), x(-slow), 4.0),
        PrimitiveSpec("uturn_left_fast", m, (0, 2), x(fast), x(-fast), 4.5),
        PrimitiveSpec("uturn_right_slow", m, (0, 1), x(-slow), x(slow), 4.0),
        PrimitiveSpec("uturn_right_fast", m, (0, 2), x(-fast), x(fast), 4.5),
        # lane changes / S-curves at constant forward speed
        PrimitiveSpec("lane_change_left_slow", m, (2, 1), x(slow), x(slow), 2 * d / slow),
        PrimitiveSpec("lane_change_left_fast", m, (3, 1), x(fast), x(fast), 3 * d / fast),
        PrimitiveSpec("lane_change_right_slow", m, (1, 2), y(slow), y(slow), 2 * d / slow),
        PrimitiveSpec("lane_change_right_fast", m, (1, 3), y(fast), y(fast), 3 * d / fast),
    ]
    return tuple(specs)


def default_primitive_specs() -> tuple[PrimitiveSpec, ...]:
    """The default palette for d = 0.5 m: 46 unique first-quadrant primitives.

    Trims at 0.25 m/s ("slow") and 0.5 m/s ("fast") along +x and the diagonal,
    maneuvers of every family joining them, and four bridging moves of d/2 and
    d/4 (see the module docstring).
    """
    return _default_palette()


@dataclasses.dataclass(frozen=True)
class PaletteConfig:
    """Configuration of the ``design-primitives`` stage."""

    distance_parameter_m: float = setting(
        0.5, le=MAX_DISTANCE_PARAMETER_M, unit="m", gt=0.0, doc="grid spacing d of the primitive set M(d)"
    )
    lean_bound_deg: float | None = setting(
        None, unit="deg", gt=0.0, lt=90.0, doc="largest planned lean; absent: the model's primitive_lean_limit_deg"
    )
    rest_duration_s: float = setting(1.0, le=MAX_DURATION_S, unit="s", gt=0.0, doc="duration of rest trims without one")
    friction_in_torque: bool = setting(
        False, doc="include ball friction in the feed-forward torque (the shape trajectory does not depend on it)"
    )
    planner: PlannerSettings = setting(PlannerSettings(), doc="optimal shape trajectory planner settings")
    primitives: tuple[PrimitiveSpec, ...] = setting(
        _default_palette(), max_items=MAX_LIST_ITEMS, min_items=1, doc="the primitives to design, trims and maneuvers"
    )

    def __post_init__(self) -> None:
        names = [s.name for s in self.primitives]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"primitive names must be unique, repeated: {', '.join(repeated)}")
        trims = [s for s in self.primitives if s.role == "trim"]
        if not trims:
            raise ValueError("the palette needs at least one trim primitive")
        for spec in trims:
            self._check_trim(spec)
        # every trim velocity in the four orientations: (4 T, 2)
        trim_velocities = np.concatenate(
            [np.asarray([s.start_velocity for s in trims], dtype=float) @ rotation.T for rotation in _ROTATIONS]
        )
        for spec in self.primitives:
            if spec.role != "maneuver":
                continue
            for end, velocity in (("start", spec.start_velocity), ("end", spec.end_velocity)):
                gap = np.abs(trim_velocities - np.asarray(velocity, dtype=float)).max(axis=1)
                if not np.any(gap <= VELOCITY_MATCH_TOL):
                    raise ValueError(
                        f"primitive '{spec.name}': {end}_velocity {list(velocity)} is not the velocity of any "
                        "trim (in any of the four orientations)"
                    )
        self._check_unique_up_to_rotation()

    def _check_trim(self, spec: PrimitiveSpec) -> None:
        velocity = np.asarray(spec.start_velocity, dtype=float)
        moving = float(np.hypot(*velocity)) > VELOCITY_MATCH_TOL
        if not moving:
            if spec.steps != (0, 0):
                raise ValueError(f"primitive '{spec.name}': a rest trim must have steps [0, 0]")
            return
        if spec.steps not in ((1, 0), (0, 1), (1, 1)):
            raise ValueError(
                f"primitive '{spec.name}': a moving trim must cover one grid step, got steps {list(spec.steps)}"
            )
        duration = self.duration_of(spec)
        displacement = np.asarray(spec.steps, dtype=float) * self.distance_parameter_m
        if not _equal(velocity * duration, displacement):
            raise ValueError(
                f"primitive '{spec.name}': velocity {list(spec.start_velocity)} m/s for {duration:g} s does not "
                f"cover steps {list(spec.steps)} of d = {self.distance_parameter_m:g} m"
            )

    def _check_unique_up_to_rotation(self) -> None:
        # one row per primitive: [steps / divisor, start velocity, end velocity], each an XY pair
        motion = np.asarray(
            [
                [*(np.asarray(spec.steps, dtype=float) / spec.divisor), *spec.start_velocity, *spec.end_velocity]
                for spec in self.primitives
            ],
            dtype=float,
        ).reshape(-1, 3, 2)
        durations = np.asarray([self.duration_of(spec) for spec in self.primitives], dtype=float)
        same_duration = np.abs(durations[:, None] - durations[None, :]) <= VELOCITY_MATCH_TOL
        later = np.triu(np.ones_like(same_duration), k=1)
        for k, rotation in enumerate(_ROTATIONS):
            rotated = motion @ rotation.T  # (n, 3, 2): each pair of primitive i turned by k quarter turns
            gap = np.abs(rotated[:, None] - motion[None, :]).max(axis=(2, 3))
            same = (gap <= VELOCITY_MATCH_TOL) & same_duration & later
            if same.any():
                i, j = np.argwhere(same)[0]
                a, b = self.primitives[i], self.primitives[j]
                raise ValueError(
                    f"primitives '{a.name}' and '{b.name}' are the same motion up to a rotation by {90 * k}°"
                )

    def duration_of(self, spec: PrimitiveSpec) -> float:
        """Duration of ``spec`` (s): given, or derived for a trim.

        A rest trim lasts :attr:`rest_duration_s`; a moving trim the time its
        speed needs to cover its grid step.
        """
        if spec.duration_s is not None:
            return float(spec.duration_s)
        speed = spec.speed
        if speed <= VELOCITY_MATCH_TOL:
            return self.rest_duration_s
        return float(np.hypot(*spec.steps)) * self.distance_parameter_m / speed

    def displacement_of(self, spec: PrimitiveSpec) -> FloatArray:
        """(2,) net displacement of ``spec`` in metres."""
        return np.asarray(spec.steps, dtype=float) * (self.distance_parameter_m / spec.divisor)

    def lean_bound_rad(self, model_limit_deg: float) -> float:
        """The lean bound (rad): :attr:`lean_bound_deg` or the model's limit."""
        return math.radians(self.lean_bound_deg if self.lean_bound_deg is not None else model_limit_deg)
