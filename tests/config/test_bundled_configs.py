"""The bundled YAML configs load, and default.yaml spells out the built-in defaults."""

from __future__ import annotations

from pathlib import Path

from ballbotnav.stages.settings import Config, default_yaml, load_config

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def test_default_yaml_equals_the_built_in_defaults() -> None:
    assert load_config(CONFIGS / "default.yaml") == Config()
    assert (CONFIGS / "default.yaml").read_text() == default_yaml(), (
        "configs/default.yaml is stale: python -m ballbotnav.stages.settings > configs/default.yaml"
    )


def test_every_bundled_config_loads() -> None:
    for path in sorted(CONFIGS.glob("*.yaml")):
        assert isinstance(load_config(path), Config), path


def test_configuration_reference_is_current() -> None:
    from ballbotnav.stages.settings import configuration_markdown

    docs = CONFIGS.parent / "docs" / "configuration.md"
    assert docs.read_text() == configuration_markdown(), (
        "docs/configuration.md is stale: python -m ballbotnav.stages.settings --markdown > docs/configuration.md"
    )
