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

The names below are loaded on first use (PEP 562), so that importing one
light module of the package, e.g. :mod:`ballbotnav.primitives.palette` for the
configuration, does not pull in CasADi.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "Boundary": "ballbotnav.primitives.planner",
    "InverseDynamics": "ballbotnav.primitives.inverse_dynamics",
    "KnotTrajectory": "ballbotnav.primitives.planner",
    "MinimumTimeProblem": "ballbotnav.primitives.minimum_time",
    "MinimumTimeSolution": "ballbotnav.primitives.minimum_time",
    "MinimumTimeSolver": "ballbotnav.primitives.minimum_time",
    "NonicTrajectory": "ballbotnav.primitives.nonic",
    "PaletteConfig": "ballbotnav.primitives.palette",
    "PlanResult": "ballbotnav.primitives.planner",
    "PlannerSettings": "ballbotnav.primitives.palette",
    "Primitive": "ballbotnav.primitives.primitive",
    "PrimitiveSet": "ballbotnav.primitives.primitive",
    "PrimitiveSpec": "ballbotnav.primitives.palette",
    "ResidualTrace": "ballbotnav.primitives.check",
    "ShapePlanner": "ballbotnav.primitives.planner",
    "SolveReport": "ballbotnav.primitives.primitive",
    "consistency_errors": "ballbotnav.primitives.check",
    "default_primitive_specs": "ballbotnav.primitives.palette",
    "design_palette": "ballbotnav.primitives.design",
    "plan_chains": "ballbotnav.primitives.design",
    "sample_state": "ballbotnav.primitives.check",
    "shape_residual": "ballbotnav.primitives.check",
    "validate_primitive_set": "ballbotnav.primitives.check",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    """Import a public name from the module that defines it."""
    try:
        home = _HOMES[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
