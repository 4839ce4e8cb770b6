"""Every artifact kind is readable by HDF5 1.10 tools (Debian's ``hdf5-tools``: ``h5ls``, ``h5dump``).

The artifacts are made by the small pipeline through the real command line. With
the tools on PATH each file must list (``h5ls -r``) and dump its header
(``h5dump -H``) with exit 0 and no ``*ERROR*``; without them a weaker check
reads the superblock version and every dataset through h5py's low-level API.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from ballbotnav.artifacts.run_io import RunLogWriter

HDF5_110_SUPERBLOCK = 3
"""Highest superblock version HDF5 1.10 reads."""

TOOL_TIMEOUT_S = 60.0
"""Wall-clock bound on one h5ls/h5dump call (s)."""

KINDS = ("primitives", "policies", "verified", "library", "graph", "tree", "tree_path", "run", "run_partial")
PARTIAL_TICKS = 7


@pytest.fixture(scope="module")
def artifacts(small_pipeline, small_library, plan_lab, cli_ok) -> dict[str, Path]:
    """One file of every kind the pipeline writes (a tree with and without an A* path, a run log)."""
    library, graph = small_library
    tree = plan_lab("tree_h5tools.h5")
    tree_path = plan_lab("tree_path_h5tools.h5", "--start", "3,2")
    run = tree.with_name("run_h5tools.h5")
    cli_ok("simulate", tree, "--start", "3,2", "-o", run)
    log = RunLogWriter(tree.with_name("run_killed_h5tools.h5"), driver="sim", config_yaml="{}\n", flush_every=2)
    for tick in range(PARTIAL_TICKS):
        log.tick(0.01 * tick, np.zeros(8), np.zeros(2), -1)
    log.event(0.0, "start", -1, "a run whose host died")
    log.abort()  # what a killed host leaves: NAME.partial, outcome 'running'
    return {
        "primitives": small_pipeline.primitives,
        "policies": small_pipeline.policies,
        "verified": small_pipeline.verified,
        "library": library,
        "graph": graph,
        "tree": tree,
        "tree_path": tree_path,
        "run": run,
        "run_partial": log.partial,
    }


def _tool(*command: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, capture_output=True, text=True, timeout=TOOL_TIMEOUT_S, check=False)


def _dataset_names(path: Path) -> list[str]:
    names: list[str] = []
    with h5py.File(path, "r") as handle:
        handle.visititems(lambda name, node: names.append(name) if isinstance(node, h5py.Dataset) else None)
    return names


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.skipif(shutil.which("h5ls") is None or shutil.which("h5dump") is None, reason="hdf5-tools not installed")
def test_hdf5_tools_read_every_dataset(artifacts: dict[str, Path], kind: str) -> None:
    path = artifacts[kind]
    listing = _tool("h5ls", "-r", str(path))
    assert listing.returncode == 0 and "*ERROR*" not in listing.stdout, listing.stdout + listing.stderr
    for name in _dataset_names(path):
        line = next(row for row in listing.stdout.splitlines() if row.split()[:1] == [f"/{name}"])
        assert "Dataset" in line and "ERROR" not in line, line
    header = _tool("h5dump", "-H", str(path))
    assert header.returncode == 0 and "error" not in header.stderr.lower(), header.stderr


@pytest.mark.parametrize("kind", KINDS)
def test_superblock_and_datasets_are_readable_low_level(artifacts: dict[str, Path], kind: str) -> None:
    path = artifacts[kind]
    superblock_version = path.read_bytes()[8]
    assert superblock_version <= HDF5_110_SUPERBLOCK
    with h5py.File(path, "r") as handle:
        for name in _dataset_names(path):
            dataset = handle[name]
            if dataset.size and h5py.check_string_dtype(dataset.dtype) is None:
                buffer = np.empty(dataset.shape, dtype=dataset.dtype)
                dataset.id.read(h5py.h5s.ALL, h5py.h5s.ALL, buffer)
            else:
                dataset[()]
