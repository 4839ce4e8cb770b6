"""Reading and writing ``policies`` and ``verified`` artifacts (docs/artifacts.md).

A ``policies`` artifact holds a :class:`~ballbotnav.policies.policy.PolicySet`
(read and written by :mod:`~ballbotnav.artifacts.policy_set_io`);
a ``verified`` artifact holds the same plus the verification: per policy the
seeded samples, their initial states and outcomes, and the log of domain-scale
trials — enough for ``ballbotnav check`` to re-simulate any subset.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ballbotnav.artifacts import fields
from ballbotnav.artifacts.policy_set_io import read_policy_set, write_policy_set
from ballbotnav.artifacts.store import (
    Artifact,
    ArtifactWriter,
    InputRecord,
    open_artifact,
    write_artifact,
)
from ballbotnav.artifacts.validate import require_fresh_inputs
from ballbotnav.config import dump_yaml, parse_section, to_plain
from ballbotnav.errors import ArtifactError, ConfigError
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.funnel import SampleOutcome, SampleSet
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.robustness import SweepResult
from ballbotnav.policies.settings import VerificationConfig
from ballbotnav.policies.tasks import CONFIDENCE, PolicyReport
from ballbotnav.policies.verification import ScaleTrial, VerificationResult
from ballbotnav.types import FULL_COLUMNS, SHAPE_COLUMNS

__all__ = [
    "NOMINAL_PLANT",
    "VERIFICATION_GROUP",
    "load_policies",
    "read_policy_set",
    "read_verification",
    "save_policies",
    "write_policy_set",
]

_SAMPLE_DATASETS = (
    ("kind", "1", None),
    ("turns", "1", None),
    ("unit", "1", None),
    ("shape_offset", "rad, rad, rad/s, rad/s", SHAPE_COLUMNS),
    ("noise_seed", "1", None),
)
VERIFICATION_GROUP = "verification"
"""Group of a ``verified`` artifact holding, per policy, ``<name>/`` with its report and ``<name>/samples/``."""

_OUTCOME_DATASETS = (("outer_radius", "1"), ("goal_radius", "1"), ("peak_lean_rad", "rad"))


def save_policies(
    path: str | Path,
    policies: PolicySet,
    *,
    config_yaml: str,
    inputs: Sequence[InputRecord] = (),
    verification: VerificationResult | None = None,
    robustness: SweepResult | None = None,
) -> None:
    """Write a ``policies`` artifact, or a ``verified`` one when ``verification`` is given.

    ``robustness``, with a verification, adds the plant sweep's per-policy results under ``robustness/``.
    """
    kind = "policies" if verification is None else "verified"
    with write_artifact(path, kind, config_yaml=config_yaml, inputs=inputs) as out:
        write_policy_set(out, policies)
        if verification is not None:
            _write_verification(out, verification)
            if robustness is not None:
                _write_robustness(out, robustness)


def _write_robustness(out: ArtifactWriter, sweep: SweepResult) -> None:
    for index, (variation, reports) in enumerate(zip(sweep.variations, sweep.reports, strict=True)):
        group = f"robustness/{index:03d}"
        out.attrs(group, label=variation.label, parameter=variation.key, value=variation.value)
        out.dataset(f"{group}/policy", np.array([r.name for r in reports], dtype=object), units="1")
        out.dataset(f"{group}/passed", np.array([r.passed for r in reports], dtype=np.int8), units="1")
        out.dataset(f"{group}/failures", np.array([r.failures for r in reports], dtype=np.int64), units="1")
        out.dataset(f"{group}/worst_margin", np.array([r.worst_margin for r in reports], dtype=float), units="1")


def _largest(result: VerificationResult, name: str) -> float | None:
    if not result.largest_scale_m:
        return None
    return result.largest_scale_m[result.policies.names.index(name)]


NOMINAL_PLANT = "design"
"""The ``plant`` attribute of a verification run on the robot the policies were designed for."""


def _write_verification(out: ArtifactWriter, result: VerificationResult) -> None:
    out.attrs(
        domain_scale=result.scale_m,
        verified=bool(result.verified),
        samples=result.samples,
        confidence=CONFIDENCE,
        failure_bound=result.failure_bound,
        plant=NOMINAL_PLANT if result.plant is None else dump_yaml({"model": to_plain(result.plant)}),
    )
    trials = np.array(
        [[t.scale_m, float(t.passed), float(t.samples_per_policy), float(t.screening)] for t in result.trials],
        dtype=float,
    ).reshape(-1, 4)
    out.dataset("trials", trials, units="m, 1, 1, 1", columns=("scale_m", "passed", "samples_per_policy", "screening"))
    if result.ladder:
        rungs = np.array([[t.scale_m, float(t.passed), float(t.samples_per_policy)] for t in result.ladder], dtype=float)
        out.dataset("ladder", rungs, units="m, 1, 1", columns=("scale_m", "passed", "samples_per_policy"))
    for report in result.reports:
        group = f"{VERIFICATION_GROUP}/{report.name}"
        failing = report.failing_sample
        out.attrs(
            group,
            verified=bool(report.passed),
            samples=report.sample_count,
            failures=report.failures,
            worst_margin=report.worst_margin,
            failure_bound=report.failure_bound,
            failing_sample=-1 if failing is None else failing,
            **({"largest_scale_m": largest} if (largest := _largest(result, report.name)) is not None else {}),
            lean_limit_rad=report.outcome.lean_limit_rad,
            completed=bool(report.outcome.completed),
        )
        for name, units, columns in _SAMPLE_DATASETS:
            out.dataset(f"{group}/samples/{name}", getattr(report.samples, name), units=units, columns=columns)
        out.dataset(f"{group}/samples/initial_state", report.initial_state, units="SI", columns=FULL_COLUMNS)
        for name, units in _OUTCOME_DATASETS:
            out.dataset(f"{group}/samples/{name}", getattr(report.outcome, name), units=units)


@fields.reader
def read_verification(artifact: Artifact, config: VerificationConfig) -> VerificationResult:
    """The :class:`VerificationResult` stored in an open ``verified`` artifact."""
    policies = read_policy_set(artifact)
    reports = []
    for name in policies.names:
        group = f"{VERIFICATION_GROUP}/{name}/samples"
        attrs = artifact.attrs(f"{VERIFICATION_GROUP}/{name}")
        try:
            samples = SampleSet(**{key: artifact.read(f"{group}/{key}") for key, _, _ in _SAMPLE_DATASETS})
            outcome = SampleOutcome(
                **{key: artifact.read(f"{group}/{key}") for key, _ in _OUTCOME_DATASETS},
                lean_limit_rad=float(attrs["lean_limit_rad"]),
                completed=bool(attrs["completed"]),
            )
            initial = artifact.read(f"{group}/initial_state")
        except KeyError as exc:
            raise ArtifactError(f"{artifact.path}: '{VERIFICATION_GROUP}/{name}' has no attribute {exc}") from None
        except ArtifactError:
            raise
        except ValueError as exc:
            raise ArtifactError(f"{artifact.path}: '{group}': {exc}") from None
        reports.append(PolicyReport(name=name, samples=samples, initial_state=initial, outcome=outcome))
    trials = tuple(
        ScaleTrial(scale_m=float(row[0]), passed=bool(row[1]), samples_per_policy=int(row[2]), screening=bool(row[3]))
        for row in artifact.read("trials")
    )
    ladder = ()
    if "ladder" in artifact.members("/"):
        ladder = tuple(
            ScaleTrial(scale_m=float(row[0]), passed=bool(row[1]), samples_per_policy=int(row[2]))
            for row in artifact.read("ladder")
        )
    largest = tuple(
        float(artifact.attrs(f"{VERIFICATION_GROUP}/{name}").get("largest_scale_m", 0.0)) for name in policies.names
    )
    return VerificationResult(
        policies=policies,
        scale_m=float(artifact.attr("/", "domain_scale")),
        reports=tuple(reports),
        trials=trials,
        config=config,
        plant=_read_plant(artifact),
        ladder=ladder,
        largest_scale_m=largest if ladder else (),
    )


def _read_plant(artifact: Artifact) -> BallbotParams | None:
    """The simulated robot recorded by ``verify --plant`` (None: the design; also for older files)."""
    text = artifact.attrs("/").get("plant", NOMINAL_PLANT)
    if text == NOMINAL_PLANT:
        return None
    import yaml

    try:
        section = (yaml.safe_load(str(text)) or {}).get("model", {})
        return parse_section(BallbotParams, section, source=f"{artifact.path} (plant)")
    except (yaml.YAMLError, AttributeError, ConfigError) as exc:
        raise ArtifactError(f"{artifact.path}: unreadable plant record ({' '.join(str(exc).split())[:200]})") from None


@fields.reader
def read_ladder_scales(artifact: Artifact) -> tuple[float, ...]:
    """Scales (m) of the ladder rungs that verified, largest first; empty if ``verify`` recorded no ladder."""
    if "ladder" not in artifact.members("/"):
        return ()
    rows = np.asarray(artifact.read("ladder"), dtype=float).reshape(-1, 3)
    scales = fields.finite(artifact.path, "ladder", rows[rows[:, 1] > 0.5, 0], minimum=0.0)
    return tuple(sorted((float(s) for s in scales if s > 0.0), reverse=True))


def load_verified(path: str | Path) -> tuple[PolicySet, tuple[float, ...], Artifact]:
    """Open and validate a ``verified`` artifact: its policy set, its verified ladder rungs and the artifact."""
    with open_artifact(path, ("verified",)) as artifact:
        require_fresh_inputs(artifact)
        return read_policy_set(artifact), read_ladder_scales(artifact), artifact


def load_policies(path: str | Path, kinds: tuple[str, ...] = ("policies", "verified")) -> tuple[PolicySet, Artifact]:
    """Open, validate (kind, freshness) and read the policy set of an artifact."""
    with open_artifact(path, kinds) as artifact:
        require_fresh_inputs(artifact)
        return read_policy_set(artifact), artifact
