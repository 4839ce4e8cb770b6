"""A small pipeline run once per session through the real command line."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from ballbotnav.bench.startup import SMALL_PALETTE_YAML
from ballbotnav.cli.app import main

SMALL_CONFIG = SMALL_PALETTE_YAML
"""The small palette and brief verification (shared with ``bench --suite startup``)."""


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
def cli_ok():
    """``cli_ok(*args)``: run ``ballbotnav ARGS`` in-process and require exit 0 (for fixtures)."""
    return _run


@pytest.fixture(scope="session")
def plan_lab(small_library: tuple[Path, Path]):
    """``plan_lab(name, *extra)``: plan the small lab graph to (2, 2) m into ``name`` beside it; returns the tree."""
    _, graph = small_library

    def plan(name: str, *extra: object) -> Path:
        output = graph.parent / name
        _run("plan", graph, "--goal", "2,2", *extra, "-o", output)
        return output

    return plan


@pytest.fixture(scope="session")
def small_tree(small_pipeline: SmallPipeline, small_library: tuple[Path, Path]) -> Path:
    """tree_corpus.h5: the tree towards (2, 2) over the small library's graph."""
    tree = small_pipeline.folder / "tree_corpus.h5"
    _run("plan", small_library[1], "--goal", "2,2", "-o", tree)
    return tree
