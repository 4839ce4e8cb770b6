"""``ballbotnav synthesize-policies`` and ``ballbotnav verify``."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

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
from ballbotnav.errors import ConfigError

if TYPE_CHECKING:
    from ballbotnav.stages.settings import Config


def synthesize_policies_command(
    primitives: Annotated[Path, typer.Argument(help="primitives.h5 from design-primitives.")],
    config: ConfigOption = None,
    output: Annotated[Path, output_option("policies.h5")] = Path("policies.h5"),
    json: JsonOption = False,
    progress: ProgressOption = True,
) -> None:
    """Time-varying LQR tracking laws and domains for every primitive."""
    from ballbotnav.stages import synthesize_policies

    settings = config_from(config)
    check_artifact_output(output, primitives, config)
    with progress_bar(progress) as report:
        outcome = synthesize_policies.write(primitives, settings, output, report, config_path=config)
    emit(outcome.summary.fields, as_json=json, text=outcome.summary.text)


def verify_command(
    policies: Annotated[Path, typer.Argument(help="policies.h5 from synthesize-policies.")],
    config: ConfigOption = None,
    output: Annotated[Path, output_option("verified.h5")] = Path("verified.h5"),
    workers: Annotated[
        int | None,
        typer.Option("--workers", "-j", min=1, max=MAX_WORKERS, help="Local worker processes (default from config)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Run on the Dask distributed cluster at this address, e.g. tcp://host:8786."),
    ] = None,
    samples: Annotated[
        int | None,
        typer.Option(
            "--samples", "-n", min=1,
            help="Handover samples per policy over all orientations (sets surface_samples; the switch family "
            "adds verification.switch_samples).",
        ),
    ] = None,
    plant: Annotated[
        Path | None,
        typer.Option("--plant", help="YAML with a 'model' section: verify on this robot instead of the design."),
    ] = None,
    plant_sweep: Annotated[
        list[str] | None,
        typer.Option(
            "--plant-sweep",
            help="KEY=V1,V2 (e.g. body_mass_kg=-10%,+10%): after verifying, check every policy on each such plant.",
        ),
    ] = None,
    json: JsonOption = False,
    ladder: Annotated[
        bool | None,
        typer.Option(
            "--ladder/--no-ladder",
            help="Also find the largest scale that verifies and verify every rung down to the chosen one "
            "(default: verification.ladder, true).",
        ),
    ] = None,
    progress: ProgressOption = True,
) -> None:
    """Simulate every policy from samples of its start domain; size the domains by bisection."""
    from ballbotnav.config import override
    from ballbotnav.policies.tasks import dask_executor
    from ballbotnav.stages import verify

    settings = config_from(config)
    if workers is not None:
        settings = override(settings, "verification.workers", workers, source="--workers")
    if samples is not None:
        settings = override(
            settings, "verification.surface_samples", surface_samples_for(settings, samples), source="--samples"
        )
    if ladder is not None:
        settings = override(settings, "verification.ladder", ladder, source="--ladder" if ladder else "--no-ladder")
    check_artifact_output(output, policies, config, plant)
    with contextlib.ExitStack() as stack:
        executor = None
        if scheduler is not None:
            executor = dask_executor(scheduler)
            stack.callback(executor.shutdown)
        report = stack.enter_context(progress_bar(progress))
        outcome = verify.write(
            policies, settings, output, report, config_path=config, executor=executor, plant=plant,
            plant_sweep=plant_sweep or (),
        )
    emit(outcome.summary.fields, as_json=json, text=outcome.summary.text)


def surface_samples_for(settings: Config, samples: int) -> int:
    """Surface samples per orientation that give ``samples`` per policy (axis and interior points kept)."""
    from ballbotnav.policies.settings import AXIS_SAMPLES

    verification = settings.verification
    per_orientation = -(-samples // len(verification.orientations))
    fixed = AXIS_SAMPLES + verification.interior_samples
    if per_orientation < fixed:
        raise ConfigError(
            f"--samples {samples}: at least {fixed * len(verification.orientations)} per policy "
            f"({AXIS_SAMPLES} axis and {verification.interior_samples} interior points per orientation)"
        )
    return per_orientation - fixed
