"""Satellite constellations: Earth-fixed (ECEF) positions at any UTC time.

Two nominal constellations propagate as circular orbits:

* GPS: the 24 baseline slots of the GPS SPS Performance Standard (2001), Table 3-1,
  shipped as ``data/gps_nominal_24slot.csv``.
* Galileo: a nominal Walker 24/3/1 layout with the reference orbit of the Galileo
  Open Service Service Definition Document (semi-major axis 29 600.318 km,
  inclination 56 deg, 17 revolutions in 10 sidereal days).

Both are *nominal* layouts, good for DOP maps and for deciding where GNSS is
poor; they are not the broadcast almanac of any day. For the real sky of one
day, give a TLE file (:func:`gcsplan.gnss.tle.load_tle`).

Every source exposes ``names``, ``systems`` and ``ecef(seconds)``, vectorised
over satellites and times.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import resources
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..errors import GnssError, check_option
from .timeutil import gmst, j2000_seconds

__all__ = [
    "EARTH_ROTATION_RATE",
    "SIDEREAL_DAY",
    "SYSTEMS",
    "CircularConstellation",
    "SatelliteSource",
    "SystemSubset",
    "galileo_nominal",
    "gps_nominal",
    "nominal_constellations",
    "satellite_ecef",
]

EARTH_ROTATION_RATE = 7.2921151467e-5
"""omega_E, rad/s (WGS84)."""

SIDEREAL_DAY = 86164.0905
"""Seconds in one sidereal day."""

SYSTEMS = ("gps", "galileo")
"""The constellations with a nominal model, in clock-column order."""

FloatArray = NDArray[np.float64]


class SatelliteSource(Protocol):
    """Anything that gives ECEF satellite positions: nominal orbits or TLEs."""

    @property
    def names(self) -> tuple[str, ...]:
        """One name per satellite (slot like ``"GPS A1"`` or the TLE name)."""
        ...

    @property
    def systems(self) -> tuple[str, ...]:
        """One system per satellite (``"gps"``, ``"galileo"``, ...): one clock each."""
        ...

    def ecef(self, seconds: FloatArray) -> FloatArray:
        """ECEF positions, metres, shape ``(T, S, 3)``, at seconds from J2000 (UTC)."""
        ...


@dataclass(frozen=True)
class CircularConstellation:
    """Satellites on circular orbits, propagated with a uniform argument of latitude.

    Parameters
    ----------
    names, systems : tuple of str
        One entry per satellite.
    semi_major_axis : float
        Orbit radius, metres.
    inclination : float
        Radians.
    raan, arg_lat : ndarray, shape (S,)
        Right ascension of the ascending node and argument of latitude at
        ``epoch``, radians (inertial).
    mean_motion : float
        Rate of the argument of latitude, rad/s.
    epoch : float
        Seconds from J2000 (UTC).
    earth_angle_epoch : float
        Greenwich hour angle of the vernal equinox at ``epoch``, radians; the
        Earth then turns at :data:`EARTH_ROTATION_RATE`.

    Notes
    -----
    The Earth-fixed longitude of the node is ``raan - (earth_angle_epoch +
    omega_E dt)`` and the argument of latitude ``arg_lat + mean_motion dt``; the
    position is the circular-orbit formula in the Earth-fixed frame. Nodal
    regression (J2) is left out: the nominal slots are a layout, not an ephemeris.
    """

    names: tuple[str, ...]
    systems: tuple[str, ...]
    semi_major_axis: float
    inclination: float
    raan: FloatArray
    arg_lat: FloatArray
    mean_motion: float
    epoch: float
    earth_angle_epoch: float

    def __post_init__(self) -> None:
        n = len(self.names)
        if len(self.systems) != n or np.shape(self.raan) != (n,) or np.shape(self.arg_lat) != (n,):
            raise GnssError("constellation: names, systems, raan and arg_lat differ in length")

    def ecef(self, seconds: FloatArray) -> FloatArray:
        """ECEF positions, metres, shape ``(T, S, 3)``, at seconds from J2000 (UTC)."""
        dt = np.atleast_1d(np.asarray(seconds, dtype=float)) - self.epoch
        u = self.arg_lat[None, :] + self.mean_motion * dt[:, None]
        node = self.raan[None, :] - (self.earth_angle_epoch + EARTH_ROTATION_RATE * dt[:, None])
        cu, su = np.cos(u), np.sin(u)
        cn, sn = np.cos(node), np.sin(node)
        ci, si = np.cos(self.inclination), np.sin(self.inclination)
        pos = np.stack([cu * cn - su * ci * sn, cu * sn + su * ci * cn, su * si], axis=-1)
        return pos * self.semi_major_axis


def gps_nominal() -> CircularConstellation:
    """The 24-slot baseline GPS constellation (SPS PS 2001, Table 3-1), circular orbits.

    Epoch 1993-07-01T00:00:00 UTC, Greenwich hour angle at epoch 279.06 deg,
    semi-major axis 26 559.7 km, inclination 55 deg, two revolutions per sidereal day.
    """
    text = resources.files("gcsplan.gnss").joinpath("data/gps_nominal_24slot.csv").read_text()
    rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    epoch = (
        datetime(1993, 7, 1, tzinfo=UTC) - datetime(2000, 1, 1, 12, tzinfo=UTC)
    ).total_seconds()
    return CircularConstellation(
        names=tuple(f"GPS {r['plane']}{r['slot']}" for r in rows),
        systems=("gps",) * len(rows),
        semi_major_axis=26_559_700.0,
        inclination=np.radians(55.0),
        raan=np.radians([float(r["raan_deg"]) for r in rows]),
        arg_lat=np.radians([float(r["arg_lat_deg"]) for r in rows]),
        mean_motion=4.0 * np.pi / SIDEREAL_DAY,
        epoch=epoch,
        earth_angle_epoch=np.radians(279.06),
    )


def galileo_nominal() -> CircularConstellation:
    """A nominal Galileo Walker 24/3/1 constellation, circular orbits.

    Planes A, B, C with right ascensions of the node 0, 120 and 240 deg; eight
    slots per plane, 45 deg apart; slot 1 of plane A at argument of latitude 0,
    and a 15 deg phase step from one plane to the next (Walker f = 1). Semi-major
    axis 29 600.318 km, inclination 56 deg, mean motion 17 revolutions per 10
    sidereal days (the ground-track repeat; period 14 h 04 min 42 s).

    Assumption, stated plainly: the epoch of this layout is 2016-01-01T00:00:00
    UTC with the node of plane A at right ascension 0. This is a nominal Walker
    layout, not the slot table of the Galileo OS SDD, and not authoritative for
    which satellite is where; it gives the geometry's statistics (how many in
    view, DOP) that a planning map needs.
    """
    epoch_dt = datetime(2016, 1, 1, tzinfo=UTC)
    epoch = j2000_seconds(epoch_dt)[0]
    planes = "ABC"
    names, raan, arg_lat = [], [], []
    for p, plane in enumerate(planes):
        for s in range(8):
            names.append(f"GAL {plane}{s + 1}")
            raan.append(120.0 * p)
            arg_lat.append(45.0 * s + 15.0 * p)
    return CircularConstellation(
        names=tuple(names),
        systems=("galileo",) * len(names),
        semi_major_axis=29_600_318.0,
        inclination=np.radians(56.0),
        raan=np.radians(raan),
        arg_lat=np.radians(arg_lat),
        mean_motion=2.0 * np.pi * 17.0 / (10.0 * SIDEREAL_DAY),
        epoch=epoch,
        earth_angle_epoch=float(gmst(np.array([epoch]))[0]),
    )


_NOMINAL = {"gps": gps_nominal, "galileo": galileo_nominal}


def nominal_constellations(systems: Sequence[str] = SYSTEMS) -> list[CircularConstellation]:
    """The nominal constellations named in ``systems`` (each one of :data:`SYSTEMS`)."""
    if not systems:
        raise GnssError("constellations: give at least one of " + ", ".join(SYSTEMS))
    return [_NOMINAL[check_option("constellation", s, SYSTEMS)]() for s in systems]


class SystemSubset:
    """The satellites of ``source`` that belong to ``systems`` (e.g. only GPS from a TLE file)."""

    def __init__(self, source: SatelliteSource, systems: Sequence[str]) -> None:
        self.source = source
        self.keep = [i for i, s in enumerate(source.systems) if s in systems]
        self.names = tuple(source.names[i] for i in self.keep)
        self.systems = tuple(source.systems[i] for i in self.keep)

    def ecef(self, seconds: FloatArray) -> FloatArray:
        """ECEF positions, metres, shape ``(T, S, 3)``, of the kept satellites."""
        return self.source.ecef(seconds)[:, self.keep]


def satellite_ecef(
    sources: Iterable[SatelliteSource], seconds: FloatArray
) -> tuple[FloatArray, tuple[str, ...], tuple[str, ...]]:
    """ECEF positions of every satellite of every source, ``(T, S, 3)``, with names and systems."""
    items = list(sources)
    if not items:
        raise GnssError("no satellites: give at least one constellation")
    t = np.atleast_1d(np.asarray(seconds, dtype=float))
    pos = np.concatenate([s.ecef(t) for s in items], axis=1)
    names = tuple(n for s in items for n in s.names)
    systems = tuple(y for s in items for y in s.systems)
    return pos, names, systems
