"""The streamed run log: readable up to the last flush even when the writer is killed."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
from subprocess_io import read_line

from ballbotnav.artifacts import open_artifact, structure_problems
from ballbotnav.artifacts.run_io import (
    PARTIAL_SUFFIX,
    RUNNING,
    RunLogWriter,
    read_events,
)

WRITER_TIMEOUT_S = 60.0


def test_finished_log_is_complete(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    log = RunLogWriter(path, driver="sim", config_yaml="{}\n", flush_every=7)
    for k in range(30):
        log.tick(0.01 * k, np.full(8, k, dtype=float), np.array([0.0, 0.001 * k]), k // 10)
    log.event(0.05, "start", 0, "in the start domain")
    path_out = log.finish("reached_goal", "goal reached", goals_reached=1)
    assert path_out == path and not (tmp_path / ("run.h5" + PARTIAL_SUFFIX)).exists()
    with open_artifact(path, "run") as artifact:
        assert artifact.attr("/", "outcome") == "reached_goal"
        assert artifact.read("state").shape == (30, 8)
        np.testing.assert_array_equal(artifact.read("policy"), np.arange(30) // 10)
        assert read_events(artifact) == [(0.05, "start", 0, "in the start domain")]
        assert structure_problems(artifact) == []


_KILLED_WRITER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from ballbotnav.artifacts.run_io import RunLogWriter
    log = RunLogWriter(sys.argv[1], driver="serial", config_yaml="{}\\n", flush_every=10)
    k = 0
    while True:
        log.tick(0.01 * k, np.zeros(8), np.zeros(2), 0)
        if k == 100:
            print("flushed", flush=True)
        k += 1
        time.sleep(0.001)
    """
)


def test_killed_writer_leaves_a_readable_partial_log(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    writer = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout is not None
        assert read_line(writer.stdout, WRITER_TIMEOUT_S, "the writer").strip() == "flushed"
        time.sleep(0.1)
        writer.send_signal(signal.SIGKILL)
        writer.wait(timeout=WRITER_TIMEOUT_S)
    finally:
        if writer.poll() is None:
            writer.kill()
    partial = tmp_path / ("run.h5" + PARTIAL_SUFFIX)
    assert not path.exists() and partial.exists()
    with open_artifact(partial, "run") as artifact:
        assert artifact.attr("/", "outcome") == RUNNING
        ticks = artifact.read("t")
        assert ticks.size >= 100
        np.testing.assert_allclose(np.diff(ticks), 0.01)


def test_an_existing_partial_log_is_never_touched(tmp_path: Path) -> None:
    import pytest

    from ballbotnav.errors import ArtifactError

    partial = tmp_path / ("run.h5" + PARTIAL_SUFFIX)
    partial.write_bytes(b"another run's log")
    with pytest.raises(ArtifactError, match="exists"):
        RunLogWriter(tmp_path / "run.h5", driver="sim", config_yaml="{}\n")
    assert partial.read_bytes() == b"another run's log" and sorted(p.name for p in tmp_path.iterdir()) == [partial.name]


def test_partial_name_of_a_long_name_is_short_and_unique(tmp_path: Path) -> None:
    from ballbotnav.artifacts.run_io import NAME_MAX_BYTES, partial_path

    first, second = (tmp_path / (stem * 248 + ".h5") for stem in ("a", "b"))
    assert partial_path(tmp_path / "run.h5").name == "run.h5" + PARTIAL_SUFFIX
    names = {partial_path(first).name, partial_path(second).name, partial_path(tmp_path / ("a" * 247 + "x.h5")).name}
    assert len(names) == 3 and all(len(n.encode()) <= NAME_MAX_BYTES and n.endswith(PARTIAL_SUFFIX) for n in names)
    log = RunLogWriter(first, driver="sim", config_yaml="{}\n")
    log.tick(0.0, np.zeros(8), np.zeros(2), 0)
    assert log.finish("reached_goal") == first and sorted(p.name for p in tmp_path.iterdir()) == [first.name]
