"""``ballbotnav synthesize-policies`` and ``ballbotnav verify``."""

from __future__ import annotations

import contextlib
import math
import time
from pathlib import Path
from typing import Annotated

import typer

from ballbotnav.artifacts import input_record, refuse_output
from ballbotnav.artifacts.policies_io import load_policies, save_policies
from ballbotnav.artifacts.primitives_io import load_primitives
from ballbotnav.cli.common import (
    ConfigOption,
    JsonOption,
    ProgressOption,
    check_output,
    config_from,
    emit,
    output_option,
    progress_bar,
    table,
)
from ballbotnav.config import MAX_WORKERS, override
from ballbotnav.policies.tasks import dask_executor
from ballbotnav.stages import synthesize_policies, verify
from ballbotnav.stages.settings import sections_from_yaml, sections_yaml


def synthesize_policies_command(
    primitives: Annotated[Path, typer.Argument(help="primitives.h5 from design-primitives.")],
    config: ConfigOption = None,
    output: Annotated[Path, output_option("policies.h5")] = Path("policies.h5"),
    json: JsonOption = False,
    progress: ProgressOption = True,
) -> None:
    """Time-varying LQR tracking laws and domains for every primitive."""
    settings = config_from(config)
    check_output(output, primitives, config)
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
    json: JsonOption = False,
    progress: ProgressOption = True,
) -> None:
    """Simulate every policy from samples of its start domain; size the domains by bisection."""
    settings = config_from(config)
    if workers is not None:
        settings = override(settings, "verification.workers", workers, source="--workers")
    check_output(output, policies, config)
    policy_set, source = load_policies(policies, kinds=("policies",))
    refuse_output(output, source)
    design = sections_from_yaml(source.provenance.config_yaml, source=f"{policies} (recorded config)")
    settings = verify.plant_config(settings, design)
    started = time.perf_counter()
    with contextlib.ExitStack() as stack:
        executor = None
        if scheduler is not None:
            executor = dask_executor(scheduler)
            stack.callback(executor.shutdown)
        report = stack.enter_context(progress_bar(progress))
        result = verify.run(settings, policy_set, report, executor=executor)
    elapsed = time.perf_counter() - started
    save_policies(
        output,
        result.policies,
        config_yaml=sections_yaml(settings, *verify.SECTIONS),
        inputs=[input_record(source, relative_to=output.parent)],
        verification=result,
    )
    rows = [[r.name, r.sample_count, r.failures, r.worst_margin, "pass" if r.passed else "FAIL"] for r in result.reports]
    text = table(["policy", "samples", "failures", "worst margin", "result"], rows)
    trials = ", ".join(
        f"{t.scale_m:.3f} m {'screen' if t.screening else 'full'} {'pass' if t.passed else 'fail'}" for t in result.trials
    )
    text += (
        f"\n\ntrim-domain scale {result.scale_m:.4f} m (trials: {trials}); "
        f"{sum(r.sample_count for r in result.reports)} samples, verified in {elapsed:.1f} s -> {output}"
    )
    summary = {
        "output": str(output),
        "verified": result.verified,
        "domain_scale_m": result.scale_m,
        "trials": [{"scale_m": t.scale_m, "passed": t.passed, "screening": t.screening} for t in result.trials],
        "policies": [
            {"name": r.name, "samples": r.sample_count, "failures": r.failures, "worst_margin": r.worst_margin}
            for r in result.reports
        ],
        "seconds": round(elapsed, 3),
    }
    emit(summary, as_json=json, text=text)
