"""``ballbotnav design-primitives``: optimal shape trajectories for the palette M(d)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from ballbotnav.cli.common import (
    ConfigOption,
    JsonOption,
    ProgressOption,
    check_artifact_output,
    config_from,
    emit,
    output_option,
    progress_bar,
    table,
)
from ballbotnav.bounds import MAX_WORKERS


def design_primitives_command(
    config: ConfigOption = None,
    output: Annotated[Path, output_option("primitives.h5")] = Path("primitives.h5"),
    workers: Annotated[
        int | None,
        typer.Option("--workers", "-j", min=1, max=MAX_WORKERS, help="Worker processes (default: every CPU)."),
    ] = None,
    json: JsonOption = False,
    progress: ProgressOption = True,
) -> None:
    """Design the motion primitives of the palette with the optimal shape trajectory planner."""
    from ballbotnav.artifacts.primitives_io import save_primitives
    from ballbotnav.stages import design_primitives
    from ballbotnav.stages.settings import sections_yaml

    settings = config_from(config)
    check_artifact_output(output, config)
    started = time.perf_counter()
    with progress_bar(progress) as report:
        primitives = design_primitives.run(settings, report, workers=workers)
    elapsed = time.perf_counter() - started
    save_primitives(output, primitives, config_yaml=sections_yaml(settings, *design_primitives.SECTIONS))
    rows = design_primitives.summary_rows(primitives)
    summary = {
        "output": str(output),
        "primitives": len(primitives),
        "trims": len(primitives.trims),
        "maneuvers": len(primitives.maneuvers),
        "distance_parameter_m": primitives.distance_parameter_m,
        "seconds": round(elapsed, 3),
        "table": [
            dict(zip(["name", "role", "duration_s", "displacement_m", "peak_lean_deg", "residual_ratio", "iterations", "status"], row, strict=True))
            for row in rows
        ],
    }
    text = table(["primitive", "role", "T [s]", "Δ [m]", "peak lean [°]", "residual/m_b g l", "iter", "status"], rows)
    text += (
        f"\n\n{len(primitives)} primitives ({len(primitives.trims)} trims, {len(primitives.maneuvers)} maneuvers), "
        f"d = {primitives.distance_parameter_m:g} m, designed in {elapsed:.1f} s -> {output}"
    )
    emit(summary, as_json=json, text=text)
