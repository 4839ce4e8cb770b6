"""ballbotnav: integrated planning and control for balancing mobile robots.

Sequential composition of verified motion policies for the ballbot: motion
primitives from an optimal shape trajectory planner, time-varying LQR tracking
laws, verified ellipsoidal domains, a library tiled over a 2D map, the
gracefully-prepares graph, a single-goal Dijkstra tree and a hybrid supervisor.

``__version__`` is looked up in the installed metadata on first use (importing
:mod:`importlib.metadata` costs tens of milliseconds of every start-up).
"""

from __future__ import annotations

import functools

__all__ = ["__version__"]


@functools.cache
def _installed_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ballbotnav")
    except PackageNotFoundError:  # pragma: no cover - running from a bare source tree
        return "0.0.0+unknown"


def __getattr__(name: str) -> str:
    if name == "__version__":
        return _installed_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
