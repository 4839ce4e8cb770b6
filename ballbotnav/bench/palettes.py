"""The palettes the benchmarks run on, designed and synthesized in-process.

Verification takes minutes, so most suites use the synthesized policies at
:data:`SCALE_M` with the default verification's switch region
(:func:`single_scale`): the full default verification passes at that scale
with that region (see CHANGELOG), so the runs are those of a verified
library, without the wait.

A suite that takes a ``palette`` names it as :func:`palette_config` does:
``"default"`` (the built-in defaults), ``"fast"`` (the bundled
``configs/fast.yaml``, issue #17) or the path of a YAML config file.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import PolicyConfig, VerificationConfig
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.palette import PaletteConfig

if TYPE_CHECKING:
    from ballbotnav.stages.settings import Config

SCALE_M = 0.15
"""Trim-domain radius of the single-scale benchmark palette (m)."""

BUNDLED_PALETTES = ("default", "fast")
"""Palette names :func:`palette_config` knows besides a file path (``fast``: ``configs/fast.yaml``)."""


def synthesized_palette(params: BallbotParams | None = None) -> PolicySet:
    """The default palette, designed and synthesized with the default model and balancing."""
    params = params or BallbotParams()
    primitives = design_palette(PaletteConfig(), params)
    return synthesize_policies(primitives, PolicyConfig(), params, BalancingConfig())


def palette_config(palette: str) -> Config:
    """The configuration a benchmark palette is designed with.

    Parameters
    ----------
    palette
        ``"default"``, ``"fast"`` or the path of a YAML config file.

    Returns
    -------
    Config
        The built-in defaults, ``configs/fast.yaml`` or the file, over the defaults.

    Raises
    ------
    ConfigError
        If the file is missing or invalid.
    """
    from ballbotnav.resources import bundled_path
    from ballbotnav.stages.settings import Config, load_config

    if palette == "default":
        return Config()
    if palette in BUNDLED_PALETTES:
        return load_config(bundled_path("configs", f"{palette}.yaml"))
    return load_config(Path(palette))


def synthesized_config_palette(config: Config) -> PolicySet:
    """The palette of ``config``, designed and synthesized with its model, policies and balancing sections."""
    primitives = design_palette(config.primitives, config.model)
    return synthesize_policies(primitives, config.policies, config.model, config.balancing)


def single_scale(policies: PolicySet, scale_m: float = SCALE_M) -> PolicySet:
    """``policies`` at one trim-domain scale with the default verification's switch region."""
    return dataclasses.replace(policies.rescaled(scale_m), switch_region=VerificationConfig().switch_region)
