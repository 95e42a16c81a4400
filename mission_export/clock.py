"""Injectable clocks: every timeout, rate and timestamp in mission_export goes through one.

- :class:`SystemClock`: real time.
- :class:`ScaledClock`: simulated time running ``speedup`` times faster than real time, shared by
  a whole simulated fleet so that all vehicles and the ground side agree on "now".
- :class:`VirtualClock`: time that moves only when told to (``advance``) or when someone sleeps;
  for protocol tests that must be fast and deterministic.

``monotonic()`` is seconds on an arbitrary origin; ``time()`` is POSIX seconds (UTC) on the same
clock, used for time-of-day logic such as NAV_DELAY until a UTC time.
"""

from __future__ import annotations

import threading
import time as _time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "ScaledClock", "SystemClock", "VirtualClock"]


@runtime_checkable
class Clock(Protocol):
    """What code that waits or timestamps needs from a clock."""

    def monotonic(self) -> float:
        """Seconds since an arbitrary origin; never goes back."""
        ...

    def time(self) -> float:
        """POSIX time (seconds since 1970-01-01 UTC) on this clock."""
        ...

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of this clock's time."""
        ...


class SystemClock:
    """Real time."""

    def monotonic(self) -> float:
        """Seconds since an arbitrary origin."""
        return _time.monotonic()

    def time(self) -> float:
        """POSIX seconds, UTC."""
        return _time.time()

    def sleep(self, seconds: float) -> None:
        """Sleep in real time."""
        if seconds > 0:
            _time.sleep(seconds)


class ScaledClock:
    """Time running ``speedup`` times faster than real time, from a common start.

    ``time()`` starts at the real POSIX time when the clock is made (or ``epoch`` if given) and
    then advances ``speedup`` simulated seconds per real second.
    """

    def __init__(self, speedup: float = 1.0, epoch: float | None = None) -> None:
        if not speedup > 0:
            raise ValueError(f"speedup must be > 0, got {speedup!r}")
        self.speedup = float(speedup)
        self._real0 = _time.monotonic()
        self._epoch = _time.time() if epoch is None else float(epoch)

    def monotonic(self) -> float:
        """Simulated seconds since the clock was made."""
        return (_time.monotonic() - self._real0) * self.speedup

    def time(self) -> float:
        """Simulated POSIX seconds."""
        return self._epoch + self.monotonic()

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of simulated time (``seconds / speedup`` real seconds)."""
        if seconds > 0:
            _time.sleep(seconds / self.speedup)


class VirtualClock:
    """A clock that moves only by :meth:`advance` or :meth:`sleep` (which advances it at once).

    Thread-safe. ``sleep`` returns immediately after moving time forward, so code under test that
    waits for a timeout runs at full speed and deterministically.
    """

    def __init__(self, start: float = 0.0, epoch: float = 1_700_000_000.0) -> None:
        self._now = float(start)
        self._epoch = float(epoch)
        self._lock = threading.Lock()

    def monotonic(self) -> float:
        """Current virtual seconds."""
        with self._lock:
            return self._now

    def time(self) -> float:
        """Virtual POSIX seconds."""
        return self._epoch + self.monotonic()

    def advance(self, seconds: float) -> None:
        """Move time forward."""
        if seconds < 0:
            raise ValueError("a clock does not go back")
        with self._lock:
            self._now += seconds

    def sleep(self, seconds: float) -> None:
        """Advance by ``seconds`` and return."""
        if seconds > 0:
            self.advance(seconds)
