"""``ballbotnav synthesize-policies`` and ``ballbotnav verify``."""

from __future__ import annotations

import contextlib
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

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
from ballbotnav.errors import ConfigError

if TYPE_CHECKING:
    from ballbotnav.policies.robustness import SweepResult
    from ballbotnav.policies.verification import VerificationResult
    from ballbotnav.stages.settings import Config


def synthesize_policies_command(
    primitives: Annotated[Path, typer.Argument(help="primitives.h5 from design-primitives.")],
    config: ConfigOption = None,
    output: Annotated[Path, output_option("policies.h5")] = Path("policies.h5"),
    json: JsonOption = False,
    progress: ProgressOption = True,
) -> None:
    """Time-varying LQR tracking laws and domains for every primitive."""
    from ballbotnav.artifacts import input_record
    from ballbotnav.artifacts.policies_io import save_policies
    from ballbotnav.artifacts.primitives_io import load_primitives
    from ballbotnav.stages import synthesize_policies
    from ballbotnav.stages.settings import sections_from_yaml, sections_yaml

    settings = config_from(config)
    check_artifact_output(output, primitives, config)
    palette, source = load_primitives(primitives)
    design = sections_from_yaml(source.provenance.config_yaml, source=f"{primitives} (recorded config)")
    settings = synthesize_policies.design_config(settings, design, source=config)
    started = time.perf_counter()
    with progress_bar(progress) as report:
        policies = synthesize_policies.run(settings, palette, report)
    elapsed = time.perf_counter() - started
    save_policies(
        output,
        policies,
        config_yaml=sections_yaml(settings, *synthesize_policies.SECTIONS),
        inputs=[input_record(source, relative_to=output.parent)],
    )
    rows = synthesize_policies.summary_rows(policies)
    step_rad, first, second, turns = synthesize_policies.worst_junction_step(settings, policies)
    text = table(["policy", "role", "T [s]", "min |K|", "max |K|", "samples"], rows)
    text += (
        f"\n\n{len(policies)} policies, trim-domain scale {policies.domain_scale_m:g} m, "
        f"synthesised in {elapsed:.1f} s -> {output}\n"
        f"largest feed-forward lean step at a junction: {math.degrees(step_rad):.4f}° "
        f"({first} -> {second}, turned {90 * turns}°)"
    )
    summary = {
        "output": str(output),
        "policies": len(policies),
        "domain_scale_m": policies.domain_scale_m,
        "max_junction_step_deg": math.degrees(step_rad),
        "max_junction_step_at": [first, second, 90 * turns],
        "seconds": round(elapsed, 3),
    }
    emit(summary, as_json=json, text=text)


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
    from ballbotnav.artifacts import input_record, refuse_output
    from ballbotnav.artifacts.policies_io import load_policies, save_policies
    from ballbotnav.config import override, to_plain
    from ballbotnav.policies import robustness
    from ballbotnav.policies.tasks import CONFIDENCE, dask_executor
    from ballbotnav.stages import verify
    from ballbotnav.stages.settings import sections_from_yaml, sections_yaml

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
    policy_set, source = load_policies(policies, kinds=("policies",))
    refuse_output(output, source)
    design = sections_from_yaml(source.provenance.config_yaml, source=f"{policies} (recorded config)")
    settings = verify.plant_config(
        settings, design, source=str(config) if config else "the config", design_source=str(policies)
    )
    robot = None if plant is None else verify.plant_from_file(plant, settings.model)
    variations = robustness.parse_sweep(list(plant_sweep or ()), settings.model)
    started = time.perf_counter()
    swept = None
    with contextlib.ExitStack() as stack:
        executor = None
        if scheduler is not None:
            executor = dask_executor(scheduler)
            stack.callback(executor.shutdown)
        report = stack.enter_context(progress_bar(progress))
        result = verify.run(settings, policy_set, report, executor=executor, plant=robot)
        if variations:
            swept = verify.sweep(settings, result, variations, report, executor=executor)
    elapsed = time.perf_counter() - started
    save_policies(
        output,
        result.policies,
        config_yaml=sections_yaml(settings, *verify.SECTIONS),
        inputs=[input_record(source, relative_to=output.parent)],
        verification=result,
        robustness=swept,
    )
    rows = [
        [
            r.name, r.sample_count, r.failures, r.switch_failures, r.worst_margin, r.failure_bound,
            "pass" if r.passed else "FAIL",
        ]
        for r in result.reports
    ]
    text = table(
        ["policy", "samples", "failures", "of which switch", "worst margin", "P(fail) <= (95 %)", "result"], rows
    )
    trials = ", ".join(
        f"{t.scale_m:.3f} m {'screen' if t.screening else 'full'} {'pass' if t.passed else 'fail'}" for t in result.trials
    )
    text += (
        f"\n\ntrim-domain scale {result.scale_m:.4f} m (trials: {trials}); "
        f"{result.samples} samples, verified in {elapsed:.1f} s -> {output}\n"
        f"{coverage_statement(result)}"
    )
    if result.ladder:
        text += "\n" + ladder_line(result)
    if swept is not None:
        text += "\n\n" + sweep_table(swept)
    summary = {
        "output": str(output),
        "verified": result.verified,
        "domain_scale_m": result.scale_m,
        "trials": [{"scale_m": t.scale_m, "passed": t.passed, "screening": t.screening} for t in result.trials],
        "samples": result.samples,
        "ladder": [{"scale_m": t.scale_m, "passed": t.passed} for t in result.ladder],
        "largest_scale_m": dict(zip(result.policies.names, result.largest_scale_m, strict=False)),
        "confidence": CONFIDENCE,
        "failure_bound": result.failure_bound,
        "plant": "design" if result.plant is None else to_plain(result.plant),
        "policies": [
            {
                "name": r.name, "samples": r.sample_count, "failures": r.failures,
                "worst_margin": r.worst_margin, "failure_bound": r.failure_bound,
            }
            for r in result.reports
        ],
        "robustness": [] if swept is None else [
            {
                "plant": v.label, "parameter": v.key, "value": v.value, "failing": swept.failing(i),
                "worst_margin": min(r.worst_margin for r in swept.reports[i]),
            }
            for i, v in enumerate(swept.variations)
        ],
        "seconds": round(elapsed, 3),
    }
    emit(summary, as_json=json, text=text)


def surface_samples_for(settings: Config, samples: int) -> int:
    """Surface samples per orientation that give ``samples`` per policy (axis and interior points kept)."""
    from ballbotnav.policies.verification import AXIS_SAMPLES

    verification = settings.verification
    per_orientation = -(-samples // len(verification.orientations))
    fixed = AXIS_SAMPLES + verification.interior_samples
    if per_orientation < fixed:
        raise ConfigError(
            f"--samples {samples}: at least {fixed * len(verification.orientations)} per policy "
            f"({AXIS_SAMPLES} axis and {verification.interior_samples} interior points per orientation)"
        )
    return per_orientation - fixed


def coverage_statement(result: VerificationResult) -> str:
    """What the verification covers, in one sentence: states, plant, samples, failure bound."""
    from ballbotnav.policies.tasks import CONFIDENCE

    plant = "the design model" if result.plant is None else "a plant that differs from the design"
    region = result.policies.switch_region
    switch = (
        "" if region is None else
        f" and, for discrete switches, the start domain shrunk to {region.ratio:g} x lean within "
        f"±{math.degrees(region.lean_rad):g}° and lean rate within ±{math.degrees(region.lean_rate_rad_s):g}°/s "
        "of the plan's"
    )
    return (
        f"covers: position states in each start domain at {result.scale_m:.4f} m x the sampled lean offsets "
        f"around the tracking law's lean{switch}, "
        f"on {plant} (3D, inner loop at its rate, sensor noise); 0 failures in {min(r.sample_count for r in result.reports)} "
        f"samples per policy bound the failure probability by {result.failure_bound:.3g} (one-sided {CONFIDENCE:.0%})"
        if result.verified
        else f"NOT verified on {plant}: {sum(not r.passed for r in result.reports)} policies failed"
    )


def ladder_line(result: VerificationResult) -> str:
    """The ladder in one line: every rung with pass/fail, and the smallest per-policy largest scale."""
    rungs = ", ".join(f"{t.scale_m:.3f} m {'pass' if t.passed else 'FAIL'}" for t in result.ladder)
    limiting = min(zip(result.largest_scale_m, result.policies.names, strict=True), default=(0.0, "-"))
    return f"ladder: {rungs}; smallest largest scale {limiting[0]:.3f} m ({limiting[1]})"


def sweep_table(swept: SweepResult) -> str:
    """One row per plant: failing policies and the worst margin over all policies."""
    rows = []
    for index, variation in enumerate(swept.variations):
        failing = swept.failing(index)
        worst = min(r.worst_margin for r in swept.reports[index])
        rows.append([variation.label, f"{variation.value:g}", len(failing), worst, ", ".join(failing[:6]) or "-"])
    return table(["plant", "value", "failing", "worst margin", "failing policies"], rows)
