"""Reading and writing ``policies`` and ``verified`` artifacts (docs/artifacts.md).

A ``policies`` artifact holds a :class:`~ballbotnav.policies.policy.PolicySet`;
a ``verified`` artifact holds the same plus the verification: per policy the
seeded samples, their initial states and outcomes, and the log of domain-scale
trials — enough for ``ballbotnav check`` to re-simulate any subset.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ballbotnav.artifacts import fields
from ballbotnav.artifacts.store import Artifact, ArtifactWriter, InputRecord, open_artifact, write_artifact
from ballbotnav.artifacts.validate import require_fresh_inputs
from ballbotnav.errors import ArtifactError
from ballbotnav.policies.funnel import SampleOutcome, SampleSet
from ballbotnav.policies.policy import Policy, PolicySet
from ballbotnav.policies.tasks import PolicyReport
from ballbotnav.policies.verification import ScaleTrial, VerificationConfig, VerificationResult
from ballbotnav.types import FULL_COLUMNS, POSITION_COLUMNS, SHAPE_COLUMNS

_P_UNITS = "1/m^2, 1/(m m/s), 1/(m/s)^2"
_POLICY_DATASETS = (
    ("t", "s", None),
    ("center", "m, m, m/s, m/s", POSITION_COLUMNS),
    ("gain", "rad/m, rad s/m", None),
    ("lean", "rad", ("roll", "pitch")),
    ("domain_P", _P_UNITS, None),
    ("outer_P", _P_UNITS, None),
    ("shape", "rad, rad, rad/s, rad/s", SHAPE_COLUMNS),
    ("acceleration", "m/s^2", ("ax", "ay")),
)
_SHAPE_MATRICES = ("domain_P", "outer_P")
"""Datasets of every policy that are stacks of ellipsoid shape matrices (positive definite)."""
_SAMPLE_DATASETS = (
    ("kind", "1", None),
    ("turns", "1", None),
    ("unit", "1", None),
    ("shape_offset", "rad, rad, rad/s, rad/s", SHAPE_COLUMNS),
    ("noise_seed", "1", None),
)
_OUTCOME_DATASETS = (("outer_radius", "1"), ("goal_radius", "1"), ("peak_lean_rad", "rad"))


def save_policies(
    path: str | Path,
    policies: PolicySet,
    *,
    config_yaml: str,
    inputs: Sequence[InputRecord] = (),
    verification: VerificationResult | None = None,
) -> None:
    """Write a ``policies`` artifact, or a ``verified`` one when ``verification`` is given."""
    kind = "policies" if verification is None else "verified"
    with write_artifact(path, kind, config_yaml=config_yaml, inputs=inputs) as out:
        write_policy_set(out, policies)
        if verification is not None:
            _write_verification(out, verification)


def write_policy_set(out: ArtifactWriter, policies: PolicySet) -> None:
    """Write a policy set (root attributes, ``trim_shape`` and ``/policies/<name>``) into an artifact."""
    out.attrs(
        domain_scale_m=policies.domain_scale_m,
        goal_ratio=policies.goal_ratio,
        outer_ratio=policies.outer_ratio,
        outer_period_s=policies.outer_period_s,
        palette_order=list(policies.names),
    )
    out.dataset("trim_shape", policies.trim_shape, units="1 (times 1/domain_scale_m^2)")
    for policy in policies:
        group = f"policies/{policy.name}"
        out.attrs(group, primitive=policy.primitive, role=policy.role, duration_s=policy.duration_s)
        for name, units, columns in _POLICY_DATASETS:
            out.dataset(f"{group}/{name}", getattr(policy, name), units=units, columns=columns)


def _write_verification(out: ArtifactWriter, result: VerificationResult) -> None:
    out.attrs(domain_scale=result.scale_m, verified=bool(result.verified))
    trials = np.array(
        [[t.scale_m, float(t.passed), float(t.samples_per_policy), float(t.screening)] for t in result.trials],
        dtype=float,
    ).reshape(-1, 4)
    out.dataset("trials", trials, units="m, 1, 1, 1", columns=("scale_m", "passed", "samples_per_policy", "screening"))
    for report in result.reports:
        group = f"policies/{report.name}"
        failing = report.failing_sample
        out.attrs(
            group,
            verified=bool(report.passed),
            samples=report.sample_count,
            failures=report.failures,
            worst_margin=report.worst_margin,
            failing_sample=-1 if failing is None else failing,
            lean_limit_rad=report.outcome.lean_limit_rad,
            completed=bool(report.outcome.completed),
        )
        for name, units, columns in _SAMPLE_DATASETS:
            out.dataset(f"{group}/samples/{name}", getattr(report.samples, name), units=units, columns=columns)
        out.dataset(f"{group}/samples/initial_state", report.initial_state, units="SI", columns=FULL_COLUMNS)
        for name, units in _OUTCOME_DATASETS:
            out.dataset(f"{group}/samples/{name}", getattr(report.outcome, name), units=units)


@fields.reader
def read_policy_set(artifact: Artifact) -> PolicySet:
    """The :class:`PolicySet` stored in an open ``policies`` or ``verified`` artifact."""
    root = artifact.attrs("/")
    names = list(root.get("palette_order") or artifact.members("policies"))
    loaded = []
    for name in names:
        group = f"policies/{name}"
        attrs = artifact.attrs(group)
        try:
            arrays = {key: artifact.read(f"{group}/{key}") for key, _, _ in _POLICY_DATASETS}
            for key in _SHAPE_MATRICES:
                fields.positive_definite(artifact.path, f"{group}/{key}", arrays[key])
            loaded.append(
                Policy(name=name, primitive=attrs["primitive"], role=attrs["role"], duration_s=attrs["duration_s"], **arrays)
            )
        except KeyError as exc:
            raise ArtifactError(f"{artifact.path}: '{group}' has no attribute {exc}") from None
        except ArtifactError:
            raise
        except ValueError as exc:
            raise ArtifactError(f"{artifact.path}: '{group}': {exc}") from None
    try:
        return PolicySet(
            policies=tuple(loaded),
            domain_scale_m=float(artifact.attr("/", "domain_scale_m")),
            trim_shape=fields.positive_definite(artifact.path, "trim_shape", artifact.read("trim_shape")),
            goal_ratio=float(artifact.attr("/", "goal_ratio")),
            outer_ratio=float(artifact.attr("/", "outer_ratio")),
            outer_period_s=float(artifact.attr("/", "outer_period_s")),
        )
    except ArtifactError:
        raise
    except ValueError as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None


@fields.reader
def read_verification(artifact: Artifact, config: VerificationConfig) -> VerificationResult:
    """The :class:`VerificationResult` stored in an open ``verified`` artifact."""
    policies = read_policy_set(artifact)
    reports = []
    for name in policies.names:
        group = f"policies/{name}/samples"
        attrs = artifact.attrs(f"policies/{name}")
        try:
            samples = SampleSet(**{key: artifact.read(f"{group}/{key}") for key, _, _ in _SAMPLE_DATASETS})
            outcome = SampleOutcome(
                **{key: artifact.read(f"{group}/{key}") for key, _ in _OUTCOME_DATASETS},
                lean_limit_rad=float(attrs["lean_limit_rad"]),
                completed=bool(attrs["completed"]),
            )
            initial = artifact.read(f"{group}/initial_state")
        except KeyError as exc:
            raise ArtifactError(f"{artifact.path}: 'policies/{name}' has no attribute {exc}") from None
        except ArtifactError:
            raise
        except ValueError as exc:
            raise ArtifactError(f"{artifact.path}: '{group}': {exc}") from None
        reports.append(PolicyReport(name=name, samples=samples, initial_state=initial, outcome=outcome))
    trials = tuple(
        ScaleTrial(scale_m=float(row[0]), passed=bool(row[1]), samples_per_policy=int(row[2]), screening=bool(row[3]))
        for row in artifact.read("trials")
    )
    return VerificationResult(
        policies=policies,
        scale_m=float(artifact.attr("/", "domain_scale")),
        reports=tuple(reports),
        trials=trials,
        config=config,
    )


def load_policies(path: str | Path, kinds: tuple[str, ...] = ("policies", "verified")) -> tuple[PolicySet, Artifact]:
    """Open, validate (kind, freshness) and read the policy set of an artifact."""
    with open_artifact(path, kinds) as artifact:
        require_fresh_inputs(artifact)
        return read_policy_set(artifact), artifact
