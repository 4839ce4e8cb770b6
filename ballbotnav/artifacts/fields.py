"""Checks of the physics-bearing values an artifact reader hands on: one line naming file and dataset.

The algorithms trust what they are given: a negative duration makes Dijkstra
loop, a NaN weight plans a silently wrong tree, a sign-flipped shape matrix
overflows an ellipsoid computation. The readers in ``*_io`` pass every such
value through these checks, so a damaged or hand-edited artifact is an
:class:`~ballbotnav.errors.ArtifactError` before any work is done.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ballbotnav.errors import ArtifactError

R = TypeVar("R")

_DAMAGE_ERRORS = (ValueError, TypeError, KeyError, IndexError, OverflowError, ZeroDivisionError)
"""What building objects from damaged values raises (LinAlgError is a ValueError)."""

SYMMETRY_RTOL = 1e-6
"""Largest asymmetry of a stored shape matrix, relative to its largest entry."""


def reader(read: Callable[..., R]) -> Callable[..., R]:
    """Make an artifact reader (first argument: the open artifact) raise only one-line ArtifactErrors.

    Whatever a damaged value makes the construction of the objects raise
    becomes an :class:`ArtifactError` naming the file and what was wrong.
    """

    @functools.wraps(read)
    def checked(artifact: Any, *args: Any, **kwargs: Any) -> R:
        try:
            return read(artifact, *args, **kwargs)
        except ArtifactError:
            raise
        except _DAMAGE_ERRORS as exc:
            text = " ".join(str(exc).split())[:_REASON_CHARS] or type(exc).__name__
            raise ArtifactError(f"{artifact.path}: unusable content: {text}") from None

    return checked


_REASON_CHARS = 200


def finite(path: Path, name: str, values: np.ndarray, *, minimum: float | None = None) -> np.ndarray:
    """``values`` as floats, all finite (and ``>= minimum`` if given).

    Raises
    ------
    ArtifactError
        Naming the first bad entry.
    """
    array = np.asarray(values, dtype=float)
    bad = ~np.isfinite(array)
    if minimum is not None:
        bad |= np.isfinite(array) & (array < minimum)
    if np.any(bad):
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        where = f"[{', '.join(map(str, index))}]" if index else ""
        wanted = "finite" if minimum is None else f"finite and >= {minimum:g}"
        raise ArtifactError(f"{path}: '{name}'{where} = {array[index]!r} must be {wanted}")
    return array


def not_nan(path: Path, name: str, values: np.ndarray, *, minimum: float) -> np.ndarray:
    """``values`` as floats, none NaN, every one ``>= minimum`` (``+inf`` allowed: unreachable)."""
    array = np.asarray(values, dtype=float)
    bad = np.isnan(array) | (array < minimum)
    if np.any(bad):
        index = int(np.flatnonzero(bad.reshape(-1))[0])
        raise ArtifactError(
            f"{path}: '{name}'[{index}] = {array.reshape(-1)[index]!r} must be >= {minimum:g} (or inf)"
        )
    return array


def indices(path: Path, name: str, values: np.ndarray, low: int, high: int) -> np.ndarray:
    """``values`` as int64, each in ``low..high`` (inclusive)."""
    array = np.asarray(values)
    if array.dtype.kind not in "iu":
        raise ArtifactError(f"{path}: '{name}' must hold integers, got {array.dtype}")
    array = array.astype(np.int64)
    bad = (array < low) | (array > high)
    if np.any(bad):
        index = int(np.flatnonzero(bad.reshape(-1))[0])
        raise ArtifactError(f"{path}: '{name}'[{index}] = {int(array.reshape(-1)[index])} must lie in {low}..{high}")
    return array


def positive_definite(path: Path, name: str, matrices: np.ndarray) -> np.ndarray:
    """A stack ``(..., n, n)`` of symmetric positive-definite matrices (finite, Cholesky succeeds)."""
    array = finite(path, name, matrices)
    if array.ndim < 2 or array.shape[-1] != array.shape[-2]:
        raise ArtifactError(f"{path}: '{name}' must be square matrices, got shape {array.shape}")
    flat = array.reshape(-1, array.shape[-1], array.shape[-1])
    scale = np.max(np.abs(flat), axis=(1, 2), initial=0.0)
    upper, lower = np.triu_indices(flat.shape[-1], 1)  # each pair once, no transposed copy: a sixth of the time
    asymmetry = np.max(np.abs(flat[:, upper, lower] - flat[:, lower, upper]), axis=1, initial=0.0)
    asymmetric = np.flatnonzero(asymmetry > SYMMETRY_RTOL * scale)
    if asymmetric.size:
        raise ArtifactError(f"{path}: '{name}'[{int(asymmetric[0])}] is not symmetric")
    try:
        np.linalg.cholesky(flat)
    except np.linalg.LinAlgError:
        raise ArtifactError(f"{path}: '{name}'[{_first_indefinite(flat)}] is not positive definite") from None
    return array


def _first_indefinite(flat: np.ndarray) -> int:
    for index, matrix in enumerate(flat):
        try:
            np.linalg.cholesky(matrix)
        except np.linalg.LinAlgError:
            return index
    return 0


def same_count(path: Path, what: str, count: int, other: Path, other_what: str, other_count: int) -> None:
    """Two artifacts that must describe the same nodes have the same number of them."""
    if count != other_count:
        raise ArtifactError(
            f"{path}: {count} {what} but {other} has {other_count} {other_what}; they were not made from each other"
        )
