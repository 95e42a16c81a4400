"""The rows of a flight check: one dataclass per kind of measurement, and the whole check.

Each row holds what was planned, what was measured (seconds from the mission start, metres,
m/s) and its tolerance, and says whether it passes (``ok``); :class:`FlightCheck` gathers them
and words the failures. Made by :func:`~.check.check_flight`, printed by :mod:`.table`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FlightCheck", "LandingRow", "ObstacleRow", "SpeedRow", "TargetRow", "ZoneRow"]


def _within(planned: float, flown: float | None, tol: float) -> bool:
    return flown is not None and abs(flown - planned) <= tol


@dataclass(frozen=True)
class ZoneRow:
    """One zone member's measured entry and exit (s from mission start) beside the plan's."""

    zone: str
    uav: int
    role: str  # "son", "hover father", "flyover father"
    planned_in: float
    planned_out: float
    flown_in: float | None
    flown_out: float | None
    tolerance: float

    @property
    def ok(self) -> bool:
        """Entry and exit both within the tolerance."""
        return _within(self.planned_in, self.flown_in, self.tolerance) and _within(
            self.planned_out, self.flown_out, self.tolerance
        )

    def describe(self) -> str:
        """What was measured, in words."""
        if self.flown_in is None or self.flown_out is None:
            return (
                f"not there between {self.planned_in:.1f} and {self.planned_out:.1f} s "
                f"(±{self.tolerance:g} s)"
            )
        return (
            f"entry {self.flown_in - self.planned_in:+.1f} s, exit "
            f"{self.flown_out - self.planned_out:+.1f} s (tolerance ±{self.tolerance:g} s)"
        )


@dataclass(frozen=True)
class TargetRow:
    """One target: planned arrival, measured first approach within the radius, closest miss."""

    uav: int
    target: str
    planned: float
    flown: float | None
    miss: float
    radius: float

    @property
    def ok(self) -> bool:
        """Reached (in order: the search starts where the previous target was reached)."""
        return self.flown is not None


@dataclass(frozen=True)
class ObstacleRow:
    """Closest approach of one UAV to what it must stay out of (negative: inside)."""

    uav: int
    clearance: float
    obstacle: str | None
    t: float | None
    tolerance: float

    @property
    def ok(self) -> bool:
        """No sample deeper inside than the tolerance."""
        return self.clearance >= -self.tolerance


@dataclass(frozen=True)
class SpeedRow:
    """Largest measured speed (m/s) of one UAV against its limits."""

    uav: int
    max_speed: float
    t: float | None
    limit: float
    zone_speed: float | None
    zone_limit: float | None
    slack: float

    @property
    def ok(self) -> bool:
        """Within the cruise limit, and within the zone limit inside its zones (as son)."""
        if self.max_speed > self.limit * (1 + self.slack):
            return False
        if self.zone_speed is not None and self.zone_limit is not None:
            return self.zone_speed <= self.zone_limit * (1 + self.slack)
        return True


@dataclass(frozen=True)
class LandingRow:
    """Whether a UAV landed and disarmed, and when it was last airborne (s)."""

    uav: int
    planned: float
    flown: float | None
    disarmed: bool

    @property
    def ok(self) -> bool:
        """Landed and disarmed before the run ended."""
        return self.disarmed and self.flown is not None


@dataclass(frozen=True)
class FlightCheck:
    """Every row of the check; ``passed`` only if all rows pass."""

    zones: tuple[ZoneRow, ...]
    targets: tuple[TargetRow, ...]
    obstacles: tuple[ObstacleRow, ...]
    speeds: tuple[SpeedRow, ...]
    landings: tuple[LandingRow, ...]

    @property
    def passed(self) -> bool:
        """Whether every check passed."""
        return not self.failures()

    def failures(self) -> list[str]:
        """One line per failed check, saying what was measured against what."""
        out = []
        for z in self.zones:
            if not z.ok:
                out.append(f"zone {z.zone}: uav{z.uav} ({z.role}) {z.describe()}")
        for t in self.targets:
            if not t.ok:
                out.append(
                    f"uav{t.uav}: target {t.target} not reached within {t.radius:g} m after "
                    f"the previous one (closest {t.miss:.1f} m)"
                )
        for o in self.obstacles:
            if not o.ok:
                out.append(
                    f"uav{o.uav}: {-o.clearance:.2f} m inside {o.obstacle} at {o.t:.1f} s "
                    f"(tolerance {o.tolerance:g} m)"
                )
        for s in self.speeds:
            if s.max_speed > s.limit * (1 + s.slack):
                out.append(
                    f"uav{s.uav}: {s.max_speed:.2f} m/s at {s.t:.1f} s, above the cruise "
                    f"speed {s.limit:g} m/s"
                )
            if s.zone_speed is not None and s.zone_limit is not None:
                if s.zone_speed > s.zone_limit * (1 + s.slack):
                    out.append(
                        f"uav{s.uav}: {s.zone_speed:.2f} m/s inside its zone, above the "
                        f"challenging-zone speed {s.zone_limit:g} m/s"
                    )
        for landing in self.landings:
            if not landing.ok:
                what = "did not disarm" if landing.flown is not None else "did not land"
                out.append(f"uav{landing.uav}: {what} before the run ended")
        return out
