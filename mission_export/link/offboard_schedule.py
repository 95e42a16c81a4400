"""The stream scheduler: one thread, absolute deadlines on the fleet clock, no drift.

Tick ``k`` is due at ``origin + k / rate`` on the clock, computed from the tick index every time
(never by adding up ``sleep(period)``s, whose overshoots would accumulate into a drift). Every
vehicle is served in the same tick, so one process streams a whole fleet on one clock. A tick
that is late by more than a period (the process was starved) is sent once, for the index that is
due now, and the missed indices are counted in :attr:`StreamScheduler.skipped`: a late loop never
bursts old setpoints at a vehicle.

Waiting converts clock seconds to real seconds (a :class:`~mission_export.clock.ScaledClock`
at speedup K waits 1/K as long); a virtual clock is advanced by its own ``sleep``, so tests of
the scheduler are deterministic.

Pacing: a clock with a ``hold(until, key)`` method (a simulation's fast-forwarded clock) is told
every tick that time may not pass the tick's deadline plus ``lead``; when the stream thread is
starved (a busy machine) simulated time then waits for it instead of running on without
setpoints. :meth:`StreamScheduler.stop` releases the hold.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable

from gcsplan.errors import ParameterError

from ..clock import Clock, ScaledClock, SystemClock
from .connection import real_seconds

__all__ = ["StreamScheduler"]

_log = logging.getLogger("mission_export.link.offboard")


class StreamScheduler:
    """Call ``on_tick(k)`` at every deadline ``origin + k / rate`` of ``clock``.

    Parameters
    ----------
    clock : Clock
        The fleet clock.
    rate : float
        Ticks per second of clock time.
    on_tick : callable
        Called in the scheduler thread with the tick index; must be quick (it sends).
    max_gap : float, optional
        Longest time between ticks that still counts as a steady stream (default 5 periods).
    lead : float, optional
        How far a pace-able clock may run past the last tick's deadline (default 2 periods).

    Attributes
    ----------
    ticks, skipped : int
        Ticks run, and ticks dropped because the loop was more than a period late.
    max_late : float
        Largest lateness of a tick (clock seconds after its deadline).
    steady_since : float or None
        Clock time since which no two ticks were more than ``max_gap`` apart.
    error : BaseException or None
        What stopped the thread, if ``on_tick`` raised.
    """

    def __init__(
        self,
        clock: Clock,
        rate: float,
        on_tick: Callable[[int], None],
        max_gap: float | None = None,
        lead: float | None = None,
    ) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise ParameterError(f"stream rate: expected a number > 0 Hz, got {rate!r}")
        self.clock = clock
        self.rate = float(rate)
        self.on_tick = on_tick
        self.origin = 0.0
        self.ticks = 0
        self.skipped = 0
        self.max_late = 0.0
        self.max_gap = 5.0 / rate if max_gap is None else float(max_gap)
        self.steady_since: float | None = None
        self._last_tick: float | None = None
        self.lead = 2.0 / rate if lead is None else float(lead)
        self._hold: Callable[..., None] | None = getattr(clock, "hold", None)
        self.error: BaseException | None = None
        self._next = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def period(self) -> float:
        """Seconds of clock time between ticks."""
        return 1.0 / self.rate

    def deadline(self, k: int) -> float:
        """Clock time at which tick ``k`` is due."""
        return self.origin + k / self.rate

    def index_at(self, t: float) -> int:
        """Index of the last tick due at clock time ``t``."""
        return math.floor((t - self.origin) * self.rate + 1e-9)

    def start(self, origin: float | None = None) -> StreamScheduler:
        """Start the thread with tick 0 due at ``origin`` (default: now); returns self."""
        if self._thread is not None:
            raise RuntimeError("the scheduler is already running")
        self.origin = self.clock.monotonic() if origin is None else float(origin)
        self._next = max(0, self.index_at(self.clock.monotonic()))
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="offboard stream", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread (after the tick in progress)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._hold is not None:
            self._hold(math.inf, key=self)

    @property
    def running(self) -> bool:
        """Whether the thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def run_ticks(self, count: int) -> None:
        """Run ``count`` ticks in the calling thread (benchmarks and tests)."""
        self._next = max(self._next, self.index_at(self.clock.monotonic()))
        end = self._next + count
        while self._next < end and not self._stop.is_set():
            self._one()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._one()
        except BaseException as exc:  # the owner checks .error: a dead stream must be loud
            self.error = exc
            _log.exception("offboard stream stopped")

    def _one(self) -> None:
        k = self._next
        if not self._wait_until(self.deadline(k)):
            return
        now = self.clock.monotonic()
        due = self.index_at(now)
        if due > k:  # more than a period late: send what is due now, once
            self.skipped += due - k
            k = due
        self.max_late = max(self.max_late, now - self.deadline(k))
        self.on_tick(k)
        if self._hold is not None:
            self._hold(self.deadline(k) + self.lead, key=self)
        self.ticks += 1
        self._next = k + 1
        if self._last_tick is None or now - self._last_tick > self.max_gap:
            self.steady_since = now
        self._last_tick = now

    def _wait_until(self, deadline: float) -> bool:
        """Wait for ``deadline``; False if stopped meanwhile."""
        clock = self.clock
        while not self._stop.is_set():
            left = deadline - clock.monotonic()
            if left <= 0:
                return True
            if isinstance(clock, SystemClock | ScaledClock):
                self._stop.wait(real_seconds(clock, left))
            else:
                clock.sleep(left)
        return False
