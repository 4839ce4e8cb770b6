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

EXIT_INTERRUPTED = 130
RUNNING_BEFORE_SIGNAL_S = 2.0
WAIT_TIMEOUT_S = 60.0


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_verify(small_pipeline, tmp_path: Path, signum: int) -> None:
    for name in ("primitives.h5", "policies.h5", "verified.h5"):
        shutil.copy(small_pipeline.folder / name, tmp_path / name)
    previous = tmp_path / "verified.h5"
    before = file_sha256(previous)
    long_run = tmp_path / "long.yaml"
    long_run.write_text("verification:\n  surface_samples: 400\n  workers: 1\n")  # runs for many seconds
    stage = subprocess.Popen(
        [sys.executable, "-m", "ballbotnav", "verify", str(tmp_path / "policies.h5"), "-o", str(previous),
         "--config", str(long_run), "--no-progress"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        time.sleep(RUNNING_BEFORE_SIGNAL_S)
        assert stage.poll() is None, "verify finished before it could be interrupted"
        stage.send_signal(signum)
        stage.wait(timeout=WAIT_TIMEOUT_S)
    finally:
        if stage.poll() is None:
            stage.kill()
    if signum == signal.SIGINT:
        assert stage.returncode == EXIT_INTERRUPTED
        assert stage.stderr is not None and "Traceback" not in stage.stderr.read()
    assert file_sha256(previous) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.yaml", "policies.h5", "primitives.h5", "verified.h5"]
