"""Where the bundled data of a source checkout lives (maps, configs)."""

from __future__ import annotations

from pathlib import Path

from ballbotnav.errors import ConfigError

_CHECKOUT = Path(__file__).resolve().parents[1]


def bundled_path(kind: str, name: str) -> Path:
    """A bundled file: ``bundled_path("maps", "lab.yaml")``, ``bundled_path("configs", "lab.yaml")``.

    The bundled maps and configs sit beside the package in the repository
    (install with ``pip install -e .``).

    Raises
    ------
    ConfigError
        If the file is not there (e.g. a non-editable install without the checkout).
    """
    path = _CHECKOUT / kind / name
    if not path.exists():
        raise ConfigError(f"bundled file {kind}/{name} not found beside the package at {_CHECKOUT}")
    return path
