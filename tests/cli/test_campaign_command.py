"""``campaign`` on the small lab library: determinism, consistent aggregates, zero pushes, bad arguments."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.artifacts.library_io import load_graph, load_library
from ballbotnav.artifacts.tree_io import load_tree, upstream_path
from ballbotnav.experiments.campaign import PUSH_DURATION_S, run_campaign
from ballbotnav.stages.settings import load_config

EXIT_USER_ERROR = 2
RUNS = 3
MAX_FORCE_N = 15.0
START = "3,2"
TIME_TOL_S = 1e-9


@pytest.fixture(scope="module")
def tree(small_library) -> Path:
    from ballbotnav.cli.app import main

    _, graph = small_library
    output = graph.parent / "tree_campaign.h5"
    with pytest.raises(SystemExit) as exit_info:
        main(["plan", str(graph), "--goal", "2,2", "-o", str(output)])
    assert exit_info.value.code in (0, None)
    return output


@pytest.fixture(scope="module")
def artifacts(tree: Path):  # type: ignore[no-untyped-def]
    plan_tree, tree_artifact = load_tree(tree)
    _, graph_artifact = load_graph(upstream_path(tree_artifact, "graph"))
    library, occupancy, _ = load_library(upstream_path(graph_artifact, "library"))
    return library, plan_tree, occupancy


def _campaign(run_cli, tree: Path, *args: str) -> dict:  # type: ignore[no-untyped-def]
    result = run_cli("campaign", tree, "--start", START, "--no-progress", "--json", *args)
    assert result.code == 0, result.stderr
    return json.loads(result.stdout)


@pytest.mark.slow
def test_same_seed_same_campaign_and_aggregates_match_rows(run_cli, tree: Path) -> None:
    first = _campaign(run_cli, tree, "--runs", str(RUNS), "--seed", "7", "--max-force", str(MAX_FORCE_N))
    again = _campaign(run_cli, tree, "--runs", str(RUNS), "--seed", "7", "--max-force", str(MAX_FORCE_N))
    other = _campaign(run_cli, tree, "--runs", str(RUNS), "--seed", "8", "--max-force", str(MAX_FORCE_N))
    assert first == again
    assert [r["force_xy_n"] for r in first["rows"]] != [r["force_xy_n"] for r in other["rows"]]
    rows = first["rows"]
    assert len(rows) == RUNS and first["starts"] == [[3.0, 2.0]]
    nominal = first["nominal_s"][0]
    for row in rows:
        assert 0.0 <= row["peak_force_n"] <= MAX_FORCE_N
        assert PUSH_DURATION_S[0] <= row["push_duration_s"] <= PUSH_DURATION_S[1]
        assert 0.0 <= row["push_start_s"] <= nominal - row["push_duration_s"] + TIME_TOL_S
        assert math.isclose(row["impulse_ns"], row["peak_force_n"] * row["push_duration_s"])
        assert row["fell"] == (row["peak_lean_deg"] > first["lean_limit_deg"])
    for name, subset in (("overall", rows), ("within_reach", [r for r in rows if r["in_reach"]]),
                         ("beyond_reach", [r for r in rows if not r["in_reach"]])):
        part = first[name]
        assert part["runs"] == len(subset)
        assert part["successes"] == sum(r["outcome"] == "reached_goal" for r in subset)
        assert part["falls"] == sum(r["fell"] for r in subset)
    recovered = [r for r in rows if r["outcome"] == "reached_goal" and not r["fell"]]
    assert first["largest_recovered_force_n"] == max((r["peak_force_n"] for r in recovered), default=0.0)
    assert first["largest_recovered_impulse_ns"] == max((r["impulse_ns"] for r in recovered), default=0.0)
    times = [r["recovery_s"] for r in recovered if r["recovery_s"] is not None]
    assert first["recovery_s_max"] == (max(times) if times else None)


def test_zero_force_campaign_always_succeeds(small_library, artifacts) -> None:  # type: ignore[no-untyped-def]
    library, plan_tree, occupancy = artifacts
    config = load_config(small_library[0].parent / "small.yaml")
    report = run_campaign(config, library, plan_tree, occupancy, runs=2, seed=0, starts=np.array([[3.0, 2.0]]),
                          max_force=0.0)
    assert report.overall.runs == 2 and report.overall.success_rate == 1.0 and report.overall.falls == 0
    assert report.within_reach.runs == 2 and report.beyond_reach.runs == 0
    # no push: a policy is active throughout, so recovery is the wait for the first tick after the push's end
    assert all(0.0 <= row.recovery_s <= config.sim.outer_period_s + TIME_TOL_S for row in report.rows)
    assert all(not row.fell and row.peak_force_n == 0.0 for row in report.rows)
    assert report.nominal_outcomes == ("reached_goal",)


def test_bad_arguments_exit_2_with_one_line(run_cli, tree: Path) -> None:
    for args, fragment in (
        (("--runs", "0"), "--runs"),
        (("--start", "1,b"), "not a number"),
        (("--start", "3,2", "--max-force", "-1"), "--max-force"),
    ):
        result = run_cli("campaign", tree, *args, "--no-progress")
        assert result.code == EXIT_USER_ERROR, result.stderr
        assert fragment in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_drag_campaign_draws_ramped_pulls(run_cli, tree: Path) -> None:
    from ballbotnav.experiments.campaign import DRAG_DURATION_S, DRAG_RAMP_S

    report = _campaign(run_cli, tree, "--runs", "2", "--seed", "3", "--max-force", str(MAX_FORCE_N), "--drag")
    assert report["kind"] == "drag"
    pushes = _campaign(run_cli, tree, "--runs", "2", "--seed", "3", "--max-force", str(MAX_FORCE_N))
    assert pushes["kind"] == "push"
    for row in report["rows"]:
        assert row["kind"] == "drag"
        assert DRAG_DURATION_S[0] <= row["push_duration_s"] <= DRAG_DURATION_S[1]
        assert math.isclose(row["impulse_ns"], row["peak_force_n"] * (row["push_duration_s"] - DRAG_RAMP_S))
    assert [r["push_duration_s"] for r in report["rows"]] != [r["push_duration_s"] for r in pushes["rows"]]
