"""Seeded fuzzing of every artifact kind of the small pipeline: random bit flips in each dataset's
stored bytes and random truncations. Every read either succeeds with valid data or raises a one-line
ArtifactError — never another exception, never a hang — and every flip in checksummed data is found."""

from __future__ import annotations

import contextlib
import shutil
import signal
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.library_io import read_graph, read_library, read_library_map
from ballbotnav.artifacts.policies_io import read_policy_set, read_verification
from ballbotnav.artifacts.primitives_io import read_primitives
from ballbotnav.artifacts.run_io import read_run
from ballbotnav.artifacts.tree_io import read_tree
from ballbotnav.errors import ArtifactError
from ballbotnav.policies.settings import VerificationConfig

SEED = 20261217
FLIPS_PER_DATASET = 2
MAX_DATASETS_PER_KIND = 24
TRUNCATIONS_PER_KIND = 6
FLIPS_ANYWHERE_PER_KIND = 60
READ_TIMEOUT_S = 30
"""A read that takes longer than this is a hang."""

READERS: dict[str, Callable[[Any], object]] = {
    "primitives": read_primitives,
    "policies": read_policy_set,
    "verified": lambda artifact: read_verification(artifact, VerificationConfig()),
    "library": lambda artifact: (read_library(artifact), read_library_map(artifact)),
    "graph": read_graph,
    "tree": read_tree,
    "run": read_run,
}
FILES = {
    "primitives": "primitives.h5", "policies": "policies.h5", "verified": "verified.h5", "library": "library.h5",
    "graph": "graph.h5", "tree": "tree_corpus.h5", "run": "run_fuzz.h5",
}


@dataclass(frozen=True)
class Extent:
    """Where one dataset's data lies in the file, and whether HDF5 checks it (Fletcher-32)."""

    dataset: str
    offset: int
    size: int
    checked: bool


def extents(path: Path) -> list[Extent]:
    """The stored byte ranges of every dataset (contiguous, or each chunk)."""
    found: list[Extent] = []

    def visit(name: str, node: Any) -> None:
        if not isinstance(node, h5py.Dataset):
            return
        checked = node.fletcher32
        if node.chunks is None:
            offset = node.id.get_offset()
            if offset is not None and node.id.get_storage_size() > 0:
                found.append(Extent(name, int(offset), int(node.id.get_storage_size()), checked))
            return
        for index in range(node.id.get_num_chunks()):
            info = node.id.get_chunk_info(index)
            found.append(Extent(name, int(info.byte_offset), int(info.size), checked))

    with h5py.File(path, "r") as handle:
        handle.visititems(visit)
    return found


@contextlib.contextmanager
def time_limit(seconds: int) -> Iterator[None]:
    def expire(signum: int, frame: object) -> None:
        raise TimeoutError(f"read took more than {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def read_outcome(path: Path, kind: str) -> str | None:
    """None if the artifact reads cleanly; the one-line ArtifactError otherwise (anything else fails the test)."""
    try:
        with time_limit(READ_TIMEOUT_S), open_artifact(path, kind) as artifact:
            READERS[kind](artifact)
    except ArtifactError as exc:
        message = str(exc)
        assert message and "\n" not in message, message
        return message
    return None


def all_data_problems(path: Path, kind: str) -> list[str]:
    """What ``check`` finds when it reads every dataset (the checksums are verified there)."""
    try:
        with time_limit(READ_TIMEOUT_S), open_artifact(path, kind) as artifact:
            return artifact.read_all()
    except ArtifactError as exc:
        return [str(exc)]


def flip(source: Path, target: Path, position: int, bit: int) -> None:
    shutil.copy(source, target)
    with open(target, "r+b") as handle:
        handle.seek(position)
        byte = handle.read(1)[0]
        handle.seek(position)
        handle.write(bytes([byte ^ (1 << bit)]))


@pytest.fixture(scope="module")
def fuzz_folder(run_cli_module: Callable[..., int], small_tree: Path) -> Path:
    folder = small_tree.parent
    run = folder / FILES["run"]
    if not run.exists():
        assert run_cli_module("simulate", small_tree, "--start", "3,2", "-o", run) == 0
    return folder


@pytest.fixture(scope="module")
def run_cli_module() -> Callable[..., int]:
    from ballbotnav.cli.app import main

    def run(*args: object) -> int:
        with pytest.raises(SystemExit) as exit_info:
            main([str(a) for a in args])
        return int(exit_info.value.code or 0)

    return run


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(READERS))
def test_bit_flips_in_every_dataset_are_refused_or_harmless(fuzz_folder: Path, tmp_path: Path, kind: str) -> None:
    source = fuzz_folder / FILES[kind]
    assert read_outcome(source, kind) is None  # the undamaged artifact reads
    rng = np.random.default_rng([SEED, list(READERS).index(kind)])
    by_dataset: dict[str, list[Extent]] = {}
    for extent in extents(source):
        by_dataset.setdefault(extent.dataset, []).append(extent)
    names = sorted(by_dataset)
    chosen = rng.choice(names, size=min(len(names), MAX_DATASETS_PER_KIND), replace=False)
    damaged = tmp_path / "damaged.h5"
    checked = 0
    for name in chosen:
        for _ in range(FLIPS_PER_DATASET):
            extent = by_dataset[name][int(rng.integers(len(by_dataset[name])))]
            flip(source, damaged, extent.offset + int(rng.integers(extent.size)), int(rng.integers(8)))
            read_outcome(damaged, kind)
            if extent.checked:
                checked += 1
                problems = all_data_problems(damaged, kind)
                assert any(name in line or "checksum" in line.lower() for line in problems), (name, problems)
    assert checked > 0, f"no {kind} dataset carries a checksum"


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(READERS))
def test_truncations_are_one_line_errors(fuzz_folder: Path, tmp_path: Path, kind: str) -> None:
    source = fuzz_folder / FILES[kind]
    data = source.read_bytes()
    rng = np.random.default_rng([SEED, 1000 + list(READERS).index(kind)])
    damaged = tmp_path / "truncated.h5"
    for length in sorted(rng.integers(0, len(data), TRUNCATIONS_PER_KIND).tolist()):
        damaged.write_bytes(data[:length])
        refused = read_outcome(damaged, kind)
        assert refused is not None, f"{kind} truncated to {length} of {len(data)} bytes read cleanly"


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(READERS))
def test_bit_flips_anywhere_are_refused_or_harmless(fuzz_folder: Path, tmp_path: Path, kind: str) -> None:
    """Flips in the metadata too (object headers, B-trees, attributes): HDF5's metadata checksums
    and the readers' checks between them leave only one-line ArtifactErrors."""
    source = fuzz_folder / FILES[kind]
    size = source.stat().st_size
    rng = np.random.default_rng([SEED, 2000 + list(READERS).index(kind)])
    damaged = tmp_path / "flipped.h5"
    for _ in range(FLIPS_ANYWHERE_PER_KIND):
        flip(source, damaged, int(rng.integers(size)), int(rng.integers(8)))
        read_outcome(damaged, kind)
