"""A fake clock for the timing rules of the drivers (``clock`` and ``sleep`` arguments).

Time moves only when a test moves it (:meth:`FakeClock.advance`, :meth:`FakeClock.set`)
or when the code under test sleeps on it (:meth:`FakeClock.sleep` moves it by the delay
at once and records the delay), so a timing rule can be checked to the tick without
waiting on the wall clock.
"""

from __future__ import annotations

import threading


class FakeClock:
    """A monotonic clock that starts at ``start`` (s) and is safe to read from several threads."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = start
        self._lock = threading.Lock()
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        with self._lock:
            return self._now

    def set(self, now: float) -> None:
        """Move the clock to ``now`` (never back)."""
        with self._lock:
            if now < self._now:
                raise ValueError(f"a monotonic clock does not go back ({now} < {self._now})")
            self._now = now

    def advance(self, seconds: float) -> None:
        """Move the clock on by ``seconds``."""
        with self._lock:
            self._now += seconds

    def sleep(self, seconds: float) -> None:
        """What ``time.sleep`` does on this clock: the time moves on by ``seconds`` at once."""
        with self._lock:
            self.sleeps.append(seconds)
            self._now += seconds
