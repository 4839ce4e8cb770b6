"""The whole configuration: one section per part of the pipeline.

``configs/default.yaml`` spells out these built-in defaults; a user's YAML
file overrides any subset of them, and command-line flags override the YAML
(flag > YAML > built-in default). Each stage records the sections it used, as
YAML, in its artifact.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ballbotnav.config import dump_yaml, parse_section, read_yaml, setting, to_plain
from ballbotnav.control.balancing import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.primitives.palette import PaletteConfig

DEFAULTS_SOURCE = "<built-in defaults>"


@dataclasses.dataclass(frozen=True)
class Config:
    """Every configurable setting of ballbotnav, by section."""

    model: BallbotParams = setting(BallbotParams(), doc="physical parameters and limits of the robot")
    balancing: BalancingConfig = setting(BalancingConfig(), doc="inner balancing LQR")
    primitives: PaletteConfig = setting(PaletteConfig(), doc="design-primitives: the palette and the planner")


def load_config(path: str | Path | None) -> Config:
    """Load a YAML config file over the built-in defaults (None: defaults only).

    Raises
    ------
    ConfigError
        If the file is missing or malformed, or a key is unknown, mistyped or out of range.
    """
    if path is None:
        return Config()
    return parse_section(Config, read_yaml(path), source=str(path))


def sections_yaml(config: Config, *sections: str) -> str:
    """YAML text of the named sections, as recorded in a stage's artifact."""
    return dump_yaml({name: to_plain(getattr(config, name)) for name in sections})


def sections_from_yaml(text: str, source: str) -> Config:
    """Rebuild a :class:`Config` from the YAML recorded in an artifact (other sections default)."""
    import yaml

    return parse_section(Config, yaml.safe_load(text) or {}, source=source)
