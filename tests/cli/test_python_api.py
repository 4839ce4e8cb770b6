"""The Python API of examples/api_example.py makes the same artifacts as the command line."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.stages.settings import load_config

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "api_example.py"
STAGES = ("primitives", "policies", "verified", "library", "graph", "tree")


def _example():
    spec = importlib.util.spec_from_file_location("api_example", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_api_example_writes_what_the_command_line_writes(small_pipeline, small_library, plan_lab, tmp_path: Path) -> None:
    outcome = _example().main(tmp_path, load_config(small_pipeline.config))
    assert outcome == "reached_goal"
    library, graph = small_library
    made_by_cli = {
        "primitives": small_pipeline.primitives,
        "policies": small_pipeline.policies,
        "verified": small_pipeline.verified,
        "library": library,
        "graph": graph,
        "tree": plan_lab("tree_api_compare.h5"),
    }
    for stage in STAGES:
        with open_artifact(tmp_path / f"{stage}.h5", stage) as api, open_artifact(made_by_cli[stage], stage) as cli:
            assert api.provenance.config_yaml == cli.provenance.config_yaml, stage
            assert [r.sha256 for r in api.provenance.inputs] != [] or stage == "primitives", stage
    with open_artifact(tmp_path / "run.h5", "run") as run:
        assert [r.path for r in run.provenance.inputs] == ["tree.h5"]
