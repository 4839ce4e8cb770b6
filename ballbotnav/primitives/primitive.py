"""Value types of the primitives stage: a solve report, a primitive, a primitive set.

A :class:`Primitive` is a feasible, time-parameterised state trajectory of the
ballbot in its own frame: it starts at the origin, at a trim state (zero lean,
the trim's velocity) and ends at a trim state displaced by an integer multiple
of the distance parameter. Its arrays are dense samples of the planner's C²
piecewise-quintic trajectory that include every mesh knot, so
:func:`ballbotnav.primitives.hermite.interpolate` on (value, rate,
acceleration) reproduces the planned trajectory exactly between samples.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, Literal

import numpy as np

from ballbotnav.types import (
    FloatArray,
    NamedCollection,
    PositionState,
    SampledMotion,
    frozen_array,
)

Role = Literal["trim", "maneuver"]

TRIM_STATUS = "Trim_Analytic"
"""Solver status recorded for trims, which are steady states and need no solve."""

SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level", TRIM_STATUS)
"""IPOPT return statuses (plus the trim marker) that count as a successful design."""


@dataclasses.dataclass(frozen=True)
class SolveReport:
    """How the optimal shape trajectory planner fared on one primitive.

    Attributes
    ----------
    status
        IPOPT's return status (``"Solve_Succeeded"``, ...), or ``"Trim_Analytic"``.
    iterations
        IPOPT iterations (0 for trims).
    cost
        Optimal objective value (dimensionless, see :class:`PlannerSettings`).
    peak_lean_rad
        Largest ``hypot(roll, pitch)`` along the stored trajectory (rad).
    max_residual_ratio
        Worst residual of the unactuated (shape) rows of the 3D dynamics on the
        re-check grid, divided by the gravity torque scale ``m_b g l``.
    mesh_intervals
        Number of collocation mesh intervals (0 for trims).
    solve_time_s
        Wall time of the IPOPT solve (s).
    """

    status: str
    iterations: int
    cost: float
    peak_lean_rad: float
    max_residual_ratio: float
    mesh_intervals: int = 0
    solve_time_s: float = 0.0

    @property
    def success(self) -> bool:
        """True if the status is one of :data:`SUCCESS_STATUSES`."""
        return self.status in SUCCESS_STATUSES


@dataclasses.dataclass(frozen=True, eq=False)
class Primitive(SampledMotion):
    """A motion primitive: a feasible state trajectory between two trims.

    Attributes
    ----------
    name
        Unique, descriptive name in its set (``rest``, ``cruise_x_fast``, ...).
    role
        ``"trim"`` (steady state, freely re-timeable) or ``"maneuver"``.
    duration_s
        Length of the trajectory (s).
    displacement_m
        (2,) net motion [dx, dy] (m), an integer multiple of the distance parameter.
    start_velocity, end_velocity
        (2,) [vx, vy] at t = 0 and t = T (m/s).
    t
        (N,) sample times from 0 to T (s).
    position
        (N, 4) position state [x, y, x', y'] (m, m/s).
    shape
        (N, 4) shape state [roll, pitch, roll', pitch'] (rad, rad/s).
    acceleration
        (N, 2) position acceleration [x'', y''] (m/s²).
    shape_acceleration
        (N, 2) lean acceleration [roll'', pitch''] (rad/s²).
    desired
        (N, 2) desired (nonic) position [x, y] the planner tracked (m).
    torque
        (N, 2) feed-forward ball torque [tau_x, tau_y] (N·m).
    report
        The planner's :class:`SolveReport`.
    """

    name: str
    role: Role
    duration_s: float
    displacement_m: FloatArray
    start_velocity: FloatArray
    end_velocity: FloatArray
    t: FloatArray
    position: FloatArray
    shape: FloatArray
    acceleration: FloatArray
    shape_acceleration: FloatArray
    desired: FloatArray
    torque: FloatArray
    report: SolveReport

    def __post_init__(self) -> None:
        if self.role not in ("trim", "maneuver"):
            raise ValueError(f"primitive '{self.name}': role must be 'trim' or 'maneuver', got {self.role!r}")
        set_ = object.__setattr__
        set_(self, "duration_s", float(self.duration_s))
        for name in ("displacement_m", "start_velocity", "end_velocity"):
            set_(self, name, frozen_array(getattr(self, name), shape=(2,), name=f"primitive '{self.name}': {name}"))
        t = frozen_array(self.t, shape=(None,), name=f"primitive '{self.name}': t")
        n = t.size
        set_(self, "t", t)
        for name, width in (
            ("position", 4),
            ("shape", 4),
            ("acceleration", 2),
            ("shape_acceleration", 2),
            ("desired", 2),
            ("torque", 2),
        ):
            set_(self, name, frozen_array(getattr(self, name), shape=(n, width), name=f"primitive '{self.name}': {name}"))

    @classmethod
    def trim(
        cls,
        name: str,
        velocity: FloatArray,
        duration_s: float,
        samples: int,
        torque: FloatArray | None = None,
    ) -> Primitive:
        """A trim primitive: constant velocity (or rest) with zero lean.

        Parameters
        ----------
        name
            Name of the trim.
        velocity
            (2,) constant velocity [vx, vy] (m/s); zero for rest.
        duration_s
            Length (s); a moving trim should cover exactly one grid step.
        samples
            Number of time samples (>= 2).
        torque
            (2,) constant feed-forward torque that holds the trim (N·m), e.g.
            against ball friction; zero if None.
        """
        velocity = np.asarray(velocity, dtype=float).reshape(2)
        t = np.linspace(0.0, duration_s, max(int(samples), 2))
        position = np.zeros((t.size, 4))
        position[:, :2] = t[:, None] * velocity
        position[:, 2:] = velocity
        zeros2 = np.zeros((t.size, 2))
        hold = np.zeros(2) if torque is None else np.asarray(torque, dtype=float).reshape(2)
        return cls(
            name=name,
            role="trim",
            duration_s=duration_s,
            displacement_m=velocity * duration_s,
            start_velocity=velocity,
            end_velocity=velocity,
            t=t,
            position=position,
            shape=np.zeros((t.size, 4)),
            acceleration=zeros2,
            shape_acceleration=zeros2,
            desired=position[:, :2],
            torque=np.broadcast_to(hold, (t.size, 2)),
            report=SolveReport(TRIM_STATUS, 0, 0.0, 0.0, 0.0),
        )

    @property
    def full_state(self) -> FloatArray:
        """(N, 8) full state [x, y, x', y', roll, pitch, roll', pitch']."""
        return np.hstack([self.position, self.shape])

    @property
    def full_state_derivative(self) -> FloatArray:
        """(N, 8) time derivative of :attr:`full_state`."""
        return np.hstack(
            [self.position[:, 2:], self.acceleration, self.shape[:, 2:], self.shape_acceleration]
        )

    @property
    def start_state(self) -> PositionState:
        """(4,) position state at t = 0."""
        return self.position[0].copy()

    @property
    def end_state(self) -> PositionState:
        """(4,) position state at t = T."""
        return self.position[-1].copy()

    @property
    def lean(self) -> FloatArray:
        """(N,) lean magnitude ``hypot(roll, pitch)`` (rad)."""
        return np.hypot(self.shape[:, 0], self.shape[:, 1])

    @property
    def peak_lean_rad(self) -> float:
        """Largest lean magnitude along the stored samples (rad)."""
        return float(self.lean.max())


@dataclasses.dataclass(frozen=True, eq=False)
class PrimitiveSet(NamedCollection[Primitive]):
    """The primitive set M(d): first-quadrant primitives with grid displacements.

    Attributes
    ----------
    distance_parameter_m
        Grid spacing d (m); every displacement is an integer multiple of it.
    primitives
        The primitives, trims first, in palette order.
    """

    _items_field: ClassVar[str] = "primitives"
    _item_word: ClassVar[str] = "primitive"

    distance_parameter_m: float
    primitives: tuple[Primitive, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "primitives", tuple(self.primitives))
        self._check_unique_names()

    @property
    def trims(self) -> tuple[Primitive, ...]:
        """The trim primitives."""
        return tuple(p for p in self.primitives if p.is_trim)

    @property
    def maneuvers(self) -> tuple[Primitive, ...]:
        """The maneuvers."""
        return tuple(p for p in self.primitives if not p.is_trim)
