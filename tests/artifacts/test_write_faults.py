"""File-system faults while writing artifacts and run logs: one-line ArtifactError naming the path,
no temporary left, the previous file byte-identical, no crash.

The real cases mount a small tmpfs (root only; skipped where it cannot be
mounted) and fill it, or remount it read-only; the others make one ``os``
function fail with one errno.
"""

from __future__ import annotations

import contextlib
import errno
import os
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.artifacts import file_sha256, open_artifact, store, write_artifact
from ballbotnav.artifacts.run_io import RunLogWriter
from ballbotnav.errors import ArtifactError

TMPFS_SIZE = "1m"
BIG_FLOATS = 400_000
"""3.2 MB of float64: more than the tmpfs holds."""
TICKS = 100_000
"""More run-log ticks than the tmpfs holds."""


def small_artifact(path: Path, values: int = 10) -> Path:
    with write_artifact(path, "tree", config_yaml="{}\n") as out:
        out.attrs(goal_node=0, goal_state=[0.0, 0.0, 0.0, 0.0], criterion="time")
        out.dataset("next", np.full(values, -1), units="index")
        out.dataset("cost_to_go", np.zeros(values), units="s")
    return path


@contextlib.contextmanager
def tmpfs(folder: Path, options: str = f"size={TMPFS_SIZE}") -> Iterator[Path]:
    """A fresh tmpfs mounted on ``folder`` (skips the test where that is impossible); always unmounted."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    folder.mkdir(exist_ok=True)
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {mounted.stderr.decode(errors='replace').strip()}")
    try:
        yield folder
    finally:
        if subprocess.run(["umount", str(folder)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(folder)], capture_output=True)


def assert_one_line_naming(exc: pytest.ExceptionInfo[ArtifactError], path: Path, reason: str) -> None:
    text = str(exc.value)
    assert "\n" not in text and str(path) in text and reason in text, text


def test_full_disk_keeps_the_previous_artifact(tmp_path: Path) -> None:
    with tmpfs(tmp_path / "disk") as disk:
        target = small_artifact(disk / "tree.h5")
        before = file_sha256(target)
        for compress in (False, True):
            with pytest.raises(ArtifactError) as failure:
                with write_artifact(target, "tree", config_yaml="{}\n") as out:
                    out.dataset("next", np.random.default_rng(0).random(BIG_FLOATS), units="1", compress=compress)
            assert_one_line_naming(failure, target, "no space left on device")
            assert file_sha256(target) == before
            assert sorted(p.name for p in disk.iterdir()) == ["tree.h5"]


def test_read_only_disk_is_one_line(tmp_path: Path) -> None:
    with tmpfs(tmp_path / "disk") as disk:
        target = small_artifact(disk / "tree.h5")
        before = file_sha256(target)
        subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
        with pytest.raises(ArtifactError) as failure:
            small_artifact(target)
        assert_one_line_naming(failure, target, "read-only file system")
        with pytest.raises(ArtifactError) as failure:
            RunLogWriter(disk / "run.h5", driver="sim", config_yaml="{}\n")
        assert_one_line_naming(failure, disk / "run.h5", "read-only file system")
        assert file_sha256(target) == before
        assert sorted(p.name for p in disk.iterdir()) == ["tree.h5"]


_FULL_DISK_RUN = textwrap.dedent(
    """
    import sys
    import numpy as np
    from ballbotnav.artifacts.run_io import RunLogWriter
    from ballbotnav.errors import ArtifactError
    log = RunLogWriter(sys.argv[1], driver="sim", config_yaml="{}\\n", flush_every=50)
    try:
        for i in range(int(sys.argv[2])):
            log.tick(0.002 * i, np.ones(8), np.ones(2), 1)
    except ArtifactError as exc:
        log.abort()
        print(exc)
    """
)


def test_full_disk_during_a_run_log_is_one_line_and_no_crash(tmp_path: Path) -> None:
    with tmpfs(tmp_path / "disk") as disk:
        previous = disk / "run.h5"
        previous.write_bytes(b"an earlier run")
        # in a child process: a crash at interpreter exit (HDF5 flushing a file it cannot write) must not happen
        child = subprocess.run(
            [sys.executable, "-c", _FULL_DISK_RUN, str(previous), str(TICKS)],
            capture_output=True, text=True, timeout=120, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        )
        assert child.returncode == 0, (child.returncode, child.stderr[-2000:])
        lines = child.stdout.strip().splitlines()
        assert len(lines) == 1 and str(previous) in lines[0] and "no space left on device" in lines[0], child.stdout
        assert child.stderr == ""
        assert sorted(p.name for p in disk.iterdir()) == ["run.h5"] and previous.read_bytes() == b"an earlier run"


@pytest.mark.parametrize(
    ("function", "code", "reason"),
    [
        ("write", errno.ENOSPC, "no space left on device"),
        ("write", errno.EDQUOT, "disk quota exceeded"),
        ("write", errno.EIO, "input/output error"),
        ("fsync", errno.EIO, "input/output error"),
        ("open", errno.EACCES, "permission denied"),
        ("open", errno.ENAMETOOLONG, "file name too long"),
        ("replace", errno.EROFS, "read-only file system"),
        ("replace", errno.EACCES, "permission denied"),
    ],
)
def test_simulated_faults_are_one_line_and_keep_the_previous_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, failing_os, function: str, code: int, reason: str  # noqa: ANN001
) -> None:
    target = small_artifact(tmp_path / "tree.h5")
    before = file_sha256(target)
    monkeypatch.setattr(store, "os", failing_os(function, code))
    with pytest.raises(ArtifactError) as failure:
        small_artifact(target, values=20)
    monkeypatch.undo()
    assert_one_line_naming(failure, target, reason)
    assert file_sha256(target) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tree.h5"]
    with open_artifact(target, "tree") as artifact:
        assert artifact.read("next").size == 10


def test_hdf5_fault_inside_the_writer_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A fault HDF5 reports while a dataset is added (OSError or RuntimeError) is handled like any other."""
    target = small_artifact(tmp_path / "tree.h5")
    before = file_sha256(target)
    for error in (OSError(errno.ENOSPC, "No space left on device"), RuntimeError("Can't write data (errno = 5)")):
        def failing(*args: object, error: BaseException = error, **kwargs: object) -> None:
            raise error

        with pytest.raises(ArtifactError) as failure:
            with write_artifact(target, "tree", config_yaml="{}\n") as out:
                monkeypatch.setattr(out, "_dataset", failing)
                out.dataset("next", np.arange(3), units="index")
        assert "\n" not in str(failure.value) and str(target) in str(failure.value)
        assert file_sha256(target) == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["tree.h5"]


def test_atomic_file_keeps_the_target_when_its_writer_fails(tmp_path: Path) -> None:
    """GraphML and figures go through :func:`ballbotnav.paths.atomic_file`."""
    from ballbotnav.paths import atomic_file

    target = tmp_path / ("g" * 246 + ".graphml")
    target.write_text("previous")
    with pytest.raises(ArtifactError) as failure:
        with atomic_file(target) as temporary:
            temporary.write_text("half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert_one_line_naming(failure, target, "no space left on device")
    assert [p.name for p in tmp_path.iterdir()] == [target.name] and target.read_text() == "previous"
    with atomic_file(target) as temporary:
        temporary.write_text("next")
    assert [p.name for p in tmp_path.iterdir()] == [target.name] and target.read_text() == "next"
