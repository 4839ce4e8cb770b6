"""Benchmark suites behind ``ballbotnav bench`` and the scripts in ``benchmarks/``.

Each suite is a function ``run(repeat=...) -> dict`` of figures (medians of
``repeat`` runs) that include the targets they are measured against. Speed
targets live here and in ``benchmarks/``, never in unit tests.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Suite = Callable[..., dict[str, Any]]


def suites() -> dict[str, Suite]:
    """Every benchmark suite by name, in pipeline order (imported lazily)."""
    from ballbotnav.bench import (
        arrival,
        library,
        limit,
        model,
        obstacles,
        planning,
        primitives,
        reach,
        scale,
        sim2sim,
        startup,
        verify,
    )

    return {
        "model": model.run,
        "primitives": primitives.run,
        "verify": verify.run,
        "library": library.run,
        "planning": planning.run,
        "reach": reach.run,
        "obstacles": obstacles.run,
        "startup": startup.run,
        "limit": limit.run,
        "arrival": arrival.run,
        "scale": scale.run,
        "sim2sim": sim2sim.run,
    }
