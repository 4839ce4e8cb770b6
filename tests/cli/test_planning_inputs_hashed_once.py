"""Opening a graph and its library hashes each file once, and a stale library is still refused."""

from __future__ import annotations

import collections
import shutil
from pathlib import Path

import pytest

from ballbotnav.artifacts import library_io, store, validate
from ballbotnav.errors import StaleInputError


def _counting(monkeypatch: pytest.MonkeyPatch) -> collections.Counter:
    calls: collections.Counter = collections.Counter()
    real = store.file_sha256

    def counted(path: str | Path) -> str:
        calls[Path(path).resolve()] += 1
        return real(path)

    monkeypatch.setattr(store, "file_sha256", counted)
    monkeypatch.setattr(validate, "file_sha256", counted)
    return calls


def test_each_input_is_hashed_once(small_library: tuple[Path, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    library, graph = small_library
    calls = _counting(monkeypatch)
    inputs = library_io.load_graph_and_library(graph, junction=True)
    assert calls[library.resolve()] == 1
    assert calls[graph.resolve()] == 1
    assert inputs.library_artifact.sha256 == store.file_sha256(library)


def test_a_library_changed_since_the_graph_is_refused(small_library: tuple[Path, Path], tmp_path: Path) -> None:
    library, graph = small_library
    copy_library, copy_graph = tmp_path / library.name, tmp_path / graph.name
    shutil.copy(library, copy_library)
    shutil.copy(graph, copy_graph)
    for path in library.parent.glob("verified.h5"):
        shutil.copy(path, tmp_path / path.name)
    with open(copy_library, "ab") as handle:  # a changed file that still opens
        handle.write(b"\0")
    with pytest.raises(StaleInputError, match="stale"):
        library_io.load_graph_and_library(copy_graph, junction=True)
