"""A shared simulation clock whose speedup can change while it runs.

The ground station talks to a simulated fleet in two phases with different needs: uploads and
arming are protocol exchanges whose timeouts on the vehicle side (a PX4-style vehicle gives up an
upload after 5 s without an item) are meant in real seconds, while the flight itself should be
fast-forwarded. :class:`WarpClock` is a :class:`~mission_export.clock.ScaledClock` (so every
component that knows how to sleep on a scaled clock keeps working) whose ``speedup`` may be set
at any moment: simulated time stays continuous and monotonic across the change.
"""

from __future__ import annotations

import threading
import time as _time

from ..clock import ScaledClock

__all__ = ["WarpClock"]


class WarpClock(ScaledClock):
    """Simulated seconds running ``speedup`` times faster than real time; ``speedup`` settable.

    Parameters
    ----------
    speedup : float
        Initial ratio of simulated to real seconds (> 0).
    epoch : float or None
        POSIX time (s) of simulated time 0; the real time now if None.

    >>> clock = WarpClock(1.0)
    >>> before = clock.monotonic()
    >>> clock.speedup = 50.0
    >>> clock.monotonic() >= before
    True
    """

    def __init__(self, speedup: float = 1.0, epoch: float | None = None) -> None:
        self._lock = threading.Lock()
        self._anchor = (_time.monotonic(), 0.0, 1.0)  # real s, simulated s, rate
        super().__init__(speedup, epoch)  # sets ``speedup`` through the property below

    @property
    def speedup(self) -> float:
        """Current ratio of simulated to real seconds."""
        return self._anchor[2]

    @speedup.setter
    def speedup(self, value: float) -> None:
        rate = float(value)
        if not rate > 0:
            raise ValueError(f"speedup must be > 0, got {value!r}")
        with self._lock:
            real = _time.monotonic()
            r0, s0, k = self._anchor
            self._anchor = (real, s0 + (real - r0) * k, rate)

    def monotonic(self) -> float:
        """Simulated seconds since the clock was made."""
        r0, s0, k = self._anchor
        return s0 + (_time.monotonic() - r0) * k

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of simulated time at the current speedup."""
        if seconds > 0:
            _time.sleep(seconds / self._anchor[2])
