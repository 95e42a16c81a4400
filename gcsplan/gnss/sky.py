"""Where the satellites are in the local sky: ENU line-of-sight vectors, elevation, azimuth.

Satellites are 20 000 km away, so over an area of a few kilometres the line of
sight from every grid point is parallel to the one from the frame's origin to
within 1e-4 rad; one set of directions serves the whole grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..geodesy import LocalFrame

__all__ = ["SkyView", "ecef_to_enu_rotation", "geodetic_to_ecef", "look_angles", "sky_view"]

FloatArray = NDArray[np.float64]

_WGS84_A = 6_378_137.0
_WGS84_F = 1.0 / 298.257223563
_WGS84_E2 = _WGS84_F * (2.0 - _WGS84_F)


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt: float) -> FloatArray:
    """WGS84 geodetic (degrees, degrees, metres) -> ECEF metres, shape ``(3,)``."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = _WGS84_A / np.sqrt(1.0 - _WGS84_E2 * np.sin(lat) ** 2)
    return np.array(
        [
            (n + alt) * np.cos(lat) * np.cos(lon),
            (n + alt) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - _WGS84_E2) + alt) * np.sin(lat),
        ]
    )


def ecef_to_enu_rotation(lat_deg: float, lon_deg: float) -> FloatArray:
    """The 3x3 matrix whose rows are the local east, north and up unit vectors in ECEF."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


@dataclass(frozen=True)
class SkyView:
    """Satellites above the mask angle at one time, seen from the frame's origin.

    ``los`` holds unit line-of-sight vectors toward each satellite in the local
    ENU frame (shape ``(S, 3)``); ``elevation`` and ``azimuth`` are degrees
    (azimuth clockwise from north); ``names`` and ``systems`` one entry each.
    """

    los: FloatArray
    elevation: FloatArray
    azimuth: FloatArray
    names: tuple[str, ...]
    systems: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.names)


def look_angles(frame: LocalFrame, ecef: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Line of sight from the frame's origin to ECEF points (..., 3).

    Returns
    -------
    los : ndarray (..., 3)
        Unit vectors, local ENU.
    elevation, azimuth : ndarray (...)
        Degrees; azimuth clockwise from north in [0, 360).
    """
    origin = geodetic_to_ecef(frame.lat, frame.lon, frame.alt)
    rot = ecef_to_enu_rotation(frame.lat, frame.lon)
    rel = np.asarray(ecef, dtype=float) - origin
    enu = rel @ rot.T
    los = enu / np.linalg.norm(enu, axis=-1, keepdims=True)
    elevation = np.degrees(np.arcsin(np.clip(los[..., 2], -1.0, 1.0)))
    azimuth = np.mod(np.degrees(np.arctan2(los[..., 0], los[..., 1])), 360.0)
    return los, elevation, azimuth


def sky_view(
    frame: LocalFrame,
    ecef: FloatArray,
    names: tuple[str, ...],
    systems: tuple[str, ...],
    mask_deg: float,
) -> SkyView:
    """The satellites of one epoch (``ecef`` shape ``(S, 3)``) above ``mask_deg``."""
    los, el, az = look_angles(frame, ecef)
    keep = el >= mask_deg
    idx = np.flatnonzero(keep)
    return SkyView(
        los=los[keep],
        elevation=el[keep],
        azimuth=az[keep],
        names=tuple(names[i] for i in idx),
        systems=tuple(systems[i] for i in idx),
    )
