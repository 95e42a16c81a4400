"""What a fleet stream did, per vehicle: printable lines and an overall verdict."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["StreamReport", "VehicleOutcome"]


@dataclass(frozen=True)
class VehicleOutcome:
    """One vehicle's end state.

    Attributes
    ----------
    name : str
        ``"uav 2"``.
    sysid : int
        MAVLink system id.
    url : str
        Connection URL.
    phase : str
        Last phase: ``"done"``, ``"holding"``, ``"failed"``, ...
    lost : str or None
        Why the vehicle was declared lost, if it was.
    events : tuple of str
        What happened, in order, each with its mission time.
    sent : int
        Setpoints sent to it.
    """

    name: str
    sysid: int
    url: str
    phase: str
    lost: str | None
    events: tuple[str, ...]
    sent: int

    @property
    def ok(self) -> bool:
        """Flew its whole track and ended as planned, never lost."""
        return self.phase == "done" and self.lost is None

    def line(self) -> str:
        """One line: ``uav 1 sysid 1: done (4821 setpoints); landed and disarmed (t=+61.2 s)``."""
        head = f"{self.name} sysid {self.sysid}: {self.phase} ({self.sent} setpoints)"
        if self.lost:
            head += f"; LOST: {self.lost}"
        last = self.events[-1] if self.events else ""
        return f"{head}; {last}" if last else head


@dataclass(frozen=True)
class StreamReport:
    """The fleet's outcome and the scheduler's timing."""

    vehicles: Sequence[VehicleOutcome]
    aborted: str | None = None
    held_all: str | None = None
    ticks: int = 0
    skipped: int = 0
    max_late: float = 0.0

    @property
    def ok(self) -> bool:
        """Every vehicle flew its track and ended as planned."""
        return self.aborted is None and self.held_all is None and all(v.ok for v in self.vehicles)

    def lines(self) -> list[str]:
        """Per-vehicle lines, then the verdict and the stream's timing."""
        out = [v.line() for v in self.vehicles]
        if self.aborted:
            out.append(f"ABORTED: {self.aborted}")
        if self.held_all:
            out.append(
                f"HOLD-ALL: {self.held_all}; every vehicle was told to hold: take over from a "
                "ground station"
            )
        good = sum(v.ok for v in self.vehicles)
        out.append(
            f"{good} of {len(self.vehicles)} vehicles flew their tracks; {self.ticks} ticks, "
            f"{self.skipped} skipped, latest tick {self.max_late * 1000:.1f} ms late"
        )
        return out
