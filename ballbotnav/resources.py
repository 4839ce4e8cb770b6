"""Where the bundled data lives (maps, configs).

In a source checkout (``pip install -e .``) the bundled maps and configs sit
beside the package; a regular install (``pip install .`` or a wheel) puts the
same files under ``<prefix>/share/ballbotnav/`` (the ``data-files`` of
pyproject.toml), where ``<prefix>`` is the environment's or, for
``pip install --user``, the user base.
"""

from __future__ import annotations

import site
import sys
from pathlib import Path

from ballbotnav.errors import ConfigError

_CHECKOUT = Path(__file__).resolve().parents[1]
_SHARE = Path("share") / "ballbotnav"


def bundled_roots() -> tuple[Path, ...]:
    """Folders searched for bundled files, in order: the checkout, then the installed data."""
    return (_CHECKOUT, Path(sys.prefix) / _SHARE, Path(site.getuserbase()) / _SHARE)


def bundled_path(kind: str, name: str) -> Path:
    """A bundled file: ``bundled_path("maps", "lab.yaml")``, ``bundled_path("configs", "lab.yaml")``.

    Raises
    ------
    ConfigError
        If no root of :func:`bundled_roots` has the file.
    """
    roots = bundled_roots()
    for root in roots:
        path = root / kind / name
        if path.exists():
            return path
    raise ConfigError(f"bundled file {kind}/{name} not found in {', '.join(str(r) for r in roots)}")
