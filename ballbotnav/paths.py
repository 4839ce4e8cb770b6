"""Output paths that are safe to write: checks, short temporary names, one-line I/O errors.

Every writer of ballbotnav (artifacts, run logs, figures) writes a hidden
temporary file beside its target and renames it over the target when it is
complete. This module says which targets may be written at all
(:func:`check_target`), names the temporary (:func:`temporary_sibling`, short
whatever the target's length) and turns an ``OSError`` met while writing into
a one-line :class:`~ballbotnav.errors.ArtifactError` naming the path
(:func:`describe_os_error`).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import secrets
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from ballbotnav.errors import ArtifactError

TEMPORARY_PREFIX = ".tmp-"
"""Hidden temporaries are ``.tmp-<name hash>-<pid>-<random><suffix>`` beside the target."""

NAME_HASH_CHARS = 12
"""Hex digits of the SHA-256 of the target's name in its temporaries' names."""

RANDOM_HEX_BYTES = 4
"""Random bytes (as hex) that keep two temporaries of one process apart."""

_FRIENDLY_ERRNO = {
    errno.EROFS: "read-only file system",
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EIO: "input/output error",
    errno.ENAMETOOLONG: "file name too long",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
}

_HDF5_ERRNO = re.compile(r"errno = (\d+)")
_REASON_CHARS = 200


def name_hash(target: Path) -> str:
    """The short hash of a target's file name that its temporaries carry."""
    return hashlib.sha256(target.name.encode("utf-8", "surrogateescape")).hexdigest()[:NAME_HASH_CHARS]


def temporary_sibling(target: Path, suffix: str = "") -> Path:
    """A fresh hidden temporary name beside ``target``, short whatever ``target``'s length.

    Parameters
    ----------
    target
        The file the temporary will be renamed to.
    suffix
        Kept at the end of the name (some writers choose the format by it).

    Returns
    -------
    pathlib.Path
        ``.tmp-<hash of the name>-<pid>-<random><suffix>`` in ``target``'s folder.
    """
    token = secrets.token_hex(RANDOM_HEX_BYTES)
    return target.with_name(f"{TEMPORARY_PREFIX}{name_hash(target)}-{os.getpid()}-{token}{suffix}")


def temporaries_of(target: Path) -> list[tuple[Path, int]]:
    """Existing temporaries of ``target`` with the process id that made each."""
    found = []
    for candidate in target.parent.glob(f"{TEMPORARY_PREFIX}{name_hash(target)}-*"):
        try:
            pid = int(candidate.name[len(TEMPORARY_PREFIX) + NAME_HASH_CHARS + 1 :].split("-", 1)[0])
        except ValueError:
            continue
        found.append((candidate, pid))
    return found


def check_target(path: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str] | None] = ()) -> Path:
    """Refuse an output path that cannot or must not be written, before any work is done.

    Parameters
    ----------
    path
        The file a command is about to write.
    inputs
        The files the command reads (None entries are skipped); the output
        may not be any of them, under any name (symbolic or hard link).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ArtifactError
        If the folder does not exist, the path is a folder or exists and is
        not a regular file (a device such as ``/dev/null``, a pipe, a socket),
        or the path is one of ``inputs``.
    """
    target = Path(path)
    try:
        info = os.stat(target)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise ArtifactError(f"{target}: cannot use as output: {describe_os_error(exc)}") from None
    if info is not None and stat.S_ISDIR(info.st_mode):
        raise ArtifactError(f"{target}: is a folder; give a file name for the output")
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise ArtifactError(
            f"{target}: exists and is not a regular file (a device, pipe or socket); refusing to replace it"
        )
    if not target.parent.is_dir():
        raise ArtifactError(f"{target}: folder {target.parent} does not exist")
    for source in inputs:
        if source is not None and _same_file(target, Path(source)):
            raise ArtifactError(
                f"{target}: is also an input of this command ({source}); write the output to another file"
            )
    return target


def _same_file(first: Path, second: Path) -> bool:
    """The same file: the same resolved path, or (hard links) the same inode."""
    if os.path.realpath(first) == os.path.realpath(second):
        return True
    try:
        return os.path.samefile(first, second)
    except OSError:
        return False


def describe_os_error(exc: OSError) -> str:
    """A short reason for an ``OSError`` (``no space left on device``), never a whole message."""
    code = exc.errno if exc.errno is not None else as_os_error(exc).errno
    if code in _FRIENDLY_ERRNO:
        return _FRIENDLY_ERRNO[code]
    if code is not None:
        return os.strerror(code).lower()
    text = " ".join(str(exc.strerror or exc).split())
    return text[:_REASON_CHARS] or type(exc).__name__


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Write a file atomically: yields a temporary path beside ``path``, renamed over it on success.

    The block writes the temporary (by any means); then it is synced and
    renamed over the target. On any failure the temporary is removed and the
    target is untouched; an ``OSError`` becomes a one-line
    :class:`~ballbotnav.errors.ArtifactError` naming the target.

    Parameters
    ----------
    path
        The target (checked with :func:`check_target`).
    suffix
        Kept at the end of the temporary's name (writers that choose the format by it).
    """
    target = check_target(path)
    temporary = temporary_sibling(target, suffix)
    try:
        yield temporary
        with open(temporary, "rb") as synced:
            os.fsync(synced.fileno())
        os.replace(temporary, target)
    except OSError as exc:
        _remove(temporary)
        raise write_failure(target, exc) from None
    except BaseException:
        _remove(temporary)
        raise


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink()


def as_os_error(exc: BaseException) -> OSError:
    """An ``OSError`` with the errno of a fault HDF5 reported (it raises OSError or RuntimeError
    without ``errno``, the C errno being inside its message: ``errno = 28, error message = ...``)."""
    if isinstance(exc, OSError) and exc.errno is not None:
        return exc
    text = str(exc)
    found = _HDF5_ERRNO.search(text)
    return OSError(int(found.group(1)) if found else None, " ".join(text.split())[:_REASON_CHARS])


def write_failure(target: Path, exc: BaseException) -> ArtifactError:
    """The one-line error for a write of ``target`` that failed with ``exc`` (an OSError or HDF5's RuntimeError)."""
    reason = describe_os_error(as_os_error(exc))
    return ArtifactError(f"{target}: cannot write: {reason}; the previous file (if any) is unchanged")
