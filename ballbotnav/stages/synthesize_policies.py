"""Stage ``synthesize-policies``: a tracking law and domains for every primitive."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ballbotnav.errors import ConfigError
from ballbotnav.policies.junction_steps import junction_lean_steps
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.primitive import PrimitiveSet
from ballbotnav.stages.settings import Config
from ballbotnav.types import ProgressCallback

SECTIONS = ("model", "balancing", "policies")
"""Config sections this stage depends on (recorded in its artifact)."""


def design_config(user: Config, design: Config, *, source: Path | None) -> Config:
    """The user's config with the model the primitives were designed for.

    Raises
    ------
    ConfigError
        If the user's config file gives another model than the design's.
    """
    if source is not None and user.model != design.model:
        raise ConfigError(
            f"{source}: section 'model' differs from the one the primitives were designed with; "
            "re-run design-primitives with this config"
        )
    return dataclasses.replace(user, model=design.model)


def run(config: Config, primitives: PrimitiveSet, progress: ProgressCallback | None = None) -> PolicySet:
    """Time-varying LQR tracking laws and trim-aligned domains for every primitive."""
    return synthesize_policies(primitives, config.policies, config.model, config.balancing, progress=progress)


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
