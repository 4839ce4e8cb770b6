"""Fault injection on the serial link, for testing the protocol's defences (issue 9).

The robot emulator passes every frame of each direction through a
:class:`FaultInjector`, which can flip bits (a probability per byte), drop or
duplicate whole frames (a probability per frame), and black out the link for
scheduled intervals, either dropping the frames or delaying them until the
interval ends (delays beyond the watchdog). The emulator can also make the
port vanish by closing its pseudo-terminal. All randomness comes from one
seeded generator, so a fault pattern is reproducible.

Scheduled times (blackouts, the vanishing port) are *session time*: seconds
of wall clock since the emulator received its first valid host frame, so a
schedule means the same thing whenever the host connects.

On the command line the faults are given as a compact spec (see
:func:`parse_fault_spec`), e.g. ``flip=1e-3,dup=0.01,delay=2:0.3,vanish=10``.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import Any, Literal

import numpy as np

from ballbotnav.config import parse_section
from ballbotnav.emulator.settings import Leg, LinkFaults
from ballbotnav.errors import ConfigError

__all__ = ["FaultInjector", "InjectorStats", "parse_fault_spec"]


@dataclasses.dataclass(frozen=True)
class InjectorStats:
    """Counters of one :class:`FaultInjector`."""

    frames_in: int = 0
    """Frames offered."""
    frames_out: int = 0
    """Frames delivered (duplicates included)."""
    dropped: int = 0
    """Frames lost (random drops and dropping blackouts)."""
    duplicated: int = 0
    corrupted: int = 0
    """Frames with at least one flipped bit."""
    bits_flipped: int = 0
    delayed: int = 0
    """Frames held back by a delaying blackout."""


class FaultInjector:
    """Applies :class:`LinkFaults` to the frames travelling one way.

    Parameters
    ----------
    faults
        The faults to inject.
    leg
        The direction this injector serves (``"to_robot"`` or ``"to_host"``).
    rng
        Random generator for the flips, drops and duplicates.

    Notes
    -----
    Frames leave in the order they came in (a serial link does not reorder),
    so a frame behind a delayed one waits too. Call :meth:`start_session`
    once to schedule the configured blackouts.
    """

    def __init__(self, faults: LinkFaults, leg: Leg, rng: np.random.Generator) -> None:
        self.faults = faults
        self.leg = leg
        self._rng = rng
        self._random = faults.random_faults and faults.direction in ("both", leg)
        self._windows: list[tuple[float, float, str]] = []
        self._queue: collections.deque[tuple[float, bytes]] = collections.deque()
        self._counts = dict.fromkeys((f.name for f in dataclasses.fields(InjectorStats)), 0)

    @property
    def stats(self) -> InjectorStats:
        """A snapshot of the counters."""
        return InjectorStats(**self._counts)

    def start_session(self, now: float) -> None:
        """Schedule the configured blackouts relative to session start ``now`` (s, wall clock)."""
        for blackout in self.faults.blackouts:
            if blackout.direction in ("both", self.leg):
                start = now + blackout.start_s
                self.add_blackout(start, start + blackout.duration_s, blackout.action)

    def add_blackout(self, start: float, end: float, action: Literal["drop", "delay"]) -> None:
        """Black out this direction over ``[start, end)`` (s, wall clock)."""
        if action not in ("drop", "delay"):
            raise ValueError(f"blackout action must be 'drop' or 'delay', got {action!r}")
        self._windows.append((float(start), float(end), action))

    def _blackout_at(self, now: float) -> tuple[float, str] | None:
        for start, end, action in self._windows:
            if start <= now < end:
                return end, action
        return None

    def push(self, frame: bytes, now: float) -> None:
        """Offer one frame for sending at wall-clock time ``now`` (s)."""
        counts = self._counts
        counts["frames_in"] += 1
        release = now
        window = self._blackout_at(now)
        if window is not None:
            end, action = window
            if action == "drop":
                counts["dropped"] += 1
                return
            counts["delayed"] += 1
            release = end
        copies = 1
        if self._random:
            p = self.faults
            if p.drop_probability and self._rng.random() < p.drop_probability:
                counts["dropped"] += 1
                return
            if p.bit_flip_probability:
                frame = self._flip(frame)
            if p.duplicate_probability and self._rng.random() < p.duplicate_probability:
                counts["duplicated"] += 1
                copies = 2
        if self._queue and self._queue[-1][0] > release:
            release = self._queue[-1][0]  # first in, first out
        for _ in range(copies):
            self._queue.append((release, frame))

    def _flip(self, frame: bytes) -> bytes:
        data = np.frombuffer(frame, dtype=np.uint8).copy()
        hit = self._rng.random(data.size) < self.faults.bit_flip_probability
        n = int(hit.sum())
        if n:
            data[hit] ^= np.left_shift(1, self._rng.integers(0, 8, size=n)).astype(np.uint8)
            self._counts["corrupted"] += 1
            self._counts["bits_flipped"] += n
        return data.tobytes()

    def pop(self, now: float) -> bytes:
        """All bytes due for delivery by wall-clock time ``now`` (s), in order."""
        out = bytearray()
        queue = self._queue
        while queue and queue[0][0] <= now:
            out += queue.popleft()[1]
            self._counts["frames_out"] += 1
        return bytes(out)

    def next_release(self) -> float | None:
        """Wall-clock time (s) of the next held frame, or None if none is held."""
        return self._queue[0][0] if self._queue else None


_SPEC_KEYS = {
    "flip": "bit_flip_probability",
    "drop": "drop_probability",
    "dup": "duplicate_probability",
    "dir": "direction",
    "vanish": "vanish_after_s",
    "seed": "seed",
}
_SPEC_HELP = (
    "flip=P, drop=P, dup=P, dir=both|to_robot|to_host, delay=START:DURATION[:DIR], "
    "blackout=START:DURATION[:DIR], vanish=T, seed=N"
)


def _number(text: str, item: str, source: str) -> float | int:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{source}: '{item}': '{text}' is not a number") from None


def parse_fault_spec(text: str, *, source: str = "--faults", base: LinkFaults | None = None) -> LinkFaults:
    """Parse a compact fault spec such as ``flip=1e-3,dup=0.01,delay=2:0.3:to_robot,vanish=10``.

    Keys: ``flip`` (bit-flip probability per byte), ``drop`` and ``dup``
    (probability per frame), ``dir`` (direction of those random faults),
    ``delay`` / ``blackout`` (``START:DURATION[:DIR]`` in session seconds, frames
    delayed until the end / dropped; repeatable), ``vanish`` (session time at
    which the port vanishes) and ``seed``.

    Parameters
    ----------
    text
        The spec; an empty string gives ``base`` unchanged.
    source
        Where the spec came from, for error messages.
    base
        Faults the spec adds to (blackouts are appended, other keys replaced).

    Raises
    ------
    ConfigError
        On an unknown key, a malformed item or an out-of-range value.
    """
    base = LinkFaults() if base is None else base
    values: dict[str, Any] = {}
    blackouts: list[dict[str, Any]] = [dataclasses.asdict(b) for b in base.blackouts]
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not value:
            raise ConfigError(f"{source}: '{item}': expected key=value ({_SPEC_HELP})")
        if key in ("delay", "blackout"):
            parts = value.split(":")
            if len(parts) not in (2, 3):
                raise ConfigError(f"{source}: '{item}': expected {key}=START:DURATION[:DIR]")
            window: dict[str, Any] = {
                "start_s": _number(parts[0], item, source),
                "duration_s": _number(parts[1], item, source),
                "action": "delay" if key == "delay" else "drop",
            }
            if len(parts) == 3:
                window["direction"] = parts[2]
            blackouts.append(window)
        elif key in _SPEC_KEYS:
            values[_SPEC_KEYS[key]] = value if key == "dir" else _number(value, item, source)
        else:
            raise ConfigError(f"{source}: unknown fault '{key}' in '{item}' (known: {_SPEC_HELP})")
    merged = {f.name: getattr(base, f.name) for f in dataclasses.fields(LinkFaults) if f.name != "blackouts"}
    merged.update(values)
    merged["blackouts"] = blackouts
    return parse_section(LinkFaults, merged, source=source)
