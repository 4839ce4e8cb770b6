"""Robustness to a robot that is not the design: one-parameter plant variations.

A sweep changes one model parameter at a time (``body_mass_kg=-10%,+10%``)
and verifies the designed policies, with the design's balancing controller, on
each resulting plant at the verified scale. The answer is per policy and per
plant: pass or fail, and the worst margin (negative: how far the worst sample
left its domains).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence

from ballbotnav.config import parse_section, to_plain
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.errors import ConfigError
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import VerificationConfig
from ballbotnav.policies.tasks import Executor, PolicyReport
from ballbotnav.policies.verification import verify_at_scale
from ballbotnav.types import ProgressCallback


@dataclasses.dataclass(frozen=True)
class PlantVariation:
    """One plant of a robustness sweep: one model parameter changed.

    Attributes
    ----------
    label : str
        E.g. ``body_mass_kg-10%``.
    key : str
        The model parameter changed.
    value : float
        Its value in this plant.
    """

    label: str
    key: str
    value: float


_SWEEP_TERM = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(%?)\s*$")


def parse_sweep(specs: list[str], design: BallbotParams) -> list[PlantVariation]:
    """Parse ``KEY=V1,V2,...`` terms: ``-10%``/``+5%`` are relative to the design, plain numbers absolute.

    Raises
    ------
    ConfigError
        For an unknown key, a non-numeric key, or a malformed value.
    """
    plain = to_plain(design)
    variations = []
    for spec in specs:
        key, sep, values = spec.partition("=")
        key = key.strip()
        if not sep or not values.strip():
            raise ConfigError(f"--plant-sweep {spec!r}: expected KEY=V1,V2 (e.g. body_mass_kg=-10%,+10%)")
        if key not in plain or isinstance(plain[key], bool) or not isinstance(plain[key], (int, float)):
            raise ConfigError(f"--plant-sweep {spec!r}: {key!r} is not a numeric model parameter")
        for term in values.split(","):
            match = _SWEEP_TERM.match(term)
            if match is None:
                raise ConfigError(f"--plant-sweep {spec!r}: {term.strip()!r} is not a number or a percentage")
            number, percent = float(match.group(1)), bool(match.group(2))
            value = plain[key] * (1.0 + number / 100.0) if percent else number
            label = f"{key}{number:+g}%" if percent else f"{key}={number:g}"
            variations.append(PlantVariation(label=label, key=key, value=value))
    return variations


def plant_of(variation: PlantVariation, design: BallbotParams) -> BallbotParams:
    """The design with the variation's parameter changed (validated like a config value)."""
    return parse_section(
        BallbotParams, {**to_plain(design), variation.key: variation.value},
        source=f"--plant-sweep {variation.label}", path="model",
    )


@dataclasses.dataclass(frozen=True, eq=False)
class SweepResult:
    """Per plant of a sweep, every policy's report at the verified scale."""

    variations: tuple[PlantVariation, ...]
    reports: tuple[tuple[PolicyReport, ...], ...]

    def failing(self, index: int) -> list[str]:
        """Names of the policies that fail on plant ``index``."""
        return [r.name for r in self.reports[index] if not r.passed]


def sweep(
    policies: PolicySet,
    config: VerificationConfig,
    design: BallbotParams,
    balancing: BalancingConfig,
    variations: Sequence[PlantVariation],
    *,
    progress: ProgressCallback | None = None,
    executor: Executor | None = None,
) -> SweepResult:
    """Verify ``policies`` at their scale on every plant of a sweep (no sizing, every sample).

    Parameters
    ----------
    policies
        The verified policies, at their verified scale.
    config
        Samples and noise, as in the nominal verification.
    design, balancing
        The design the policies and the balancing controller were made for.
    variations
        The plants, one changed parameter each (:func:`parse_sweep`).
    progress, executor
        As for :func:`~ballbotnav.policies.verification.verify_at_scale`.

    Returns
    -------
    SweepResult
    """
    reports = []
    for variation in variations:
        reports.append(
            verify_at_scale(
                policies, config, design, balancing,
                executor=executor, progress=progress, plant=plant_of(variation, design),
            )
        )
    return SweepResult(variations=tuple(variations), reports=tuple(reports))
