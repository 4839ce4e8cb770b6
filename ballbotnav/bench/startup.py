"""Benchmark of the command line's start-up: whole processes, as a user types them.

Measures (medians of at least :data:`STARTUP_RUNS` runs, each a fresh
``python -m ballbotnav`` process, with compiled modules cached as an
installed package has them — see :func:`_environment`):

* ``ballbotnav --version`` (target: at most 0.3 s);
* ``ballbotnav --help`` (target: at most 0.3 s);
* ``ballbotnav plan graph.h5 --goal 2,2 --no-reach`` (the tree alone, no reach estimate) on the bundled lab map (target: at
  most 0.8 s), on two graphs made once by the real command line (the set-up
  is timed and reported but is not a target):

  - ``plan_lab_s``: a small palette (rest, cruise, one move, a start and a
    stop along x, verified briefly) at one scale;
  - ``plan_lab_multiscale_s``: the default palette with a short verification
    that still builds the scale ladder, tiled at every rung on the default
    three grids — a library of the size the default pipeline makes (about
    20 000 instances), which is what a user's ``plan`` loads.

Run::

    ballbotnav bench --suite startup [--json]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ballbotnav.bench.timing import median_time
from ballbotnav.errors import ConfigError
from ballbotnav.resources import bundled_path

STARTUP_RUNS = 5
"""Fewest processes timed per figure (the median is reported)."""

VERSION_TARGET_S = 0.3
HELP_TARGET_S = 0.3
PLAN_TARGET_S = 0.8

LAB_GOAL = "2,2"
"""Goal of the timed ``plan`` on the lab (m)."""

SMALL_PALETTE_YAML = """\
primitives:
  primitives:
    - {name: rest, role: trim, steps: [0, 0]}
    - {name: cruise_x, role: trim, steps: [1, 0], start_velocity: [0.25, 0.0], end_velocity: [0.25, 0.0]}
    - {name: move_x1, role: maneuver, steps: [1, 0], duration_s: 2.5}
    - {name: start_x, role: maneuver, steps: [1, 0], end_velocity: [0.25, 0.0], duration_s: 4.0}
    - {name: stop_x, role: maneuver, steps: [1, 0], start_velocity: [0.25, 0.0], duration_s: 4.0}
verification:
  surface_samples: 12
  interior_samples: 4
  screening_samples: 8
  quarter_turn: false
  bisection_steps: 1
  max_scale_m: 0.15
  ladder: false
  workers: 1
"""
"""The palette and verification of the set-up graph: small, so that the set-up takes seconds."""


MULTISCALE_YAML = """\
verification:
  surface_samples: 4
  interior_samples: 2
  screening_samples: 2
  switch_samples: 2
  bisection_steps: 1
"""
"""The default pipeline with few verification samples: the ladder's rungs, not its statistics, set the library size."""


def _environment(bytecode_cache: Path | None = None) -> dict[str, str]:
    """This process's environment, with this ballbotnav first on the child's import path.

    With ``bytecode_cache``, the children cache compiled modules there
    (``PYTHONPYCACHEPREFIX``) even where the environment turns caching off
    (``PYTHONDONTWRITEBYTECODE``, as some CI images do): an installed
    ballbotnav has its bytecode compiled at install time, so a start-up figure
    that recompiled every module on every call would measure the compiler,
    not what a user waits for. The first untimed call fills the cache.
    """
    source_root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (source_root, env.get("PYTHONPATH", "")) if p)
    if bytecode_cache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(bytecode_cache)
    return env


def _ballbotnav(args: Sequence[str | Path], env: dict[str, str], cwd: Path) -> None:
    """Run ``python -m ballbotnav ARGS`` in ``cwd`` to completion; a failure is a :class:`ConfigError`.

    ``cwd`` should hold no other ``ballbotnav`` package: ``python -m`` imports from it first.
    """
    command = [sys.executable, "-m", "ballbotnav", *map(str, args)]
    done = subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise ConfigError(f"bench startup: 'ballbotnav {' '.join(map(str, args))}' exited {done.returncode}: {last}")


def _lab_graph(folder: Path, env: dict[str, str], config_yaml: str = SMALL_PALETTE_YAML) -> Path:
    """graph.h5 of the palette of ``config_yaml`` on the bundled lab map, made by the command line in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    config = folder / "config.yaml"
    config.write_text(config_yaml, encoding="utf-8")
    steps = (
        ("design-primitives", "-c", config, "--no-progress", "-o", folder / "primitives.h5"),
        ("synthesize-policies", folder / "primitives.h5", "-c", config, "--no-progress", "-o", folder / "policies.h5"),
        ("verify", folder / "policies.h5", "-c", config, "--no-progress", "-o", folder / "verified.h5"),
        ("instantiate", folder / "verified.h5", "--map", bundled_path("maps", "lab.yaml"), "--no-progress",
         "-o", folder / "library.h5"),
        ("graph", folder / "library.h5", "-o", folder / "graph.h5"),
    )
    for step in steps:
        _ballbotnav(step, env, folder)
    return folder / "graph.h5"


def _plan(graph: Path, folder: Path) -> list[str | Path]:
    return ["plan", graph, "--goal", LAB_GOAL, "--no-reach", "-o", folder / "tree.h5"]


def run(
    repeat: int = STARTUP_RUNS, *, graph: Path | None = None, multiscale_graph: Path | None = None
) -> dict[str, Any]:
    """Median whole-process times of ``--version``, ``--help`` and ``plan`` on the lab, with targets.

    Parameters
    ----------
    repeat
        Processes per figure; at least :data:`STARTUP_RUNS` are run.
    graph, multiscale_graph
        Lab ``graph.h5`` files to plan on (small palette, default multi-scale);
        None makes them (the set-up).

    Returns
    -------
    dict
        ``version_s``, ``help_s``, ``plan_lab_s``, ``plan_lab_multiscale_s`` (medians, s), their ``*_target_s``,
        ``runs`` and ``setup_s`` (making the lab graph, once).
    """
    runs = max(int(repeat), STARTUP_RUNS)
    with tempfile.TemporaryDirectory(prefix="ballbotnav-bench-startup-") as temporary:
        folder = Path(temporary)
        env = _environment(folder / "pycache")
        started = time.perf_counter()
        graph = _lab_graph(folder / "small", env) if graph is None else Path(graph).resolve()
        multiscale = _lab_graph(folder / "multiscale", env, MULTISCALE_YAML) if multiscale_graph is None else Path(
            multiscale_graph
        ).resolve()
        setup_s = time.perf_counter() - started
        for warm_up in (["--version"], _plan(graph, folder)):  # fills the bytecode cache (the set-up may be skipped)
            _ballbotnav(warm_up, env, folder)
        version_s, _ = median_time(lambda: _ballbotnav(["--version"], env, folder), runs)
        help_s, _ = median_time(lambda: _ballbotnav(["--help"], env, folder), runs)
        plan_s, _ = median_time(lambda: _ballbotnav(_plan(graph, folder), env, folder), runs)
        multiscale_s, _ = median_time(lambda: _ballbotnav(_plan(multiscale, folder), env, folder), runs)
    return {
        "version_s": version_s,
        "version_target_s": VERSION_TARGET_S,
        "help_s": help_s,
        "help_target_s": HELP_TARGET_S,
        "plan_lab_s": plan_s,
        "plan_lab_target_s": PLAN_TARGET_S,
        "plan_lab_multiscale_s": multiscale_s,
        "plan_lab_multiscale_target_s": PLAN_TARGET_S,
        "runs": runs,
        "setup_s": setup_s,
    }
