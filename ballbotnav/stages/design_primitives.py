"""Stage ``design-primitives``: the palette of motion primitives M(d)."""

from __future__ import annotations

import math

from ballbotnav.primitives.check import validate_primitive_set
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.primitive import PrimitiveSet
from ballbotnav.stages.settings import Config
from ballbotnav.types import ProgressCallback

SECTIONS = ("model", "primitives")
"""Config sections this stage depends on (recorded in its artifact)."""


def run(config: Config, progress: ProgressCallback | None = None, *, workers: int | None = None) -> PrimitiveSet:
    """Design every primitive of the configured palette.

    Raises
    ------
    InfeasibleError
        If a solve fails; the message names the primitive and IPOPT's status.
    """
    return design_palette(config.primitives, config.model, progress=progress, workers=workers)


def audit(primitives: PrimitiveSet, config: Config) -> list[str]:
    """Every invariant of a designed set, including the physics re-check; one line per problem."""
    lean_bound = config.primitives.lean_bound_rad(config.model.primitive_lean_limit_deg)
    trim_ends = config.primitives.planner.end_conditions != "free"
    return validate_primitive_set(primitives, config.model, lean_bound_rad=lean_bound, trim_ends=trim_ends)


def summary_rows(primitives: PrimitiveSet) -> list[list[object]]:
    """Rows of the summary table: name, role, duration, displacement, peak lean, residual, status."""
    rows = []
    for p in primitives:
        r = p.report
        rows.append(
            [
                p.name,
                p.role,
                p.duration_s,
                f"({p.displacement_m[0]:g}, {p.displacement_m[1]:g})",
                round(math.degrees(p.peak_lean_rad), 3),
                r.max_residual_ratio,
                r.iterations,
                r.status,
            ]
        )
    return rows
