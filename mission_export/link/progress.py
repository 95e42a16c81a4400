"""Per-vehicle progress of fleet operations, on a terminal or as plain lines.

On a terminal (``stream.isatty()``) the display keeps one line per vehicle and redraws the block
in place (ANSI cursor-up and erase-line), at most ``refresh_hz`` times a second. Anywhere else (a
pipe, a CI log, a file) it prints a plain line when a vehicle starts a new phase and at every
quarter of a phase, so logs stay short and readable.
"""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass
from typing import TextIO

from ..clock import Clock, SystemClock

__all__ = ["ProgressDisplay"]


@dataclass
class _Row:
    name: str
    phase: str = "waiting"
    done: int = 0
    total: int = 0
    quarter: int = -1


class ProgressDisplay:
    """Thread-safe progress lines, one per vehicle.

    Parameters
    ----------
    names : sequence of str
        Vehicle labels, in display order.
    stream : text stream
        Where to write (default ``sys.stdout``).
    tty : bool, optional
        Force terminal mode on or off (default: ``stream.isatty()``).
    clock : Clock
        Clock of the redraw throttle.
    refresh_hz : float
        Largest redraw rate on a terminal.
    """

    BAR = 20

    def __init__(
        self,
        names: list[str],
        stream: TextIO | None = None,
        tty: bool | None = None,
        clock: Clock | None = None,
        refresh_hz: float = 10.0,
    ) -> None:
        self.stream = stream if stream is not None else sys.stdout
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty()) if tty is None and callable(isatty) else bool(tty)
        self.clock = clock or SystemClock()
        self.period = 1.0 / refresh_hz
        self._rows = {n: _Row(n) for n in names}
        self._order = list(names)
        self._width = max((len(n) for n in names), default=4)
        self._lock = threading.Lock()
        self._drawn = 0
        self._last_draw = -float("inf")

    def update(self, name: str, phase: str, done: int = 0, total: int = 0) -> None:
        """Vehicle ``name`` is in ``phase`` with ``done`` of ``total`` items."""
        with self._lock:
            row = self._rows.setdefault(name, _Row(name))
            if name not in self._order:
                self._order.append(name)
            new_phase = phase != row.phase
            row.phase, row.done, row.total = phase, done, total
            if self.tty:
                now = self.clock.monotonic()
                if new_phase or done == total or now - self._last_draw >= self.period:
                    self._draw(now)
                return
            quarter = (4 * done // total) if total > 0 else 0
            if new_phase:
                row.quarter = -1
            if new_phase or quarter > row.quarter:
                row.quarter = quarter
                self.stream.write(self._text(row) + "\n")
                self.stream.flush()

    def close(self) -> None:
        """Final redraw (terminal) so the block shows the end state."""
        with self._lock:
            if self.tty:
                self._draw(self.clock.monotonic())

    def _text(self, row: _Row) -> str:
        name = row.name.ljust(self._width)
        if row.total <= 0:
            return f"{name}  {row.phase}"
        if not self.tty:
            return f"{name}  {row.phase} {row.done}/{row.total}"
        filled = self.BAR * row.done // row.total
        bar = "#" * filled + "-" * (self.BAR - filled)
        return f"{name}  {row.phase:<18} [{bar}] {row.done}/{row.total}"

    def _draw(self, now: float) -> None:
        out = []
        if self._drawn:
            out.append(f"\x1b[{self._drawn}F")  # back to the first line of the block
        for name in self._order:
            out.append("\x1b[2K" + self._text(self._rows[name]) + "\n")
        self.stream.write("".join(out))
        self.stream.flush()
        self._drawn = len(self._order)
        self._last_draw = now
