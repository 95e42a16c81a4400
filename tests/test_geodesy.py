"""LocalFrame against an independent ECEF-plus-rotation computation, and the unit helpers."""

from __future__ import annotations

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from gcsplan.geodesy import LocalFrame, deg_to_e7, e7_to_deg, enu_to_ned, ned_to_enu

WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)

ORIGINS = [(60.1707, 24.9398, 12.0), (40.857, 14.283, 80.0), (-33.9, 151.2, 0.0), (0.0, 0.0, 0.0)]


def _ecef(lat_deg: np.ndarray, lon_deg: np.ndarray, h: np.ndarray) -> np.ndarray:
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    return np.stack(
        [
            (n + h) * np.cos(lat) * np.cos(lon),
            (n + h) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - WGS84_E2) + h) * np.sin(lat),
        ],
        axis=-1,
    )


def _enu_reference(origin: tuple[float, float, float], lat, lon, h) -> np.ndarray:
    lat0, lon0, h0 = origin
    d = _ecef(np.asarray(lat), np.asarray(lon), np.asarray(h)) - _ecef(
        np.array(lat0), np.array(lon0), np.array(h0)
    )
    phi, lam = np.radians(lat0), np.radians(lon0)
    rot = np.array(
        [
            [-np.sin(lam), np.cos(lam), 0.0],
            [-np.sin(phi) * np.cos(lam), -np.sin(phi) * np.sin(lam), np.cos(phi)],
            [np.cos(phi) * np.cos(lam), np.cos(phi) * np.sin(lam), np.sin(phi)],
        ]
    )
    return d @ rot.T


def _ring_points(distance: float, n: int = 64) -> np.ndarray:
    rng = np.random.default_rng(7)
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    up = rng.uniform(-50, 300, n)
    return np.stack([distance * np.cos(ang), distance * np.sin(ang), up], axis=-1)


@pytest.mark.parametrize("origin", ORIGINS)
@pytest.mark.parametrize("distance", [1_000.0, 10_000.0])
def test_round_trip_below_micrometre(origin, distance):
    """ENU -> geodetic -> ENU returns the same points to better than 1e-6 m."""
    frame = LocalFrame(*origin)
    enu = _ring_points(distance)
    lat, lon, alt = frame.to_geodetic(enu)
    back = frame.to_enu(lat, lon, alt)
    assert np.max(np.abs(back - enu)) < 1e-6


@pytest.mark.parametrize("origin", ORIGINS)
@pytest.mark.parametrize("distance", [1_000.0, 10_000.0])
def test_agrees_with_independent_ecef_rotation(origin, distance):
    """pyproj's pipeline equals a hand-written ECEF difference rotated into ENU, below 1e-6 m."""
    frame = LocalFrame(*origin)
    enu = _ring_points(distance)
    lat, lon, alt = frame.to_geodetic(enu)
    ref = _enu_reference(origin, lat, lon, alt)
    assert np.max(np.abs(ref - enu)) < 1e-6


def test_origin_maps_to_zero_and_up_is_altitude():
    """The origin is (0, 0, 0) and a point straight above it has only an Up component."""
    frame = LocalFrame(60.17, 24.94, 15.0)
    assert np.allclose(frame.to_enu(60.17, 24.94, 15.0), 0.0, atol=1e-9)
    assert np.allclose(frame.to_enu(60.17, 24.94, 115.0), [0.0, 0.0, 100.0], atol=1e-6)


def test_vectorised_shapes():
    """Arrays broadcast and give one ENU row per point."""
    frame = LocalFrame(40.0, 14.0)
    out = frame.to_enu(np.full(5, 40.001), np.linspace(14.0, 14.01, 5), 0.0)
    assert out.shape == (5, 3)
    assert np.all(np.diff(out[:, 0]) > 0)  # east grows with longitude


@pytest.mark.parametrize("lat, lon", [(91.0, 0.0), (-90.5, 0.0), (0.0, 181.0), (float("nan"), 0.0)])
def test_bad_origin_refused(lat, lon):
    """An origin off the globe is a ParameterError."""
    with pytest.raises(ParameterError):
        LocalFrame(lat, lon)


def test_enu_ned_is_the_swap_and_sign():
    """NED is (north, east, down) = (y, x, -z), and the inverse returns the input."""
    enu = np.array([[1.0, 2.0, 3.0], [-4.0, 5.5, -6.0]])
    ned = enu_to_ned(enu)
    assert np.array_equal(ned, [[2.0, 1.0, -3.0], [5.5, -4.0, 6.0]])
    assert np.array_equal(ned_to_enu(ned), enu)


@pytest.mark.parametrize(
    "deg, e7",
    [(60.1707, 601707000), (-33.8688197, -338688197), (0.00000005, 1), (-0.00000005, -1),
     (0.000000049, 0), (179.9999999, 1799999999), (-180.0, -1800000000)],
)
def test_degrees_to_e7_rounds_to_nearest(deg, e7):
    """deg_to_e7 rounds to the nearest integer, half away from zero."""
    assert deg_to_e7(deg) == e7


def test_e7_round_trip_is_exact_for_integers():
    """Every degE7 integer survives e7 -> degrees -> e7."""
    rng = np.random.default_rng(3)
    ints = rng.integers(-1_800_000_000, 1_800_000_000, 10_000)
    assert np.array_equal(deg_to_e7(e7_to_deg(ints)), ints)
