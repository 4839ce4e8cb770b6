"""Motion primitives: nonic desired trajectories, the optimal shape planner, primitive sets.

Public API
----------
:func:`design_palette`
    The ``design-primitives`` stage: :class:`PaletteConfig` + model parameters
    -> :class:`PrimitiveSet`.
:func:`validate_primitive_set`, :func:`shape_residual`
    Invariant checks and the physics re-check on a refined grid (for ``check``).
:class:`PaletteConfig`, :class:`PlannerSettings`, :class:`PrimitiveSpec`, :func:`default_primitive_specs`
    The configuration section.
:class:`Primitive`, :class:`PrimitiveSet`, :class:`SolveReport`
    The value types.
:class:`NonicTrajectory`, :class:`ShapePlanner`, :class:`InverseDynamics`
    The building blocks.
:class:`MinimumTimeSolver`, :class:`MinimumTimeProblem`, :class:`MinimumTimeSolution`
    The minimum-time limit of a rest-to-rest move (``ballbotnav limit``).
"""

from ballbotnav.primitives.check import (
    ResidualTrace,
    consistency_errors,
    sample_state,
    shape_residual,
    validate_primitive_set,
)
from ballbotnav.primitives.design import design_palette, plan_chains
from ballbotnav.primitives.inverse_dynamics import InverseDynamics
from ballbotnav.primitives.minimum_time import MinimumTimeProblem, MinimumTimeSolution, MinimumTimeSolver
from ballbotnav.primitives.nonic import NonicTrajectory
from ballbotnav.primitives.palette import PaletteConfig, PlannerSettings, PrimitiveSpec, default_primitive_specs
from ballbotnav.primitives.planner import Boundary, KnotTrajectory, PlanResult, ShapePlanner
from ballbotnav.primitives.primitive import Primitive, PrimitiveSet, SolveReport

__all__ = [
    "Boundary",
    "InverseDynamics",
    "KnotTrajectory",
    "MinimumTimeProblem",
    "MinimumTimeSolution",
    "MinimumTimeSolver",
    "NonicTrajectory",
    "PaletteConfig",
    "PlanResult",
    "PlannerSettings",
    "Primitive",
    "PrimitiveSet",
    "PrimitiveSpec",
    "ResidualTrace",
    "ShapePlanner",
    "SolveReport",
    "consistency_errors",
    "default_primitive_specs",
    "design_palette",
    "plan_chains",
    "sample_state",
    "shape_residual",
    "validate_primitive_set",
]
