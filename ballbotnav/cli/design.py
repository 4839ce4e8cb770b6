"""``ballbotnav design-primitives``: optimal shape trajectories for the palette M(d)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ballbotnav.bounds import MAX_WORKERS
from ballbotnav.cli.common import (
    ConfigOption,
    JsonOption,
    ProgressOption,
    check_artifact_output,
    config_from,
    emit,
    output_option,
    progress_bar,
)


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
    from ballbotnav.stages import design_primitives

    settings = config_from(config)
    check_artifact_output(output, config)
    with progress_bar(progress) as report:
        outcome = design_primitives.write(settings, output, report, workers=workers)
    emit(outcome.summary.fields, as_json=json, text=outcome.summary.text)
