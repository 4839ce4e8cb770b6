"""The signal matrix: SIGINT, SIGTERM, SIGHUP and SIGKILL at a seeded time during verify, design and a run.

Each interrupted stage prints one line and exits 128 + signum (SIGKILL: killed), leaves no worker
process behind, no partial artifact under its name, and the previous artifact byte-identical.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.artifacts import file_sha256

RUNNING_BEFORE_SIGNAL_S = 2.0
"""Wait at least this long before signalling verify (its imports and first trial)."""
POOL_START_TIMEOUT_S = 30.0
"""Longest wait for a stage's worker pool to appear (slow on a loaded machine)."""
RANDOM_DELAY_S = (0.3, 1.5)
"""Signals arrive at a seeded random time in this window after the stage is running."""
RUN_START_S = 2.5
"""A run's set-up (imports, loading the tree and library) before the robot moves."""
WAIT_TIMEOUT_S = 60.0
HANGUP_GRACE_S = 1.0
"""How long a command with SIGHUP ignored must run on after a hang-up."""
ORPHAN_EXIT_TIMEOUT_S = 10.0


def _children(parent: int) -> list[int]:
    """Process ids whose parent is ``parent`` (worker pools, resource trackers)."""
    found = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit() and _parent_of(proc) == parent:
            found.append(int(proc.name))
    return found


def _parent_of(proc: Path) -> int | None:
    try:
        stat = (proc / "stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[1])


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start(command: list[str], folder: Path, hangup: signal.Handlers = signal.SIG_DFL) -> subprocess.Popen[str]:
    """Start ``ballbotnav COMMAND`` in ``folder`` with SIGHUP's disposition ``hangup`` (inherited at exec).

    A suite started under ``nohup`` would pass an ignored SIGHUP to every child, and the command line
    rightly keeps it ignored (:func:`test_hangup_stays_ignored_under_nohup`); so the disposition is set
    here, for the moment of the fork, whatever this test process inherited.
    """
    before = signal.signal(signal.SIGHUP, hangup)
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "ballbotnav", *command], cwd=folder,
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )
    finally:
        signal.signal(signal.SIGHUP, before)


def _interrupt(command: list[str], folder: Path, signum: int, *, pool: bool, delay_s: float) -> tuple[int, str, list[int]]:
    """Start ``ballbotnav COMMAND`` in ``folder``, signal it once it runs (and its pool is up), wait for it.

    Returns the exit status, stderr and the child processes it had when signalled.
    """
    stage = _start(command, folder)
    try:
        deadline = time.monotonic() + POOL_START_TIMEOUT_S
        time.sleep(delay_s)
        while pool and not _children(stage.pid) and time.monotonic() < deadline and stage.poll() is None:
            time.sleep(0.1)
        assert stage.poll() is None, f"{command[0]} finished before it could be interrupted"
        children = _children(stage.pid)
        assert not pool or children, "the worker pool had not started"
        stage.send_signal(signum)
        stage.wait(timeout=WAIT_TIMEOUT_S)
    finally:
        if stage.poll() is None:
            stage.kill()
    assert stage.stderr is not None
    return stage.returncode, stage.stderr.read(), children


def _assert_clean_interrupt(status: int, stderr: str, children: list[int], signum: int) -> None:
    if signum != signal.SIGKILL:
        assert status == 128 + signum, stderr
        assert stderr.strip().splitlines() == [f"ballbotnav: interrupted by {signal.Signals(signum).name}"]
    deadline = time.monotonic() + ORPHAN_EXIT_TIMEOUT_S
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(pid) for pid in children), "child processes outlived the interrupted command"


def _leftovers(folder: Path, expected: set[str], signum: int) -> list[str]:
    """Files that should not be there: a killed writer may leave only a hidden temporary."""
    extra = [p.name for p in folder.iterdir() if p.name not in expected]
    if signum == signal.SIGKILL:
        extra = [name for name in extra if not name.startswith(".tmp-")]
    return extra


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGKILL])
@pytest.mark.parametrize("workers", [1, 2])
def test_interrupted_verify(small_pipeline, tmp_path: Path, signum: int, workers: int) -> None:
    for name in ("primitives.h5", "policies.h5", "verified.h5"):
        shutil.copy(small_pipeline.folder / name, tmp_path / name)
    previous = tmp_path / "verified.h5"
    before = file_sha256(previous)
    long_run = tmp_path / "long.yaml"
    long_run.write_text(f"verification:\n  surface_samples: 400\n  workers: {workers}\n")  # runs for many seconds
    status, stderr, children = _interrupt(
        ["verify", "policies.h5", "-o", "verified.h5", "--config", "long.yaml", "--no-progress"],
        tmp_path, signum, pool=workers > 1, delay_s=RUNNING_BEFORE_SIGNAL_S,
    )
    _assert_clean_interrupt(status, stderr, children, signum)
    assert file_sha256(previous) == before
    assert _leftovers(tmp_path, {"long.yaml", "policies.h5", "primitives.h5", "verified.h5"}, signum) == []


@pytest.mark.slow
def test_hangup_stays_ignored_under_nohup(small_pipeline, tmp_path: Path) -> None:
    """A command started with SIGHUP ignored (``nohup``) runs on through a hang-up; SIGTERM still ends it."""
    for name in ("primitives.h5", "policies.h5"):
        shutil.copy(small_pipeline.folder / name, tmp_path / name)
    (tmp_path / "long.yaml").write_text("verification:\n  surface_samples: 400\n  workers: 1\n")
    stage = _start(
        ["verify", "policies.h5", "-o", "verified.h5", "--config", "long.yaml", "--no-progress"], tmp_path, signal.SIG_IGN
    )
    try:
        time.sleep(RUNNING_BEFORE_SIGNAL_S)
        assert stage.poll() is None, "verify finished before the hang-up"
        stage.send_signal(signal.SIGHUP)
        time.sleep(HANGUP_GRACE_S)
        assert stage.poll() is None, "an ignored SIGHUP ended the command"
        stage.send_signal(signal.SIGTERM)
        stage.wait(timeout=WAIT_TIMEOUT_S)
    finally:
        if stage.poll() is None:
            stage.kill()
    assert stage.returncode == 128 + signal.SIGTERM
    assert not (tmp_path / "verified.h5").exists()


SLOW_PALETTE = """\
primitives:
  primitives:
    - {name: rest, role: trim, steps: [0, 0]}
    - {name: move_x1, role: maneuver, steps: [1, 0], duration_s: 2.5}
    - {name: move_x2, role: maneuver, steps: [2, 0], duration_s: 4.0}
    - {name: move_diag1, role: maneuver, steps: [1, 1], duration_s: 3.0}
"""


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_interrupted_design_with_a_worker_pool(tmp_path: Path, signum: int) -> None:
    previous = tmp_path / "primitives.h5"
    previous.write_bytes(b"an earlier artifact, to be left alone")
    before = file_sha256(previous)
    (tmp_path / "palette.yaml").write_text(SLOW_PALETTE)
    delay = float(np.random.default_rng(int(signum)).uniform(*RANDOM_DELAY_S))
    status, stderr, children = _interrupt(
        ["design-primitives", "-c", "palette.yaml", "-j", "2", "-o", "primitives.h5", "--no-progress"],
        tmp_path, signum, pool=True, delay_s=delay,
    )
    _assert_clean_interrupt(status, stderr, children, signum)
    assert file_sha256(previous) == before
    assert _leftovers(tmp_path, {"palette.yaml", "primitives.h5"}, signum) == []


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_interrupted_simulate(small_tree: Path, tmp_path: Path, signum: int) -> None:
    """A run interrupted mid-way: one line, and no finished log pretending it completed."""
    for path in small_tree.parent.glob("*.h5"):
        shutil.copy(path, tmp_path / path.name)
    (tmp_path / "slow.yaml").write_text("sim:\n  real_time: true\n")  # robot time at wall-clock pace
    delay = float(np.random.default_rng(int(signum) + 100).uniform(*RANDOM_DELAY_S))
    status, stderr, children = _interrupt(
        ["run", "--driver", "sim", small_tree.name, "--start", "3,2", "-c", "slow.yaml", "-o", "run.h5"],
        tmp_path, signum, pool=False, delay_s=delay + RUN_START_S,
    )
    _assert_clean_interrupt(status, stderr, children, signum)
    assert not (tmp_path / "run.h5").exists()  # only a complete run is renamed to its name
