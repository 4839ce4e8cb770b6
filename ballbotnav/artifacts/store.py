"""Atomic HDF5 writing and validated reading of ballbotnav artifacts.

This package is the only place that imports h5py. Writing goes to a hidden
temporary file beside the target, which is flushed, synced and renamed over the
target only when the whole artifact is complete; a failure or an interrupt
(``KeyboardInterrupt``, ``SIGTERM`` turned into one) removes the temporary file,
and a ``SIGKILL`` leaves at most a hidden ``.tmp-HASH-PID-RANDOM`` file (HASH:
of the target's name, so that any legal name works) that the next write to
the same target removes. The file that was at the target before is never
touched until the rename. A file-system fault while writing (read-only,
full, I/O error, permission, name too long) closes every HDF5 object, removes
the temporary file and raises a one-line :class:`ArtifactError` naming the
target. Every chunkable dataset carries a Fletcher-32 checksum, so a flipped
bit in its data is a :class:`CorruptArtifactError` on read.

Reading checks, in order, that the file exists, is non-empty, is HDF5, is a
ballbotnav artifact, is of the expected kind and is not of a newer schema.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ballbotnav import __version__
from ballbotnav.artifacts.schema import KINDS, OLDEST_READABLE_VERSION, SCHEMA_VERSION
from ballbotnav.errors import (
    ArtifactError,
    CorruptArtifactError,
    MissingDataError,
    SchemaVersionError,
    WrongKindError,
)
from ballbotnav.paths import (
    check_target,
    temporaries_of,
    temporary_sibling,
    write_failure,
)

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
LIBVER = ("earliest", "v110")
"""HDF5 file-format bounds of written artifacts: the oldest format each object allows, never newer
than HDF5 1.10's, so that 1.10 tools (``h5ls``, ``h5dump``) read every dataset ("latest" writes
layouts and filter pipelines that 1.10 cannot decode)."""
_CORRUPT_METADATA = "checksum"
_HASH_CHUNK = 1 << 20
_NEW_FILE_MODE = 0o666
"""Permissions of a new artifact before the umask, as ``open(path, "w")`` gives."""


@dataclass(frozen=True)
class InputRecord:
    """One upstream artifact an artifact was made from."""

    path: str
    kind: str
    sha256: str

    def to_json(self) -> dict[str, str]:
        """Plain mapping for the ``inputs`` attribute."""
        return {"path": self.path, "kind": self.kind, "sha256": self.sha256}


@dataclass(frozen=True)
class Provenance:
    """The root attributes every artifact carries (docs/artifacts.md)."""

    kind: str
    schema_version: int
    ballbotnav_version: str
    created_utc: str
    config_yaml: str
    config_sha256: str
    inputs: tuple[InputRecord, ...]


@dataclass(frozen=True)
class DatasetInfo:
    """Shape, type and units of one dataset, as ``inspect`` lists them."""

    name: str
    shape: tuple[int, ...]
    dtype: str
    units: str | None
    columns: tuple[str, ...] | None


def file_sha256(path: str | Path) -> str:
    """Return the hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(_HASH_CHUNK), b""):
            digest.update(chunk)
    return digest.hexdigest()


def text_sha256(text: str) -> str:
    """Return the hex SHA-256 of a text's UTF-8 bytes."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class ArtifactWriter:
    """Adds datasets and attributes to an artifact being written.

    Obtain one from :func:`write_artifact`; every dataset must say its units.
    """

    def __init__(self, handle: h5py.File, target: Path | None = None) -> None:
        self._file = handle
        self._target = Path(handle.filename) if target is None else target

    def dataset(
        self,
        name: str,
        data: Any,
        *,
        units: str,
        columns: Sequence[str] | None = None,
        compress: bool = False,
    ) -> None:
        """Write one dataset with its ``units`` (and ``columns``) attributes.

        Parameters
        ----------
        name
            Path inside the file, e.g. ``"primitives/rest/t"``.
        data
            Array-like; strings are stored as UTF-8 variable-length strings.
        units
            SI units, ``"1"`` for dimensionless, ``"index"`` for node indices.
        columns
            Names of the last axis' entries, if it has named columns.
        compress
            Store gzip-compressed and chunked (for large arrays).
        """
        with _write_faults(self._target):
            self._dataset(name, np.asarray(data), units=units, columns=columns, compress=compress)

    def _dataset(
        self, name: str, array: np.ndarray, *, units: str, columns: Sequence[str] | None, compress: bool
    ) -> None:
        checked = _checksum_options(array)
        if array.dtype.kind in ("U", "O"):
            array = np.asarray(array, dtype=object)
            dset = self._file.create_dataset(name, data=array, dtype=h5py.string_dtype())
        elif compress and array.size > 0:
            dset = self._file.create_dataset(
                name, data=array, compression="gzip", compression_opts=4, shuffle=True, **checked
            )
        else:
            dset = self._file.create_dataset(name, data=array, **checked)
        dset.attrs["units"] = units
        if columns is not None:
            columns = tuple(columns)
            if array.ndim == 0 or array.shape[-1] != len(columns):
                raise ValueError(f"{name}: {len(columns)} columns for an array of shape {array.shape}")
            dset.attrs["columns"] = json.dumps(list(columns))

    def attrs(self, group: str = "/", **values: Any) -> None:
        """Set attributes on a group (created if needed); values are stored natively or as JSON."""
        with _write_faults(self._target):
            target = self._file.require_group(group) if group != "/" else self._file
            for key, value in values.items():
                target.attrs[key] = _to_attr(value)


CHUNK_BYTES = 256 * 1024
"""About how many bytes one chunk of a dataset holds (HDF5's advice: 10 KiB to 1 MiB)."""


def _checksum_options(array: np.ndarray) -> dict[str, Any]:
    """Chunked storage with a Fletcher-32 checksum per chunk, for every dataset HDF5 can chunk.

    Scalars and empty arrays cannot be chunked and variable-length strings
    take no filters: those are stored unchecked; every other dataset is
    checked on every read. A chunk is a run of whole rows (:func:`row_chunks`).
    """
    if array.ndim == 0 or array.size == 0:
        return {}
    return {"chunks": row_chunks(array.shape, array.dtype.itemsize), "fletcher32": True}


def row_chunks(shape: tuple[int, ...], itemsize: int, target_bytes: int = CHUNK_BYTES) -> tuple[int, ...]:
    """Chunk shape of whole rows (every axis but the first complete), about ``target_bytes`` each, all equal.

    Whole rows make reading an array one contiguous copy per chunk; h5py's
    own guess splits trailing axes too (an (N, 4, 4) stack into (n, 1, 1)
    chunks), which halves the read speed of the stacks a load reads most.
    The rows are spread evenly, so that the last chunk is not mostly padding.
    """
    rows = max(int(shape[0]), 1)
    row_bytes = max(int(np.prod(shape[1:], dtype=np.int64)) * int(itemsize), 1)
    chunks = max(-(-rows * row_bytes // target_bytes), 1)
    return (-(-rows // chunks), *(max(int(n), 1) for n in shape[1:]))


def _to_attr(value: Any) -> Any:
    if isinstance(value, (dict, list, tuple)) and not _is_numeric_sequence(value):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return np.asarray(value, dtype=float)
    return value


def _is_numeric_sequence(value: Any) -> bool:
    return isinstance(value, (list, tuple)) and all(
        isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in value
    )


def _remove_stale_temporaries(target: Path) -> None:
    """Delete temporaries of ``target`` left by writers that no longer run."""
    for candidate, pid in temporaries_of(target):
        if pid == os.getpid() or _process_alive(pid):
            continue
        with contextlib.suppress(OSError):
            candidate.unlink()


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def write_artifact(
    path: str | Path,
    kind: str,
    *,
    config_yaml: str,
    inputs: Sequence[InputRecord] = (),
) -> Iterator[ArtifactWriter]:
    """Write an artifact atomically; yields an :class:`ArtifactWriter`.

    The root provenance attributes are written first; the file appears under
    ``path`` only when the ``with`` block completes without an exception.

    Parameters
    ----------
    path
        Target file. Its folder must exist.
    kind
        One of :data:`ballbotnav.artifacts.schema.KINDS`.
    config_yaml
        The resolved configuration of the stage, as YAML text.
    inputs
        The upstream artifacts read by the stage.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown artifact kind {kind!r}")
    target = check_target(path)
    _remove_stale_temporaries(target)
    temporary = temporary_sibling(target)
    handle: h5py.File | None = None
    try:
        with _write_faults(target):
            # Built in memory, written by plain file I/O: HDF5 swallows some write errors
            # (ENOSPC while closing), and can crash on a full disk; Python's writes report every one.
            handle = h5py.File(temporary, "w", libver=LIBVER, driver="core", backing_store=False)
            handle.attrs["kind"] = kind
            handle.attrs["schema_version"] = SCHEMA_VERSION
            handle.attrs["ballbotnav_version"] = __version__
            handle.attrs["created_utc"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
            handle.attrs["config_yaml"] = config_yaml
            handle.attrs["config_sha256"] = text_sha256(config_yaml)
            handle.attrs["inputs"] = json.dumps([record.to_json() for record in inputs])
        yield ArtifactWriter(handle, target)
        with _write_faults(target):
            handle.flush()
            image = handle.id.get_file_image()
            handle.close()
            handle = None
            _write_file(temporary, image)
            os.replace(temporary, target)
        _fsync_folder(target.parent)
    except BaseException:
        discard_temporary(handle, temporary)
        raise


def _write_file(path: Path, data: bytes) -> None:
    """Create ``path`` (it must not exist), write ``data`` and sync it to disk."""
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, _NEW_FILE_MODE)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(descriptor, view) :]
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


@contextlib.contextmanager
def _write_faults(target: Path) -> Iterator[None]:
    """Turn a file-system fault (HDF5 reports some as RuntimeError) into a one-line ArtifactError."""
    try:
        yield
    except (OSError, RuntimeError) as exc:
        raise write_failure(target, exc) from None


def discard_temporary(handle: h5py.File | None, temporary: Path) -> None:
    """Close a failed writer's HDF5 file (every object in it) and remove its temporary file.

    Closing first matters: removing the file under an open HDF5 handle on a
    full disk lets the library write to freed pages, or crash.
    """
    if handle is not None:
        with contextlib.suppress(Exception):
            handle.close()
    with contextlib.suppress(OSError):
        temporary.unlink()


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def input_record(artifact: Artifact, relative_to: str | Path | None = None) -> InputRecord:
    """The :class:`InputRecord` of an opened artifact, for a downstream artifact's provenance.

    The path is stored relative to ``relative_to`` (the downstream artifact's
    folder) when possible, so that a folder of artifacts can be moved whole.
    """
    path = artifact.path.resolve()
    stored = str(path)
    if relative_to is not None:
        stored = os.path.relpath(path, Path(relative_to).resolve())
    return InputRecord(path=stored, kind=artifact.kind, sha256=artifact.sha256)


class Artifact:
    """A validated, open artifact. Use :func:`open_artifact`; close it or use ``with``."""

    def __init__(self, path: Path, handle: h5py.File, provenance: Provenance, sha256: str) -> None:
        self.path = path
        self._file = handle
        self.provenance = provenance
        self.sha256 = sha256

    @property
    def kind(self) -> str:
        """The artifact's kind."""
        return self.provenance.kind

    def __enter__(self) -> Artifact:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the underlying HDF5 file."""
        self._file.close()

    def has(self, name: str) -> bool:
        """Whether a dataset or group exists at ``name``."""
        with self._damage(name):
            return name in self._file

    def members(self, group: str) -> list[str]:
        """Names of the members of a group, in stored order."""
        node = self._node(group)
        if not isinstance(node, h5py.Group):
            raise MissingDataError(f"{self.path}: '{group}' is not a group")
        with self._damage(group):
            return list(node.keys())

    def read(self, name: str) -> np.ndarray:
        """Read a whole dataset (strings come back as ``str`` arrays)."""
        node = self._node(name)
        if not isinstance(node, h5py.Dataset):
            raise MissingDataError(f"{self.path}: '{name}' is not a dataset")
        try:
            if h5py.check_string_dtype(node.dtype) is not None:
                return np.asarray(node.asstr()[()], dtype=str)
            return np.asarray(node[()])
        except (OSError, RuntimeError) as exc:
            raise CorruptArtifactError(f"{self.path}: cannot read '{name}': {_first_line(exc)}") from None

    def read_many(self, group: str, keys: Sequence[str]) -> dict[str, np.ndarray]:
        """Read the numeric datasets ``group/key`` for every key, resolving the group once (many small reads)."""
        node = self._node(group)
        if not isinstance(node, h5py.Group):
            raise MissingDataError(f"{self.path}: '{group}' is not a group")
        out: dict[str, np.ndarray] = {}
        for key in keys:
            name = f"{group}/{key}"
            try:
                member = node.get(key)
                if not isinstance(member, h5py.Dataset):
                    raise MissingDataError(f"{self.path}: missing '{name}'" if member is None else
                                           f"{self.path}: '{name}' is not a dataset")
                value = np.asarray(member[()])
            except (OSError, RuntimeError) as exc:
                raise CorruptArtifactError(f"{self.path}: cannot read '{name}': {_first_line(exc)}") from None
            except KeyError as exc:
                raise CorruptArtifactError(f"{self.path}: cannot read '{name}': {_first_line(exc)}") from None
            if value.dtype.kind in "OSU":
                raise CorruptArtifactError(f"{self.path}: '{name}' holds strings, not numbers")
            out[key] = value
        return out

    def attrs(self, name: str = "/") -> dict[str, Any]:
        """Attributes of a group or dataset, JSON-encoded ones decoded."""
        node = self._file if name == "/" else self._node(name)
        with self._damage(f"the attributes of '{name}'"):
            return {key: _from_attr(value) for key, value in node.attrs.items()}

    def attr(self, name: str, key: str) -> Any:
        """One required attribute; :class:`MissingDataError` if it is absent."""
        node = self._file if name == "/" else self._node(name)
        with self._damage(f"attribute '{key}' of '{name}'"):
            if key not in node.attrs:
                raise MissingDataError(f"{self.path}: '{name}' has no attribute '{key}'")
            return _from_attr(node.attrs[key])

    def datasets(self) -> list[DatasetInfo]:
        """Every dataset in the file with shape, dtype, units and columns."""
        found: list[DatasetInfo] = []

        def visit(name: str, node: Any) -> None:
            if isinstance(node, h5py.Dataset):
                units = node.attrs.get("units")
                columns = node.attrs.get("columns")
                found.append(
                    DatasetInfo(
                        name=name,
                        shape=tuple(node.shape),
                        dtype="str" if h5py.check_string_dtype(node.dtype) else str(node.dtype),
                        units=None if units is None else str(units),
                        columns=None if columns is None else tuple(json.loads(columns)),
                    )
                )

        try:
            self._file.visititems(visit)
        except (OSError, RuntimeError, KeyError) as exc:
            raise CorruptArtifactError(f"{self.path}: corrupt structure: {_first_line(exc)}") from None
        return found

    def read_all(self) -> list[str]:
        """Read every dataset fully; return one line per dataset that cannot be read."""
        problems = []
        for info in self.datasets():
            try:
                self.read(info.name)
            except ArtifactError as exc:
                problems.append(str(exc))
        return problems

    def _node(self, name: str) -> Any:
        try:
            return self._file[name]
        except KeyError as exc:
            if _CORRUPT_METADATA in str(exc):  # h5py reports a damaged object header as a KeyError
                raise CorruptArtifactError(f"{self.path}: cannot read '{name}': {_first_line(exc)}") from None
            raise MissingDataError(f"{self.path}: missing '{name}'") from None
        except (OSError, RuntimeError) as exc:
            raise CorruptArtifactError(f"{self.path}: cannot read '{name}': {_first_line(exc)}") from None

    @contextlib.contextmanager
    def _damage(self, what: str) -> Iterator[None]:
        """Damaged metadata (HDF5 checks its checksums) is a one-line CorruptArtifactError."""
        try:
            yield
        except (OSError, RuntimeError, KeyError) as exc:
            raise CorruptArtifactError(f"{self.path}: cannot read {what}: {_first_line(exc)}") from None


def _from_attr(value: Any) -> Any:
    if isinstance(value, bytes):
        value = value.decode("utf-8")
    if isinstance(value, str) and value[:1] in ("[", "{"):
        with contextlib.suppress(ValueError):
            return json.loads(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _text(value: Any) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def open_artifact(path: str | Path, kind: str | Sequence[str] | None = None, *, sha256: str | None = None) -> Artifact:
    """Open and validate an artifact.

    Parameters
    ----------
    path
        The HDF5 file.
    kind
        The kind (or kinds) the caller accepts; None accepts any known kind.
    sha256
        The file's hash when the caller has just computed it (the freshness
        check of a downstream artifact hashes its inputs): it is not read
        again. None: hashed here.

    Returns
    -------
    Artifact
        An open artifact; close it when done.

    Raises
    ------
    CorruptArtifactError
        Missing, empty, non-HDF5, truncated, or without provenance.
    WrongKindError
        Of another kind than ``kind``.
    SchemaVersionError
        Written by a newer schema than this version reads.
    """
    path = Path(path)
    _check_file_signature(path)
    try:
        handle = _open_hdf5(path)
    except (OSError, RuntimeError) as exc:
        raise CorruptArtifactError(f"{path}: truncated or corrupt HDF5 file ({_first_line(exc)})") from None
    try:
        provenance = _read_provenance(path, handle)
        _check_kind(path, provenance, kind)
        sha = file_sha256(path) if sha256 is None else sha256
    except BaseException:
        handle.close()
        raise
    return Artifact(path, handle, provenance, sha)


def _open_hdf5(path: Path) -> h5py.File:
    """Open read-only; a streamed run log whose writer died is opened in SWMR-read mode."""
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        if "already open for write" not in str(exc):
            raise
        return h5py.File(path, "r", swmr=True)


def _check_file_signature(path: Path) -> None:
    if not path.exists():
        raise CorruptArtifactError(f"{path}: no such file")
    if path.is_dir():
        raise CorruptArtifactError(f"{path}: is a folder, not an artifact")
    size = path.stat().st_size
    if size == 0:
        raise CorruptArtifactError(f"{path}: empty file, not an HDF5 artifact")
    with open(path, "rb") as handle:
        head = handle.read(len(_HDF5_SIGNATURE))
    if head != _HDF5_SIGNATURE:
        raise CorruptArtifactError(f"{path}: not an HDF5 file (no HDF5 signature)")


def _read_provenance(path: Path, handle: h5py.File) -> Provenance:
    try:
        attrs = dict(handle.attrs.items())
    except (OSError, RuntimeError, KeyError) as exc:
        raise CorruptArtifactError(f"{path}: truncated or corrupt HDF5 file ({_first_line(exc)})") from None
    if "kind" not in attrs:
        raise CorruptArtifactError(f"{path}: not a ballbotnav artifact (no 'kind' attribute)")
    kind = str(_from_attr(attrs["kind"]))
    if kind not in KINDS:
        raise CorruptArtifactError(f"{path}: unknown artifact kind '{kind}' (known: {', '.join(KINDS)})")
    missing = [key for key in ("schema_version", "config_yaml", "config_sha256", "inputs") if key not in attrs]
    if missing:
        raise CorruptArtifactError(f"{path}: provenance attribute '{missing[0]}' is missing")
    try:
        version = int(attrs["schema_version"])
    except (TypeError, ValueError):
        raise CorruptArtifactError(f"{path}: schema_version {attrs['schema_version']!r} is not an integer") from None
    if version > SCHEMA_VERSION:
        raise SchemaVersionError(
            f"{path}: schema version {version} is newer than this ballbotnav reads ({SCHEMA_VERSION}); upgrade ballbotnav"
        )
    oldest = OLDEST_READABLE_VERSION.get(kind, 1)
    if version < oldest:
        raise SchemaVersionError(
            f"{path}: schema version {version} of a {kind} artifact is older than this ballbotnav reads ({oldest}); "
            "make it again with the stage that wrote it"
        )
    raw_inputs = _from_attr(attrs["inputs"])
    try:
        inputs = tuple(InputRecord(str(r["path"]), str(r["kind"]), str(r["sha256"])) for r in raw_inputs)
    except (TypeError, KeyError):
        raise CorruptArtifactError(f"{path}: attribute 'inputs' is not a list of {{path, kind, sha256}}") from None
    return Provenance(
        kind=kind,
        schema_version=version,
        ballbotnav_version=str(_from_attr(attrs.get("ballbotnav_version", "unknown"))),
        created_utc=str(_from_attr(attrs.get("created_utc", "unknown"))),
        config_yaml=_text(attrs["config_yaml"]),
        config_sha256=_text(attrs["config_sha256"]),
        inputs=inputs,
    )


def _check_kind(path: Path, provenance: Provenance, kind: str | Sequence[str] | None) -> None:
    if kind is None:
        return
    accepted = (kind,) if isinstance(kind, str) else tuple(kind)
    if provenance.kind not in accepted:
        wanted = " or ".join(f"'{k}'" for k in accepted)
        raise WrongKindError(f"{path}: is a '{provenance.kind}' artifact, expected {wanted}")


def resolve_input(artifact_path: Path, record: InputRecord) -> Path:
    """Where an input recorded as ``record`` is, relative to the artifact's folder."""
    stored = Path(record.path)
    return stored if stored.is_absolute() else (artifact_path.parent / stored)

