"""Stage ``design-primitives``: the palette of motion primitives M(d)."""

from __future__ import annotations

import math
from pathlib import Path

from ballbotnav.artifacts.primitives_io import save_primitives
from ballbotnav.primitives.check import validate_primitive_set
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.primitive import PrimitiveSet
from ballbotnav.stages.pipeline import StageOutcome, Summary, run_stage
from ballbotnav.stages.settings import Config
from ballbotnav.tables import table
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


def write(
    config: Config, output: Path, progress: ProgressCallback | None = None, *, workers: int | None = None
) -> StageOutcome[PrimitiveSet]:
    """Design the palette (:func:`run`) and save it to ``output`` with its provenance.

    Raises
    ------
    InfeasibleError
        If a solve fails.
    ArtifactError
        If ``output`` cannot be written.
    """
    return run_stage(
        config=config,
        sections=SECTIONS,
        output=output,
        inputs=(),
        make=lambda: run(config, progress, workers=workers),
        save=save_primitives,
        describe=lambda primitives, seconds: summarise(primitives, seconds, output),
    )


SUMMARY_COLUMNS = ("name", "role", "duration_s", "displacement_m", "peak_lean_deg", "residual_ratio", "iterations", "status")
"""Keys of one row of the JSON summary's table."""


def summarise(primitives: PrimitiveSet, seconds: float, output: Path) -> Summary:
    """The stage summary: one row per primitive, then the palette's counts and the design time."""
    rows = summary_rows(primitives)
    fields = {
        "output": str(output),
        "primitives": len(primitives),
        "trims": len(primitives.trims),
        "maneuvers": len(primitives.maneuvers),
        "distance_parameter_m": primitives.distance_parameter_m,
        "seconds": round(seconds, 3),
        "table": [dict(zip(SUMMARY_COLUMNS, row, strict=True)) for row in rows],
    }
    counts = f"{len(primitives)} primitives ({len(primitives.trims)} trims, {len(primitives.maneuvers)} maneuvers)"
    text = table(["primitive", "role", "T [s]", "Δ [m]", "peak lean [°]", "residual/m_b g l", "iter", "status"], rows)
    text += f"\n\n{counts}, d = {primitives.distance_parameter_m:g} m, designed in {seconds:.1f} s -> {output}"
    return Summary(fields=fields, text=text, headline=counts)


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
