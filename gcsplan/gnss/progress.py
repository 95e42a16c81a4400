"""A progress bar on stderr: redrawn in place on a terminal, a few plain lines otherwise."""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Callable as ``bar(done, total, what)`` (the visibility progress callback).

    On a terminal it redraws one line (``\\r``); when the stream is not a
    terminal (a log file, CI) it writes a plain line at each quarter, so logs
    stay readable.
    """

    def __init__(self, label: str, stream: TextIO | None = None, width: int = 28) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_quarter = -1
        self._closed = False

    def __call__(self, done: int, total: int, what: str) -> None:
        if self._closed:
            return
        frac = 1.0 if total <= 0 else min(max(done / total, 0.0), 1.0)
        if self.tty:
            fill = round(frac * self.width)
            bar = "#" * fill + "." * (self.width - fill)
            self.stream.write(f"\r{self.label} [{bar}] {frac:4.0%} {what[:30]:<30}")
            if frac >= 1.0:
                self.stream.write("\n")
                self._closed = True
            self.stream.flush()
            return
        quarter = int(frac * 4)
        if quarter > self._last_quarter:
            self._last_quarter = quarter
            self.stream.write(f"{self.label}: {frac:.0%} ({what})\n")
            self.stream.flush()
            if frac >= 1.0:
                self._closed = True
