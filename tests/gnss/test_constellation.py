"""Nominal constellations, time handling and sky geometry."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from pyproj import Transformer

from gcsplan.errors import GnssError, ParameterError
from gcsplan.geodesy import LocalFrame
from gcsplan.gnss.constellation import (
    EARTH_ROTATION_RATE,
    SIDEREAL_DAY,
    SystemSubset,
    galileo_nominal,
    gps_nominal,
    nominal_constellations,
    satellite_ecef,
)
from gcsplan.gnss.dop import dop
from gcsplan.gnss.sky import look_angles
from gcsplan.gnss.timeutil import gmst, j2000_seconds, parse_utc
from gcsplan.gnss.visibility import VisibilityParams, compute_visibility

MU_EARTH = 3.986004418e14  # m^3/s^2, WGS84


def _day(start: datetime, step_min: float) -> list[datetime]:
    return [start + timedelta(minutes=step_min * k) for k in range(int(24 * 60 / step_min))]


def test_gmst_matches_the_gps_table_epoch():
    """GMST at the GPS table epoch equals its stated Greenwich hour angle (279.06 deg)."""
    theta = np.degrees(gmst(j2000_seconds(datetime(1993, 7, 1, tzinfo=UTC))))[0]
    assert theta == pytest.approx(279.06, abs=0.01)


def test_gmst_at_j2000_is_the_iau_constant():
    """GMST at J2000.0 is 18h41m50.548s (IAU 1982), i.e. 280.46062 deg."""
    theta = np.degrees(gmst(np.array([0.0])))[0]
    assert theta == pytest.approx(280.46062, abs=1e-4)


@pytest.mark.parametrize("make", [gps_nominal, galileo_nominal])
def test_orbits_are_circular_keplerian(make):
    """Radius is constant and the inertial speed is the circular speed sqrt(mu / a)."""
    c = make()
    t = j2000_seconds(datetime(2026, 6, 1, 10, tzinfo=UTC))[0] + np.array([0.0, 1.0])
    r = c.ecef(t)
    assert np.allclose(np.linalg.norm(r, axis=-1), c.semi_major_axis, rtol=1e-12)
    v_ecef = r[1] - r[0]  # 1 s finite difference, m/s
    omega = np.array([0.0, 0.0, EARTH_ROTATION_RATE])
    v_inertial = v_ecef + np.cross(omega, 0.5 * (r[0] + r[1]))
    speed = np.linalg.norm(v_inertial, axis=-1)
    assert np.allclose(speed, np.sqrt(MU_EARTH / c.semi_major_axis), rtol=2e-3)


def test_gps_ground_track_repeats_every_sidereal_day():
    """Two revolutions per sidereal day: ECEF positions repeat one sidereal day later (to 50 m
    of 26 560 km; half a day later they are on the other side of the Earth's axis)."""
    c = gps_nominal()
    t0 = j2000_seconds(datetime(2026, 6, 1, tzinfo=UTC))[0]
    r = c.ecef(np.array([t0, t0 + SIDEREAL_DAY, t0 + SIDEREAL_DAY / 2]))
    assert np.max(np.linalg.norm(r[0] - r[1], axis=-1)) < 50.0
    assert np.min(np.linalg.norm(r[0] - r[2], axis=-1)) > 1e6


def test_galileo_walker_layout():
    """Galileo: 3 planes 120 deg apart at 56 deg inclination, 8 satellites each 45 deg apart."""
    c = galileo_nominal()
    t = c.epoch + np.array([0.0, 1.0])
    r = c.ecef(t)
    v_inertial = (r[1] - r[0]) + np.cross([0.0, 0.0, EARTH_ROTATION_RATE], r[0])
    normals = np.cross(r[0], v_inertial)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    incl = np.degrees(np.arccos(normals[:, 2]))
    assert np.allclose(incl, 56.0, atol=0.05)
    planes = [normals[p * 8] for p in range(3)]
    for p in range(3):
        assert np.allclose(normals[p * 8 : p * 8 + 8], planes[p], atol=1e-3)
    node_lon = [np.degrees(np.arctan2(n[0], -n[1])) for n in planes]  # node direction z x n
    gaps = np.mod(np.diff(node_lon + node_lon[:1]), 360.0)
    assert np.allclose(gaps, 120.0, atol=0.1)
    u = r[0, :8] / np.linalg.norm(r[0, :8], axis=1, keepdims=True)
    angles = np.degrees(np.arccos(np.clip(np.sum(u * np.roll(u, -1, axis=0), axis=1), -1, 1)))
    assert np.allclose(angles, 45.0, atol=0.01)


@pytest.mark.parametrize("hour", [0, 4, 8, 12, 16, 20])
def test_open_sky_at_45n_sees_6_to_12_gps_with_pdop_below_3(hour, scenario_factory):
    """No buildings at 45 N 7 E: 6-12 GPS satellites above 10 deg and PDOP < 3 at every point."""
    scenario = scenario_factory(bounds=(-20.0, -20.0, 20.0, 20.0), lat=45.0, lon=7.0)
    when = datetime(2026, 6, 1, hour, tzinfo=UTC)
    vm = compute_visibility(
        scenario, when, VisibilityParams(spacing=10.0, levels=(10.0,)), [gps_nominal()]
    )
    assert 6 <= len(vm.sky) <= 12
    assert np.all(vm.n_visible == len(vm.sky))
    assert np.all(vm.pdop < 3.0)
    assert np.all(vm.sky.elevation >= 10.0)


@pytest.mark.parametrize("lon", [-90.0, 7.0, 120.0])
def test_open_sky_at_45n_through_a_day(lon):
    """Hourly over a day at 45 N: GPS alone has 6-12 in view and PDOP < 3 at >= 75 % of the hours
    and never fewer than 5 or PDOP above 6 (the 24-slot baseline dips to 5 at times);
    GPS + Galileo always has PDOP < 2.5 and at least 11 satellites."""
    frame = LocalFrame(45.0, lon, 0.0)
    times = [datetime(2026, 6, 1, h, tzinfo=UTC) for h in range(24)]
    ecef, _, systems = satellite_ecef(nominal_constellations(), j2000_seconds(times))
    los, el, _ = look_angles(frame, ecef)
    is_gps = np.array([s == "gps" for s in systems])
    good = []
    for k in range(len(times)):
        gps = (el[k] >= 10.0) & is_gps
        both = el[k] >= 10.0
        p_gps = float(
            dop(los[k][gps], ["gps"] * int(gps.sum()), np.ones(int(gps.sum()), bool)).pdop
        )
        sys_both = [systems[i] for i in np.flatnonzero(both)]
        p_both = float(dop(los[k][both], sys_both, np.ones(len(sys_both), bool)).pdop)
        assert gps.sum() >= 5 and p_gps < 6.0
        assert both.sum() >= 11 and p_both < 2.5
        good.append(6 <= gps.sum() <= 12 and p_gps < 3.0)
    assert np.mean(good) >= 0.75


def test_naples_5deg_mask_over_a_day():
    """40.86 N 14.28 E, 5 deg mask, one day: 6-10 GPS in view at 99 % of epochs (never below 5
    or above 10) and median PDOP about 1.8, the expected figure for the 24-slot baseline."""
    frame = LocalFrame(40.86, 14.28, 0.0)
    times = _day(datetime(2026, 3, 10, tzinfo=UTC), 5.0)
    los, el, _ = look_angles(frame, gps_nominal().ecef(j2000_seconds(times)))
    above = el >= 5.0
    counts = above.sum(axis=1)
    pdops = np.array(
        [
            dop(los[k][above[k]], ["gps"] * counts[k], np.ones(counts[k], bool)).pdop
            for k in range(len(times))
        ]
    )
    assert counts.min() >= 5 and counts.max() <= 10
    assert np.mean((counts >= 6) & (counts <= 10)) >= 0.99
    assert 1.6 <= np.median(pdops) <= 2.0


def test_look_angles_agree_with_pyproj_topocentric():
    """ENU line of sight from our rotation equals pyproj's cart/topocentric conversion."""
    frame = LocalFrame(60.17, 24.94, 12.0)
    ecef = gps_nominal().ecef(j2000_seconds(datetime(2026, 6, 1, 10, tzinfo=UTC)))[0]
    los, el, az = look_angles(frame, ecef)
    topo = Transformer.from_pipeline(
        "+proj=topocentric +ellps=WGS84 +lat_0=60.17 +lon_0=24.94 +h_0=12.0"
    )
    e, n, u = topo.transform(ecef[:, 0], ecef[:, 1], ecef[:, 2])
    ref = np.column_stack([e, n, u])
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    assert np.allclose(los, ref, atol=1e-9)
    assert np.allclose(el, np.degrees(np.arcsin(ref[:, 2])), atol=1e-6)
    ref_az = np.degrees(np.arctan2(ref[:, 0], ref[:, 1])) % 360.0
    assert np.allclose(np.cos(np.radians(az - ref_az)), 1.0, atol=1e-9)


def test_vectorised_over_times_equals_one_by_one():
    """ecef over T times equals T single-time calls, for both nominal constellations."""
    times = _day(datetime(2026, 6, 1, tzinfo=UTC), 180.0)
    sources = nominal_constellations()
    all_at_once, names, systems = satellite_ecef(sources, j2000_seconds(times))
    assert all_at_once.shape == (len(times), 48, 3)
    assert systems.count("gps") == 24 and systems.count("galileo") == 24
    assert len(set(names)) == 48
    for k, t in enumerate(times):
        single, _, _ = satellite_ecef(sources, j2000_seconds(t))
        assert np.allclose(single[0], all_at_once[k])


def test_system_subset_keeps_only_the_named_systems():
    """A SystemSubset of both constellations holds just the GPS satellites, positions unchanged."""
    both = nominal_constellations()
    gps = SystemSubset(_Joined(both), ["gps"])
    t = j2000_seconds(datetime(2026, 6, 1, tzinfo=UTC))
    assert set(gps.systems) == {"gps"} and len(gps.names) == 24
    assert np.allclose(gps.ecef(t), both[0].ecef(t))


class _Joined:
    def __init__(self, sources):
        self.sources = sources
        self.names = tuple(n for s in sources for n in s.names)
        self.systems = tuple(y for s in sources for y in s.systems)

    def ecef(self, seconds):
        return satellite_ecef(self.sources, seconds)[0]


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("2026-06-01T10:00:00", "no time zone"),
        ("yesterday", "not an ISO 8601 time"),
        ("2026-13-01T10:00:00Z", "not an ISO 8601 time"),
        ("", "not an ISO 8601 time"),
    ],
)
def test_bad_times_are_one_line_errors(text, pattern):
    """Times without a zone or not ISO 8601 raise GnssError naming --time."""
    with pytest.raises(GnssError, match=pattern) as info:
        parse_utc(text)
    assert "--time" in str(info.value) and "\n" not in str(info.value)


def test_offsets_are_converted_to_utc():
    """A +02:00 time is the same instant as the Z time two hours earlier."""
    assert parse_utc("2026-06-01T12:00:00+02:00") == parse_utc("2026-06-01T10:00:00Z")


def test_unknown_constellation_is_refused_with_a_suggestion():
    """'galilei' is refused, listing the valid names and suggesting 'galileo'."""
    with pytest.raises(ParameterError, match="did you mean 'galileo'"):
        nominal_constellations(["gps", "galilei"])
