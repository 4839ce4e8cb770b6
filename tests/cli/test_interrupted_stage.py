"""An interrupted stage (SIGINT or SIGKILL) leaves no partial artifact and the previous one intact."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ballbotnav.artifacts import file_sha256

RUNNING_BEFORE_SIGNAL_S = 2.0
WAIT_TIMEOUT_S = 60.0
ORPHAN_EXIT_TIMEOUT_S = 10.0


@pytest.mark.slow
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
    stage = subprocess.Popen(
        [sys.executable, "-m", "ballbotnav", "verify", str(tmp_path / "policies.h5"), "-o", str(previous),
         "--config", str(long_run), "--no-progress"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        time.sleep(RUNNING_BEFORE_SIGNAL_S)
        assert stage.poll() is None, "verify finished before it could be interrupted"
        children = _children(stage.pid)
        assert workers == 1 or children, "the worker pool had not started"
        stage.send_signal(signum)
        stage.wait(timeout=WAIT_TIMEOUT_S)
    finally:
        if stage.poll() is None:
            stage.kill()
    if signum != signal.SIGKILL:
        assert stage.returncode == 128 + signum
        assert stage.stderr is not None
        lines = stage.stderr.read().strip().splitlines()
        assert lines == [f"ballbotnav: interrupted by {signal.Signals(signum).name}"]
    deadline = time.monotonic() + ORPHAN_EXIT_TIMEOUT_S
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(pid) for pid in children), "worker processes outlived the interrupted verify"
    assert file_sha256(previous) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.yaml", "policies.h5", "primitives.h5", "verified.h5"]
