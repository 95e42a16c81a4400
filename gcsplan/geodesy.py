"""WGS84 geodetic coordinates <-> one local East-North-Up frame, and the unit helpers.

Everything inside gcsplan is metres and seconds in one local ENU frame (x east,
y north, z up) about a geodetic origin. :class:`LocalFrame` converts with pyproj
(``+proj=cart`` then ``+proj=topocentric`` on WGS84). This module also holds the
one ENU <-> NED conversion and the one degrees <-> degE7 conversion; nobody
else rounds coordinates by hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pyproj import Transformer

from .errors import ParameterError

__all__ = ["LocalFrame", "deg_to_e7", "e7_to_deg", "enu_to_ned", "ned_to_enu"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LocalFrame:
    """A local ENU frame about a WGS84 origin.

    Parameters
    ----------
    lat, lon : float
        Origin latitude and longitude, degrees (WGS84).
    alt : float
        Origin altitude, metres AMSL (the scenario's ground altitude). Terrain is
        flat, so z = 0 is the ground and z is the height above ground.

    Notes
    -----
    AMSL altitudes are passed to PROJ as the third geodetic coordinate. The geoid
    separation is a constant offset over a few kilometres, so it cancels in every
    relative quantity the planner uses, and the round trip is exact.
    """

    lat: float
    lon: float
    alt: float = 0.0
    _fwd: Any = field(init=False, repr=False, compare=False)
    _inv: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat <= 90.0) or not np.isfinite(self.lat):
            raise ParameterError(f"origin latitude {self.lat!r} is outside -90..90 degrees")
        if not (-180.0 <= self.lon <= 180.0) or not np.isfinite(self.lon):
            raise ParameterError(f"origin longitude {self.lon!r} is outside -180..180 degrees")
        if not np.isfinite(self.alt):
            raise ParameterError(f"origin altitude {self.alt!r} is not a finite number")
        pipeline = (
            "+proj=pipeline +step +proj=cart +ellps=WGS84 "
            f"+step +proj=topocentric +ellps=WGS84 +lat_0={self.lat!r} +lon_0={self.lon!r} "
            f"+h_0={self.alt!r}"
        )
        transformer = Transformer.from_pipeline(pipeline)
        object.__setattr__(self, "_fwd", transformer)
        object.__setattr__(self, "_inv", transformer)

    def to_enu(self, lat: ArrayLike, lon: ArrayLike, alt: ArrayLike = 0.0) -> FloatArray:
        """Geodetic (degrees, degrees, metres AMSL) -> ENU metres, shape ``(..., 3)``."""
        la, lo, al = np.broadcast_arrays(
            np.asarray(lat, dtype=float), np.asarray(lon, dtype=float), np.asarray(alt, dtype=float)
        )
        e, n, u = self._fwd.transform(lo, la, al)
        return np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=-1)

    def to_geodetic(self, enu: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """ENU metres, shape ``(..., 3)`` -> (lat degrees, lon degrees, alt metres AMSL)."""
        p = np.asarray(enu, dtype=float)
        if p.shape[-1] != 3:
            raise ParameterError(f"ENU points need 3 coordinates, got shape {p.shape}")
        lo, la, al = self._inv.transform(p[..., 0], p[..., 1], p[..., 2], direction="INVERSE")
        return np.asarray(la), np.asarray(lo), np.asarray(al)

    def to_dict(self) -> dict[str, float]:
        """The origin as ``{"lat", "lon", "alt"}`` (degrees, degrees, metres AMSL)."""
        return {"lat": self.lat, "lon": self.lon, "alt": self.alt}


def enu_to_ned(enu: ArrayLike) -> FloatArray:
    """ENU (x east, y north, z up) -> NED (north, east, down): ``(y, x, -z)``.

    The one conversion between the two; works on positions, velocities and
    accelerations of shape ``(..., 3)``.
    """
    p = np.asarray(enu, dtype=float)
    return np.stack([p[..., 1], p[..., 0], -p[..., 2]], axis=-1)


def ned_to_enu(ned: ArrayLike) -> FloatArray:
    """NED (north, east, down) -> ENU (east, north, up); inverse of :func:`enu_to_ned`."""
    p = np.asarray(ned, dtype=float)
    return np.stack([p[..., 1], p[..., 0], -p[..., 2]], axis=-1)


def deg_to_e7(deg: ArrayLike) -> NDArray[np.int64] | int:
    """Degrees -> integer degE7, rounded to nearest (half away from zero).

    >>> deg_to_e7(60.1707)
    601707000
    >>> deg_to_e7(-0.00000005)
    -1
    """
    d = np.asarray(deg, dtype=float)
    scaled = d * 1e7
    out = (np.sign(scaled) * np.floor(np.abs(scaled) + 0.5)).astype(np.int64)
    return int(out) if out.ndim == 0 else out


def e7_to_deg(e7: ArrayLike) -> FloatArray | float:
    """Integer degE7 -> degrees.

    >>> e7_to_deg(601707000)
    60.1707
    """
    v = np.asarray(e7, dtype=np.int64) / 1e7
    return float(v) if np.ndim(v) == 0 else v
