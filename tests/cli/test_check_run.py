"""``check run.h5`` audits the run log: each tampering of a real log is found and named (exit 1)."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import h5py
import numpy as np
import pytest

EXIT_PROBLEMS = 1
TAMPERED_TICK = 10
IMPOSSIBLE_ROLL_RAD = 1.5
TICK_S = 0.01
"""The simulated robot's outer period (s)."""


@pytest.fixture(scope="module")
def run_log(plan_lab, cli_ok) -> Path:
    tree = plan_lab("tree_check_run.h5")
    run = tree.with_name("run_check_run.h5")
    cli_ok("simulate", tree, "--start", "3,2", "-o", run)
    return run


@pytest.fixture
def copy(run_log: Path, request: pytest.FixtureRequest) -> Iterator[Path]:
    """A copy of the run log beside it (so that its provenance chain stays sound), removed afterwards."""
    target = run_log.with_name(f"run_tampered_{request.node.name}.h5".replace("[", "_").replace("]", ""))
    shutil.copy(run_log, target)
    yield target
    target.unlink(missing_ok=True)


def _nan_state(handle: h5py.File) -> None:
    handle["state"][TAMPERED_TICK, 2] = np.nan


def _roll(handle: h5py.File) -> None:
    handle["state"][TAMPERED_TICK, 4] = IMPOSSIBLE_ROLL_RAD


def _banana(handle: h5py.File) -> None:
    handle.attrs["outcome"] = "banana"


def _unordered_events(handle: h5py.File) -> None:
    events = handle["events"][()]
    assert events.size >= 2
    handle["events"][...] = events[::-1]


def _bad_policy(handle: h5py.File) -> None:
    handle["policy"][TAMPERED_TICK] = 10**6


def _bad_event_node(handle: h5py.File) -> None:
    events = handle["events"][()]
    events["node"][0] = -7
    handle["events"][...] = events


def _no_arrival(handle: h5py.File) -> None:
    assert handle.attrs["outcome"] == "reached_goal"
    handle.attrs["arrival_s"] = np.nan


def _late_arrival(handle: h5py.File) -> None:
    handle.attrs["arrival_s"] = float(handle["t"][-1] - handle["t"][0]) + 1.0


def _fell_with_roll(handle: h5py.File) -> None:
    _roll(handle)
    handle.attrs["outcome"] = "fell"


TAMPERINGS: dict[str, tuple[Callable[[h5py.File], None], str]] = {
    "nan_state": (_nan_state, "'state' is not finite"),
    "roll_1.5_rad": (_roll, "roll 1.5 rad"),
    "outcome_banana": (_banana, "outcome 'banana'"),
    "unordered_events": (_unordered_events, "event(s) out of time order"),
    "policy_index": (_bad_policy, "'policy' holds 1 index(es) outside"),
    "event_node": (_bad_event_node, "'events node' holds 1 index(es) outside"),
    "no_arrival": (_no_arrival, "no arrival time"),
    "late_arrival": (_late_arrival, "lies outside the logged ticks"),
}


@pytest.mark.parametrize("name", TAMPERINGS)
def test_tampered_run_log_fails_check(run_cli, copy: Path, name: str) -> None:
    tamper, fragment = TAMPERINGS[name]
    with h5py.File(copy, "a") as handle:
        tamper(handle)
    result = run_cli("check", copy)
    assert result.code == EXIT_PROBLEMS, (result.stdout, result.stderr)
    assert fragment in result.stdout + result.stderr and str(copy) in result.stdout + result.stderr
    assert "Traceback" not in result.stderr


def test_untampered_run_log_passes_check(run_cli, run_log: Path) -> None:
    result = run_cli("check", run_log)
    assert result.code == 0, (result.stdout, result.stderr)


def test_run_log_records_the_arrival_before_the_hold(run_log: Path) -> None:
    from ballbotnav.artifacts import open_artifact
    from ballbotnav.artifacts.run_io import read_run

    with open_artifact(run_log, "run") as artifact:
        log = read_run(artifact)
    reached = [(t, node) for t, kind, node in zip(log.events.time_s, log.events.kind, log.events.node)
               if kind == "goal_reached"]
    assert log.outcome == "reached_goal" and log.arrival_s == pytest.approx(reached[-1][0] - log.t[0])
    # the goal trim holds from the arrival to the end of its timer, then the robot balances
    arrival = int(np.searchsorted(log.t, reached[-1][0]))
    assert np.all(log.policy[arrival:-1] == reached[-1][1]) and log.policy[-1] == -1
    assert log.t[-1] - log.t[0] > log.arrival_s + TICK_S


def test_a_log_without_an_arrival_time_fails_the_schema(run_cli, copy: Path) -> None:
    with h5py.File(copy, "a") as handle:
        del handle.attrs["arrival_s"]
    result = run_cli("check", copy)
    assert result.code == EXIT_PROBLEMS and "missing root attribute 'arrival_s'" in result.stdout + result.stderr
    assert "no arrival time" not in result.stdout + result.stderr


def test_a_recorded_fall_lifts_the_lean_check(run_cli, copy: Path) -> None:
    from ballbotnav.runtime.execution import OUTCOMES

    assert "fell" in OUTCOMES
    with h5py.File(copy, "a") as handle:
        _fell_with_roll(handle)
    assert run_cli("check", copy).code == 0
