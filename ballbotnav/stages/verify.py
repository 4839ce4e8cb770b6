"""Stage ``verify``: size and verify every policy's domains by simulating the 3D model.

The design (model and balancing sections) is the one the policies were
synthesised for — it is read from the input artifact's recorded config. A
user config whose ``model`` or ``balancing`` section differs from that design
is refused rather than silently ignored. To ask whether the policies hold on
another robot, give a *plant* (:func:`plant_from_file`): the policies and the
balancing controller stay the design's, the simulated 3D model is the plant.
:func:`sweep` verifies one plant per parameter variation at the chosen scale
and reports, per policy and plant, pass/fail and the worst margin.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from concurrent.futures import Executor
from pathlib import Path

import numpy as np

from ballbotnav.artifacts.policies_io import load_policies, save_policies
from ballbotnav.config import parse_section, read_yaml, to_plain
from ballbotnav.errors import ConfigError
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies import robustness
from ballbotnav.policies.funnel import SWITCH
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.robustness import PlantVariation, SweepResult
from ballbotnav.policies.tasks import CONFIDENCE, PolicyReport
from ballbotnav.policies.verification import (
    VerificationResult,
    resimulate,
    verify_policies,
)
from ballbotnav.stages.pipeline import StageOutcome, Summary, run_stage, upstream
from ballbotnav.stages.settings import Config
from ballbotnav.tables import table
from ballbotnav.types import ProgressCallback

SECTIONS = ("model", "balancing", "verification")
"""Config sections recorded in the artifact (model and balancing come from the input)."""

RESIMULATE_POLICIES = 3
RESIMULATE_SAMPLES = 6


PLANT_SECTIONS = ("model", "balancing")
"""Sections a verification takes from the design, never from the user's config."""


def plant_config(user: Config, design: Config, *, source: str = "the config", design_source: str = "the input") -> Config:
    """The config of a verification: the design's plant with the user's verification settings.

    Raises
    ------
    ConfigError
        If the user's config sets a ``model`` or ``balancing`` value that
        differs from the design (use a plant file to verify another robot).
    """
    defaults = Config()
    for section in PLANT_SECTIONS:
        mine, theirs = to_plain(getattr(user, section)), to_plain(getattr(design, section))
        default = to_plain(getattr(defaults, section))
        changed = [key for key in mine if mine[key] != default[key] and mine[key] != theirs[key]]
        if changed:
            key = changed[0]
            raise ConfigError(
                f"{source}: {section}.{key} = {mine[key]!r} differs from the design recorded in {design_source} "
                f"({theirs[key]!r}); verify checks the designed policies — give another robot with --plant"
            )
    return dataclasses.replace(design, verification=user.verification)


PLANT_FILE_SECTIONS = ("model",)
"""Top-level sections a plant file may have."""


def plant_from_file(path: str | Path, design: BallbotParams) -> BallbotParams:
    """The simulated robot of a plant file: its ``model`` section over the design's parameters.

    Raises
    ------
    ConfigError
        If the file is unreadable, has other sections, or a value is bad.
    """
    raw = read_yaml(path)
    unknown = sorted(set(raw) - set(PLANT_FILE_SECTIONS))
    if unknown:
        raise ConfigError(f"{path}: unknown section {unknown[0]!r} in a plant file (known: {', '.join(PLANT_FILE_SECTIONS)})")
    section = raw.get("model") or {}
    if not isinstance(section, dict):
        raise ConfigError(f"{path}: model must be a mapping of parameters")
    return parse_section(BallbotParams, {**to_plain(design), **section}, source=str(path), path="model")


def run(
    config: Config,
    policies: PolicySet,
    progress: ProgressCallback | None = None,
    executor: Executor | None = None,
    plant: BallbotParams | None = None,
) -> VerificationResult:
    """Find the largest common trim-domain scale at which every policy verifies.

    ``plant`` is the simulated robot when it differs from the design ``config.model``.

    Raises
    ------
    InfeasibleError
        If some policy fails even at the smallest configured scale (named in the message).
    """
    return verify_policies(
        policies, config.verification, config.model, config.balancing,
        progress=progress, executor=executor, plant=plant,
    )


def sweep(
    config: Config,
    result: VerificationResult,
    variations: list[PlantVariation],
    progress: ProgressCallback | None = None,
    executor: Executor | None = None,
) -> SweepResult:
    """Verify the verified policies, at their verified scale, on every plant of a sweep (no sizing)."""
    return robustness.sweep(
        result.policies, config.verification, config.model, config.balancing, variations,
        progress=progress, executor=executor,
    )


@dataclasses.dataclass(frozen=True)
class Verified:
    """What ``verify`` makes: the verification and, with a plant sweep, the sweep's results."""

    result: VerificationResult
    sweep: SweepResult | None = None


def write(
    policies: Path,
    config: Config,
    output: Path,
    progress: ProgressCallback | None = None,
    *,
    config_path: Path | None = None,
    executor: Executor | None = None,
    plant: Path | None = None,
    plant_sweep: Sequence[str] = (),
) -> StageOutcome[Verified]:
    """Verify a ``policies`` artifact (:func:`run`, then :func:`sweep` for ``plant_sweep``) and save it to ``output``.

    The design (model and balancing) is the one recorded in the input
    (:func:`plant_config`); ``plant`` is a plant file (:func:`plant_from_file`)
    and ``plant_sweep`` the ``KEY=V1,V2`` specifications of a sweep.

    Raises
    ------
    ArtifactError
        If the input cannot be read or ``output`` is the input or cannot be written.
    ConfigError
        If the config changes the design, or a plant file or sweep is malformed.
    InfeasibleError
        If some policy fails even at the smallest configured scale.
    """
    source = upstream(policies, lambda path: load_policies(path, kinds=("policies",)), output=output)
    config = plant_config(
        config, source.recorded_config(), source=str(config_path) if config_path else "the config",
        design_source=str(policies),
    )
    robot = None if plant is None else plant_from_file(plant, config.model)
    variations = robustness.parse_sweep(list(plant_sweep), config.model)

    def verify() -> Verified:
        result = run(config, source.value, progress, executor=executor, plant=robot)
        swept = sweep(config, result, variations, progress, executor=executor) if variations else None
        return Verified(result, swept)

    def save(path: Path, verified: Verified, **provenance: object) -> None:
        save_policies(
            path, verified.result.policies, verification=verified.result, robustness=verified.sweep, **provenance
        )

    return run_stage(
        config=config,
        sections=SECTIONS,
        output=output,
        inputs=(source,),
        make=verify,
        save=save,
        describe=lambda verified, seconds: summarise(verified, seconds, output),
    )


def summarise(verified: Verified, seconds: float, output: Path) -> Summary:
    """The stage summary: one row per policy, the chosen scale and its trials, what the verification covers."""
    result, swept = verified.result, verified.sweep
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
        f"{result.samples} samples, verified in {seconds:.1f} s -> {output}\n"
        f"{coverage_statement(result)}"
    )
    if result.ladder:
        text += "\n" + ladder_line(result)
    if swept is not None:
        text += "\n\n" + sweep_table(swept)
    fields = {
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
        "seconds": round(seconds, 3),
    }
    headline = f"scale {result.scale_m:.3f} m, {sum(r.sample_count for r in result.reports)} samples"
    return Summary(fields=fields, text=text, headline=headline)


def coverage_statement(result: VerificationResult) -> str:
    """What the verification covers, in one sentence: states, plant, samples, failure bound."""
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


def recheck(result: VerificationResult, config: Config, *, seed: int = 0) -> list[str]:
    """Re-simulate a random subset of stored samples; one line per disagreement with the stored outcome."""
    rng = np.random.default_rng(seed)
    problems = []
    chosen = rng.choice(len(result.reports), size=min(RESIMULATE_POLICIES, len(result.reports)), replace=False)
    for index in sorted(int(i) for i in chosen):
        report = result.reports[index]
        samples = _recheck_samples(report, rng)
        again = resimulate(
            result.policies[report.name],
            report,
            result.config,
            config.model,
            config.balancing,
            result.policies.outer_period_s,
            indices=samples,
            plant=result.plant,
        )
        if not report.outcome.subset(samples).matches(again):
            problems.append(
                f"policy '{report.name}': re-simulating samples {samples.tolist()} disagrees with the stored outcome"
            )
    return problems


def _recheck_samples(report: PolicyReport, rng: np.random.Generator) -> np.ndarray:
    """Sorted sample indices to re-simulate: half from the switch family when there is one, half from the rest."""
    switch = np.flatnonzero(report.samples.kind == SWITCH)
    handover = np.flatnonzero(report.samples.kind != SWITCH)
    take_switch = min(switch.size, RESIMULATE_SAMPLES // 2)
    take_handover = min(handover.size, RESIMULATE_SAMPLES - take_switch)
    chosen = np.concatenate([
        rng.choice(switch, size=take_switch, replace=False),
        rng.choice(handover, size=take_handover, replace=False),
    ])
    return np.sort(chosen.astype(np.intp))
