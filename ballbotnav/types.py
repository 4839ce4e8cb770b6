"""Array aliases that say their shape, and the state orderings used everywhere.

All quantities are SI: metres, seconds, radians, kilograms, newtons.

State orderings
---------------
position state ``s`` (4,)
    ``[x, y, x', y']`` — ball centre position (m) and velocity (m/s).
shape state (4,)
    ``[roll, pitch, roll', pitch']`` — body lean angles (rad) and rates (rad/s).
    Positive pitch leans the body towards +x, positive roll towards +y, so a
    steady positive pitch accelerates the ball towards +x.
full state (8,)
    position state followed by shape state.
planar state (4,)
    ``[theta, phi, theta', phi']`` — ball angle relative to the body and the
    absolute body lean in one vertical plane (docs/method.md §2).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, ClassVar, Generic, TypeAlias, TypeVar

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

FloatArray: TypeAlias = NDArray[np.float64]

ItemT = TypeVar("ItemT")

PositionState: TypeAlias = FloatArray
"""(4,) ``[x, y, x', y']`` in m and m/s (or (..., 4) for batches)."""

ShapeState: TypeAlias = FloatArray
"""(4,) ``[roll, pitch, roll', pitch']`` in rad and rad/s."""

FullState: TypeAlias = FloatArray
"""(8,) position state followed by shape state."""

PlanarState: TypeAlias = FloatArray
"""(4,) ``[theta, phi, theta', phi']`` in rad and rad/s."""

Gain: TypeAlias = FloatArray
"""(2, 4) lean correction (rad) per position-state error."""

Ellipsoid4: TypeAlias = FloatArray
"""(4, 4) symmetric positive-definite shape matrix of a 4D ellipsoid."""

POSITION_COLUMNS = ("x", "y", "vx", "vy")
SHAPE_COLUMNS = ("roll", "pitch", "roll_rate", "pitch_rate")
FULL_COLUMNS = POSITION_COLUMNS + SHAPE_COLUMNS
PLANAR_COLUMNS = ("theta", "phi", "theta_rate", "phi_rate")

def frozen_array(
    value: ArrayLike,
    dtype: DTypeLike = np.float64,
    *,
    shape: tuple[int | None, ...] | None = None,
    name: str = "array",
    finite: bool = False,
    copy: bool = True,
) -> NDArray[Any]:
    """A read-only array of ``value`` as ``dtype``, checked: the one way value types freeze their arrays.

    Parameters
    ----------
    value
        The data.
    dtype
        The array's dtype.
    shape
        The required shape; a None entry accepts any length on that axis.
    name
        What the array is, for the messages (``"lean_ref"``, ``"library center"``).
    finite
        Require every entry to be finite.
    copy
        Copy the data (the caller keeps a writable original); False freezes a
        view that shares the data when the dtype already matches (for large arrays).

    Raises
    ------
    ValueError
        ``"<name> must have shape (…), got (…)"`` or ``"<name> has non-finite entries"``.
    """
    array = np.array(value, dtype=dtype) if copy else np.asarray(value, dtype=dtype).view()
    if shape is not None and (
        array.ndim != len(shape) or any(want is not None and got != want for got, want in zip(array.shape, shape))
    ):
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has non-finite entries")
    array.setflags(write=False)
    return array


ProgressCallback: TypeAlias = Callable[[str, int, int], None]
"""``progress(task, done, total)``: a stage reports its progress through this.

Stages are pure functions and never print; the command-line layer passes a
callback that drives a progress bar. ``done == total`` marks the end of a task.
"""


def no_progress(task: str, done: int, total: int) -> None:
    """A :data:`ProgressCallback` that ignores every report."""


class SampledMotion:
    """What a primitive and a policy share: sample times ``t`` (N,) and a role (``"trim"`` or ``"maneuver"``)."""

    t: FloatArray
    role: str

    @property
    def samples(self) -> int:
        """Number of time samples N."""
        return int(self.t.size)

    @property
    def is_trim(self) -> bool:
        """True for a trim (a steady state, freely re-timed)."""
        return self.role == "trim"


class NamedCollection(Generic[ItemT]):
    """Mixin for a frozen collection of items that have a unique ``name``, kept in order.

    A subclass says which attribute holds the items (``_items_field``) and what
    they are called in messages (``_item_word``); it gets ``len``, iteration,
    lookup by name, ``in`` and :attr:`names`, and :meth:`_check_unique_names`
    for its ``__post_init__``.
    """

    _items_field: ClassVar[str]
    _item_word: ClassVar[str]

    def _items(self) -> tuple[ItemT, ...]:
        return getattr(self, self._items_field)

    def _check_unique_names(self) -> None:
        names = [item.name for item in self._items()]  # type: ignore[attr-defined]
        if len(set(names)) != len(names):
            repeated = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"{self._item_word} names must be unique, repeated: {', '.join(repeated)}")

    def __len__(self) -> int:
        return len(self._items())

    def __iter__(self) -> Iterator[ItemT]:
        return iter(self._items())

    def __getitem__(self, name: str) -> ItemT:
        for item in self._items():
            if item.name == name:  # type: ignore[attr-defined]
                return item
        raise KeyError(f"no {self._item_word} named {name!r} (have: {', '.join(self.names)})")

    def __contains__(self, name: object) -> bool:
        return any(item.name == name for item in self._items())  # type: ignore[attr-defined]

    @property
    def names(self) -> tuple[str, ...]:
        """Item names in order."""
        return tuple(item.name for item in self._items())  # type: ignore[attr-defined]
