"""Stage ``verify``: size and verify every policy's domains by simulating the 3D model.

The plant (model and balancing sections) is the one the policies were
synthesised for — it is read from the input artifact's recorded config, so a
verification can never silently use another robot than the design; only the
``verification`` section comes from the user's config.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import Executor

import numpy as np

from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.verification import VerificationResult, resimulate, verify_policies
from ballbotnav.stages.settings import Config
from ballbotnav.types import ProgressCallback

SECTIONS = ("model", "balancing", "verification")
"""Config sections recorded in the artifact (model and balancing come from the input)."""

RESIMULATE_POLICIES = 3
RESIMULATE_SAMPLES = 6


def plant_config(user: Config, design: Config) -> Config:
    """The config of a verification: the design's plant with the user's verification settings."""
    return dataclasses.replace(design, verification=user.verification)


def run(
    config: Config,
    policies: PolicySet,
    progress: ProgressCallback | None = None,
    executor: Executor | None = None,
) -> VerificationResult:
    """Find the largest common trim-domain scale at which every policy verifies.

    Raises
    ------
    InfeasibleError
        If some policy fails even at the smallest configured scale (named in the message).
    """
    return verify_policies(
        policies, config.verification, config.model, config.balancing, progress=progress, executor=executor
    )


def recheck(result: VerificationResult, config: Config, *, seed: int = 0) -> list[str]:
    """Re-simulate a random subset of stored samples; one line per disagreement with the stored outcome."""
    rng = np.random.default_rng(seed)
    problems = []
    chosen = rng.choice(len(result.reports), size=min(RESIMULATE_POLICIES, len(result.reports)), replace=False)
    for index in sorted(int(i) for i in chosen):
        report = result.reports[index]
        count = min(RESIMULATE_SAMPLES, report.sample_count)
        samples = np.sort(rng.choice(report.sample_count, size=count, replace=False))
        again = resimulate(
            result.policies[report.name],
            report,
            result.config,
            config.model,
            config.balancing,
            result.policies.outer_period_s,
            indices=samples,
        )
        if not report.outcome.subset(samples).matches(again):
            problems.append(
                f"policy '{report.name}': re-simulating samples {samples.tolist()} disagrees with the stored outcome"
            )
    return problems
