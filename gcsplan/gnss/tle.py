"""Real orbits from a two-line element (TLE) file, propagated with SGP4.

SGP4 comes from the optional ``sgp4`` package (``pip install 'gcsplan[gnss]'``).
Positions come out in the TEME frame and are turned Earth-fixed by the
Greenwich mean sidereal time (polar motion neglected: metres at 20 000 km).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import GnssError
from .timeutil import gmst, julian_date

__all__ = ["TleConstellation", "load_tle", "system_of"]

FloatArray = NDArray[np.float64]

_SYSTEM_WORDS = (
    ("galileo", ("GALILEO", "GSAT")),
    ("gps", ("GPS", "NAVSTAR")),
    ("glonass", ("GLONASS", "COSMOS", "KOSMOS")),
    ("beidou", ("BEIDOU", "COMPASS")),
    ("qzss", ("QZS", "MICHIBIKI")),
)


def system_of(name: str) -> str:
    """The GNSS a TLE name belongs to (``"gps"``, ``"galileo"``, ...) or ``"other"``."""
    upper = name.upper()
    for system, words in _SYSTEM_WORDS:
        if any(w in upper for w in words):
            return system
    return "other"


def _import_sgp4() -> Any:
    try:
        from sgp4.api import Satrec, SatrecArray
    except ImportError:
        raise GnssError(
            "reading a TLE file needs the optional 'sgp4' package: pip install 'gcsplan[gnss]'"
        ) from None
    return Satrec, SatrecArray


@dataclass(frozen=True)
class TleConstellation:
    """Satellites from a TLE file, propagated by SGP4.

    ``names`` are the TLE names (or ``"NORAD n"`` for two-line sets without a
    name line); ``systems`` come from the names (:func:`system_of`), so that
    each GNSS gets its own receiver clock; ``epochs`` are the element epochs,
    seconds from J2000 (UTC).
    """

    names: tuple[str, ...]
    systems: tuple[str, ...]
    epochs: FloatArray
    source: str
    _array: Any

    def ecef(self, seconds: FloatArray) -> FloatArray:
        """ECEF positions, metres, shape ``(T, S, 3)``, at seconds from J2000 (UTC).

        A satellite SGP4 cannot propagate to a time (decayed, bad elements)
        gets NaN there, which the visibility code treats as below the horizon.
        """
        t = np.atleast_1d(np.asarray(seconds, dtype=float))
        jd, fr = julian_date(t)
        err, r, _ = self._array.sgp4(jd, fr)  # r: (S, T, 3) km, TEME
        r = np.where((err == 0)[..., None], r, np.nan) * 1000.0
        theta = gmst(t)  # (T,)
        c, s = np.cos(theta)[None, :], np.sin(theta)[None, :]
        x = c * r[..., 0] + s * r[..., 1]
        y = -s * r[..., 0] + c * r[..., 1]
        out = np.stack([x, y, r[..., 2]], axis=-1)  # (S, T, 3)
        return np.transpose(out, (1, 0, 2))

    def check_age(self, seconds: float, max_age_days: float) -> None:
        """Raise :class:`GnssError` if any element set is older or newer than ``max_age_days``."""
        age = np.abs(seconds - self.epochs) / 86400.0
        worst = int(np.argmax(age))
        if age[worst] > max_age_days:
            raise GnssError(
                f"{self.source}: elements of {self.names[worst]!r} are {age[worst]:.0f} days from "
                f"the mission time (limit {max_age_days:g}); get a fresh TLE file"
            )


def load_tle(path: str | Path) -> TleConstellation:
    """Read a TLE file (three-line sets with names, or bare two-line sets).

    Raises :class:`GnssError` naming the file and line when a set is malformed or
    the file holds no satellite.
    """
    satrec, satrec_array = _import_sgp4()
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise GnssError(f"{p}: cannot read TLE file ({exc.strerror or exc})") from None
    names: list[str] = []
    recs: list[Any] = []
    pending_name: str | None = None
    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if not line.strip():
            i += 1
            continue
        if line.startswith("1 ") and len(line) >= 64:
            if i + 1 >= len(lines) or not lines[i + 1].startswith("2 "):
                raise GnssError(f"{p}:{i + 1}: TLE line 1 is not followed by a line 2")
            l1, l2 = line, lines[i + 1].rstrip()
            try:
                rec = satrec.twoline2rv(l1, l2)
            except (ValueError, IndexError) as exc:
                raise GnssError(f"{p}:{i + 1}: malformed TLE ({exc})") from None
            if rec.error != 0:
                raise GnssError(f"{p}:{i + 1}: SGP4 refuses these elements (code {rec.error})")
            names.append(pending_name or f"NORAD {rec.satnum}")
            recs.append(rec)
            pending_name = None
            i += 2
            continue
        if line.startswith(("1 ", "2 ")):
            raise GnssError(f"{p}:{i + 1}: TLE line is too short ({len(line)} characters, need 69)")
        pending_name = line.strip().removeprefix("0 ").strip()
        i += 1
    if not recs:
        raise GnssError(f"{p}: no two-line element sets found")
    epochs = np.array([(r.jdsatepoch - 2451545.0 + r.jdsatepochF) * 86400.0 for r in recs])
    return TleConstellation(
        names=tuple(names),
        systems=tuple(system_of(n) for n in names),
        epochs=epochs,
        source=str(p),
        _array=satrec_array(recs),
    )
