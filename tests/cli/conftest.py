"""A small pipeline run once per session through the real command line."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from ballbotnav.cli.app import main

SMALL_CONFIG = """\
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
  workers: 1
"""


@dataclass(frozen=True)
class SmallPipeline:
    """Artifacts of the small palette, made once per session."""

    folder: Path
    config: Path
    primitives: Path
    policies: Path
    verified: Path


def _run(*args: object) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in args])
    assert exit_info.value.code in (0, None), f"ballbotnav {' '.join(map(str, args))} failed"


@pytest.fixture(scope="session")
def small_pipeline(tmp_path_factory: pytest.TempPathFactory) -> SmallPipeline:
    folder = tmp_path_factory.mktemp("pipeline")
    config = folder / "small.yaml"
    config.write_text(SMALL_CONFIG)
    pipeline = SmallPipeline(folder, config, folder / "primitives.h5", folder / "policies.h5", folder / "verified.h5")
    _run("design-primitives", "-c", config, "-o", pipeline.primitives, "-j", "1", "--no-progress")
    _run("synthesize-policies", pipeline.primitives, "-c", config, "-o", pipeline.policies, "--no-progress")
    _run("verify", pipeline.policies, "-c", config, "-o", pipeline.verified, "--no-progress")
    return pipeline


LAB_MAP = Path(__file__).resolve().parents[2] / "maps" / "lab.yaml"


@pytest.fixture(scope="session")
def small_library(small_pipeline: SmallPipeline) -> tuple[Path, Path]:
    """library.h5 and graph.h5 of the small palette on the bundled lab map."""
    library = small_pipeline.folder / "library.h5"
    graph = small_pipeline.folder / "graph.h5"
    _run("instantiate", small_pipeline.verified, "--map", LAB_MAP, "-o", library, "--no-progress")
    _run("graph", library, "-o", graph)
    return library, graph


@pytest.fixture(scope="session")
def small_tree(small_pipeline: SmallPipeline, small_library: tuple[Path, Path]) -> Path:
    """tree_corpus.h5: the tree towards (2, 2) over the small library's graph."""
    tree = small_pipeline.folder / "tree_corpus.h5"
    _run("plan", small_library[1], "--goal", "2,2", "-o", tree)
    return tree
