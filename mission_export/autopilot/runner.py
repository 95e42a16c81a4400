"""Run simulated vehicles: one thread serving any number of them through one selector.

The runner sleeps until a socket is readable or the earliest vehicle deadline (converted from
simulated to real seconds with the clock's ``speedup``), but wakes at most ``max_rate`` times
a second when nothing arrives, so many fast-forwarded vehicles cost a bounded amount of CPU;
the physics catches up in fixed steps, so coarse wakeups do not change the flight.
"""

from __future__ import annotations

import logging
import selectors
import threading
from collections.abc import Iterable

from gcsplan.errors import ParameterError

from .vehicle import Vehicle

__all__ = ["VehicleRunner"]

_log = logging.getLogger("mission_export.autopilot.runner")


class VehicleRunner:
    """Serve ``vehicles`` from one loop, in a background thread or in the caller's.

    Parameters
    ----------
    vehicles : iterable of Vehicle
        The vehicles to run (they may share a clock).
    max_rate : float
        Most idle wakeups per real second.
    """

    def __init__(self, vehicles: Iterable[Vehicle], max_rate: float = 200.0) -> None:
        self.vehicles = list(vehicles)
        if not max_rate > 0:
            raise ParameterError(f"runner max_rate: expected > 0, got {max_rate!r}")
        self.min_wait = 1.0 / max_rate
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def start(self) -> VehicleRunner:
        """Run in a daemon thread; returns self."""
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._guarded, name="vehicles", daemon=True)
            self._thread.start()
        return self

    def stop(self, close: bool = True) -> None:
        """Stop the loop (and close the vehicles' sockets)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if close:
            for v in self.vehicles:
                v.close()

    def __enter__(self) -> VehicleRunner:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _guarded(self) -> None:
        try:
            self.run_forever()
        except BaseException as exc:  # keep it for the owner: a dead vehicle must not pass silently
            self.error = exc
            _log.exception("vehicle loop died")

    def run_forever(self) -> None:
        """Serve until :meth:`stop` (or KeyboardInterrupt in the calling thread)."""
        sel = selectors.DefaultSelector()
        for v in self.vehicles:
            sel.register(v.sock, selectors.EVENT_READ, v)
        try:
            while not self._stop.is_set():
                wait = 0.1
                for v in self.vehicles:
                    speedup = float(getattr(v.clock, "speedup", 1.0))
                    wait = min(wait, (v.next_deadline() - v.now()) / speedup)
                for key, _ in sel.select(timeout=max(wait, self.min_wait)):
                    key.data.on_readable()
                for v in self.vehicles:
                    v.tick()
        finally:
            sel.close()
