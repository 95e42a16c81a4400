"""UTC times for satellite propagation: parsing, seconds from J2000 and sidereal time.

Times are handled as UTC and used as UT1 (the difference is below 0.9 s, a few
kilometres of satellite motion, which is invisible in a DOP map). Leap seconds
are ignored for the same reason.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime

import numpy as np
from numpy.typing import NDArray

from ..errors import GnssError

__all__ = ["J2000", "gmst", "j2000_seconds", "julian_date", "parse_utc"]

J2000 = datetime(2000, 1, 1, 12, 0, 0, tzinfo=UTC)
"""The J2000.0 epoch, 2000-01-01T12:00:00 UTC (taken as UT1)."""

_JD_J2000 = 2451545.0
_SECONDS_PER_DAY = 86400.0

TimeLike = datetime | Iterable[datetime]


def parse_utc(text: str, where: str = "--time") -> datetime:
    """Parse an ISO 8601 time with an explicit zone (``Z`` or ``+hh:mm``) into aware UTC.

    A time without a zone is refused: a mission time read as local time by mistake
    shifts the sky by 15 degrees per hour.

    >>> parse_utc("2026-06-01T10:00:00Z").isoformat()
    '2026-06-01T10:00:00+00:00'
    """
    raw = text.strip()
    try:
        value = datetime.fromisoformat(raw[:-1] + "+00:00" if raw.endswith(("Z", "z")) else raw)
    except ValueError:
        raise GnssError(
            f"{where}: {text!r} is not an ISO 8601 time (expected e.g. 2026-06-01T10:00:00Z)"
        ) from None
    if value.tzinfo is None or value.utcoffset() is None:
        raise GnssError(f"{where}: {text!r} has no time zone; add 'Z' for UTC (e.g. {raw}Z)")
    return value.astimezone(UTC)


def _as_list(times: TimeLike) -> list[datetime]:
    items = [times] if isinstance(times, datetime) else list(times)
    for t in items:
        if not isinstance(t, datetime) or t.tzinfo is None or t.utcoffset() is None:
            raise GnssError(f"time {t!r} must be a timezone-aware datetime (UTC)")
    return items


def j2000_seconds(times: TimeLike) -> NDArray[np.float64]:
    """Seconds from J2000.0 (UTC) for one aware datetime or a sequence, shape ``(T,)``."""
    return np.array([(t - J2000).total_seconds() for t in _as_list(times)], dtype=float)


def julian_date(seconds: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Split Julian date (whole part, fraction) of seconds from J2000, as sgp4 takes it."""
    days = np.asarray(seconds, dtype=float) / _SECONDS_PER_DAY
    whole = np.floor(days) + _JD_J2000
    return whole, days - np.floor(days)


def gmst(seconds: NDArray[np.float64]) -> NDArray[np.float64]:
    """Greenwich mean sidereal time (IAU 1982), radians in [0, 2 pi), of seconds from J2000.

    This is the rotation from the TEME frame of SGP4 to the Earth-fixed frame
    (polar motion neglected).
    """
    s = np.asarray(seconds, dtype=float)
    tu = s / (_SECONDS_PER_DAY * 36525.0)
    gmst_s = (
        67310.54841 + (876600.0 * 3600.0 + 8640184.812866) * tu + 0.093104 * tu**2 - 6.2e-6 * tu**3
    )
    return np.mod(gmst_s, _SECONDS_PER_DAY) * (2.0 * np.pi / _SECONDS_PER_DAY)
