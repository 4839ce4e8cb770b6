"""``ballbotnav demo`` on the reduced CI config: every experiment succeeds, a second run reuses the stages."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

CI_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "ci-demo.yaml"
PIPELINE_STAGES = ("primitives", "policies", "verified", "library", "graph", "library_loop", "graph_loop")
FIGURES = ("primitives.png", "primitive_families.png", "policy_domains.png", "library.png", "graph.png", "tree.png",
           "point_point.png", "point_point_angles.png", "drag.png", "drag_angles.png", "surveillance.png",
           "surveillance_angles.png")
MIN_FIGURE_BYTES = 5_000


@pytest.mark.slow
def test_demo_runs_the_experiments_and_reuses_current_artifacts(run_cli, tmp_path: Path) -> None:
    out = tmp_path / "demo"
    first = run_cli("demo", "--out", out, "--config", CI_CONFIG, "--no-progress", "--json")
    assert first.code == 0, first.stderr
    summary = json.loads(first.stdout)
    assert set(summary["outcomes"].values()) == {"reached_goal"}
    assert len([k for k in summary["outcomes"] if k.startswith("point_point")]) == 4
    assert summary["instances"] > 0 and summary["edges"] > 0
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > MIN_FIGURE_BYTES, name
    drag = run_cli("inspect", out / "drag.h5", "--json")
    assert json.loads(drag.stdout)["attributes"]["outcome"] == "reached_goal"
    assert run_cli("check", *(out / f"{stage}.h5" for stage in PIPELINE_STAGES)).code == 0

    second = json.loads(run_cli("demo", "--out", out, "--config", CI_CONFIG, "--no-progress", "--json").stdout)
    reused = {step["name"]: step["reused"] for step in second["steps"]}
    assert all(reused[stage] for stage in PIPELINE_STAGES)
    _a_library_of_another_map_is_not_current(out)


def _a_library_of_another_map_is_not_current(out: Path) -> None:
    """The map is no artifact: the library's recorded map hash decides whether the library step may be skipped."""
    from ballbotnav.experiments.demo import _current, map_path
    from ballbotnav.stages import library as library_stage
    from ballbotnav.stages.settings import load_config, sections_yaml

    config = load_config(CI_CONFIG)
    recorded = sections_yaml(config, *library_stage.INSTANTIATE_SECTIONS)
    library = out / "library.h5"
    for name, current in ((config.demo.map, True), (config.demo.surveillance_map, False)):
        occupancy = library_stage.read_map(map_path(name))
        same_map = lambda artifact, sha=occupancy.sha256: artifact.attr("/", "map_sha256") == sha  # noqa: E731
        assert _current(library, "library", recorded, [out / "verified.h5"], same_map) is current, name
