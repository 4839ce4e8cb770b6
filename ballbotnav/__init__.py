"""ballbotnav: integrated planning and control for balancing mobile robots.

Sequential composition of verified motion policies for the ballbot: motion
primitives from an optimal shape trajectory planner, time-varying LQR tracking
laws, verified ellipsoidal domains, a library tiled over a 2D map, the
gracefully-prepares graph, a single-goal Dijkstra tree and a hybrid supervisor.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ballbotnav")
except PackageNotFoundError:  # pragma: no cover - running from a bare source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
