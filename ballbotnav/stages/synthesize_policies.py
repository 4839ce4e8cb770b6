"""Stage ``synthesize-policies``: a tracking law and domains for every primitive."""

from __future__ import annotations

import math
from pathlib import Path

from ballbotnav.artifacts.policies_io import save_policies
from ballbotnav.artifacts.primitives_io import load_primitives
from ballbotnav.policies.junction_steps import junction_lean_steps
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.primitive import PrimitiveSet
from ballbotnav.stages.pipeline import (
    StageOutcome,
    Summary,
    run_stage,
    upstream,
    with_recorded_model,
)
from ballbotnav.stages.settings import Config
from ballbotnav.tables import table
from ballbotnav.types import ProgressCallback

SECTIONS = ("model", "balancing", "policies")
"""Config sections this stage depends on (recorded in its artifact)."""


def run(config: Config, primitives: PrimitiveSet, progress: ProgressCallback | None = None) -> PolicySet:
    """Time-varying LQR tracking laws and trim-aligned domains for every primitive."""
    return synthesize_policies(primitives, config.policies, config.model, config.balancing, progress=progress)


def write(
    primitives: Path,
    config: Config,
    output: Path,
    progress: ProgressCallback | None = None,
    *,
    config_path: Path | None = None,
) -> StageOutcome[PolicySet]:
    """Synthesise the policies of a ``primitives`` artifact (:func:`run`) and save them to ``output``.

    The model is the one the primitives were designed with; a config file
    (``config_path``) that gives another one is refused.

    Raises
    ------
    ArtifactError
        If the input cannot be read or ``output`` is the input or cannot be written.
    ConfigError
        If the config file's model differs from the design's.
    """
    source = upstream(primitives, load_primitives, output=output)
    config = with_recorded_model(config, source, config_path=config_path, made="the primitives were designed with")
    return run_stage(
        config=config,
        sections=SECTIONS,
        output=output,
        inputs=(source,),
        make=lambda: run(config, source.value, progress),
        save=save_policies,
        describe=lambda policies, seconds: summarise(config, policies, seconds, output),
    )


def summarise(config: Config, policies: PolicySet, seconds: float, output: Path) -> Summary:
    """The stage summary: one row per policy, the domain scale and the worst feed-forward step at a junction."""
    step_rad, first, second, turns = worst_junction_step(config, policies)
    text = table(["policy", "role", "T [s]", "min |K|", "max |K|", "samples"], summary_rows(policies))
    text += (
        f"\n\n{len(policies)} policies, trim-domain scale {policies.domain_scale_m:g} m, "
        f"synthesised in {seconds:.1f} s -> {output}\n"
        f"largest feed-forward lean step at a junction: {math.degrees(step_rad):.4f}° "
        f"({first} -> {second}, turned {90 * turns}°)"
    )
    fields = {
        "output": str(output),
        "policies": len(policies),
        "domain_scale_m": policies.domain_scale_m,
        "max_junction_step_deg": math.degrees(step_rad),
        "max_junction_step_at": [first, second, 90 * turns],
        "seconds": round(seconds, 3),
    }
    return Summary(fields=fields, text=text, headline=f"{len(policies)} policies")


def worst_junction_step(config: Config, policies: PolicySet) -> tuple[float, str, str, int]:
    """Largest feed-forward lean step (rad) at a trim junction of the palette, with the junction.

    See :mod:`ballbotnav.policies.junction_steps`; returns ``(step, first, second, quarter turns)``.
    """
    return junction_lean_steps(policies, config.policies.tracking.outer_period_s).worst


def summary_rows(policies: PolicySet) -> list[list[object]]:
    """Rows of the summary table: name, role, duration, gain range, samples."""
    rows = []
    for policy in policies:
        norms = abs(policy.gain).reshape(policy.samples, -1).max(axis=1)
        rows.append([policy.name, policy.role, policy.duration_s, float(norms.min()), float(norms.max()), policy.samples])
    return rows
