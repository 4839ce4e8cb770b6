"""Output paths: short temporary names for any legal name, refused outputs, one-line fault reasons."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.errors import ArtifactError
from ballbotnav.paths import (
    TEMPORARY_PREFIX,
    as_os_error,
    check_target,
    describe_os_error,
    temporaries_of,
    temporary_sibling,
)

NAME_MAX_BYTES = 255
TEMPORARY_MAX_CHARS = 48
"""A temporary's name is this short whatever the target's."""

legal_names = st.text(
    st.characters(blacklist_categories=("Cs",), blacklist_characters="/\x00"), min_size=1, max_size=NAME_MAX_BYTES
).filter(lambda name: name not in (".", "..") and len(name.encode()) <= NAME_MAX_BYTES)


@given(legal_names, st.sampled_from(["", ".png", ".graphml"]))
def test_temporaries_are_short_hidden_siblings_found_again(name: str, suffix: str) -> None:
    target = Path("/some/folder") / name
    temporary = temporary_sibling(target, suffix)
    assert temporary.parent == target.parent and temporary.name.startswith(TEMPORARY_PREFIX)
    assert len(temporary.name) <= TEMPORARY_MAX_CHARS + len(suffix) and temporary.name.endswith(suffix)
    assert temporary != temporary_sibling(target, suffix)


def test_stale_temporaries_are_found_with_their_process(tmp_path: Path) -> None:
    target = tmp_path / ("x" * 250)
    temporary = temporary_sibling(target)
    temporary.write_bytes(b"")
    (tmp_path / ".tmp-unrelated").write_bytes(b"")
    assert temporaries_of(target) == [(temporary, os.getpid())]
    assert temporaries_of(tmp_path / "other") == []


def test_outputs_that_must_not_be_written_are_refused(tmp_path: Path) -> None:
    source = tmp_path / "in.h5"
    source.write_bytes(b"input")
    (tmp_path / "hard.h5").hardlink_to(source)
    (tmp_path / "soft.h5").symlink_to(source)
    os.mkfifo(tmp_path / "pipe")
    for output, fragment in [
        (source, "is also an input"), (tmp_path / "hard.h5", "is also an input"),
        (tmp_path / "soft.h5", "is also an input"), (tmp_path / "pipe", "not a regular file"),
        (tmp_path, "is a folder"), (tmp_path / "missing" / "out.h5", "does not exist"),
        (tmp_path / ("n" * (NAME_MAX_BYTES + 1)), "file name too long"),
    ]:
        with pytest.raises(ArtifactError, match=fragment):
            check_target(output, [source])
    assert check_target(tmp_path / "new.h5", [source, None]) == tmp_path / "new.h5"
    assert check_target(source) == source  # replacing a previous artifact is fine when it is not an input


@given(st.text(max_size=300), st.integers(0, 200))
def test_fault_reasons_are_short_and_single_line(text: str, code: int) -> None:
    for exc in (OSError(code, text), OSError(None, text), RuntimeError(text)):
        reason = describe_os_error(as_os_error(exc))
        assert "\n" not in reason and len(reason) <= 200


def test_hdf5_errno_is_read_from_its_message() -> None:
    message = "Unable to synchronously flush file (file write failed: ... errno = 28, error message = 'No space')"
    assert as_os_error(RuntimeError(message)).errno == errno.ENOSPC
    assert describe_os_error(as_os_error(RuntimeError(message))) == "no space left on device"
