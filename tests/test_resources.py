"""Bundled maps and configs: found in a checkout and in a regular install, and shipped by the wheel."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import pytest

from ballbotnav import resources
from ballbotnav.errors import ConfigError
from ballbotnav.resources import bundled_path

ROOT = Path(__file__).resolve().parents[1]

USED_BY_THE_PACKAGE = (("maps", "lab.yaml"), ("maps", "lab.pgm"), ("maps", "lab_loop.yaml"), ("maps", "lab_loop.pgm"))
"""Bundled maps (and their images) the demo and the benchmarks resolve through :func:`bundled_path`."""


def _data_files() -> dict[str, list[str]]:
    with (ROOT / "pyproject.toml").open("rb") as handle:
        return tomllib.load(handle)["tool"]["setuptools"]["data-files"]


def test_the_checkout_is_searched_first() -> None:
    assert bundled_path("maps", "lab.yaml") == ROOT / "maps" / "lab.yaml"


def test_every_bundled_map_and_config_is_shipped_as_data_files() -> None:
    shipped: set[Path] = set()
    for target, patterns in _data_files().items():
        assert target.startswith("share/ballbotnav/")
        for pattern in patterns:
            shipped |= {p.relative_to(ROOT) for p in ROOT.glob(pattern)}
    wanted = {p.relative_to(ROOT) for kind in ("maps", "configs") for p in (ROOT / kind).glob("*.yaml")}
    wanted |= {p.relative_to(ROOT) for p in (ROOT / "maps").glob("*.pgm")}
    assert wanted and wanted <= shipped
    for kind, name in USED_BY_THE_PACKAGE:
        assert Path(kind) / name in shipped


def test_an_installed_copy_is_found_when_there_is_no_checkout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    prefix = tmp_path / "env"
    installed = prefix / "share" / "ballbotnav" / "maps" / "lab.yaml"
    installed.parent.mkdir(parents=True)
    installed.write_text("image: lab.pgm\n")
    monkeypatch.setattr(resources, "_CHECKOUT", tmp_path / "site-packages")
    monkeypatch.setattr(sys, "prefix", str(prefix))
    assert bundled_path("maps", "lab.yaml") == installed
    with pytest.raises(ConfigError, match=r"bundled file maps/office\.yaml not found in .*site-packages"):
        bundled_path("maps", "office.yaml")
