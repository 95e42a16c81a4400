"""The two shipped scenarios: found through the package, load, and are fit for planning."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import shapely
import shapely.ops
from shapely.geometry import LineString, Point

from gcsplan.scenario.load import (
    DEFAULT_SCENARIO,
    OSM_ATTRIBUTION,
    default_scenario_dir,
    load_scenario,
    shipped_scenarios,
)

NAMES = ["helsinki-centre", "paper-synthetic"]


@pytest.fixture(scope="module", params=NAMES)
def scenario(request):
    return load_scenario(shipped_scenarios()[request.param])


def test_shipped_scenarios_are_found():
    """Both scenarios are found through importlib.resources; the default is helsinki-centre."""
    shipped = shipped_scenarios()
    assert set(NAMES) <= set(shipped)
    assert default_scenario_dir() == shipped[DEFAULT_SCENARIO]
    assert DEFAULT_SCENARIO == "helsinki-centre"
    assert load_scenario().name == "helsinki-centre"
    assert load_scenario("paper-synthetic").directory == shipped["paper-synthetic"]


def _inside_prism(footprint, floor, ceiling, p):
    return footprint.covers(Point(p[0], p[1])) and floor <= p[2] < ceiling


def test_targets_outside_buildings_and_obstacles(scenario):
    """No target lies inside any single building or any merged obstacle prism."""
    for t in scenario.targets:
        for b in scenario.buildings:
            assert not _inside_prism(b.footprint, b.base, b.height, t.position), (t.id, b.source)
        for o in scenario.obstacles:
            assert not _inside_prism(o.footprint, o.floor, o.ceiling, t.position), (t.id, o.id)


def test_targets_clear_of_safety_margin(scenario):
    """Every target is farther than the safety margin from every obstacle (3D distance)."""
    margin = scenario.planning.safety_margin
    for t in scenario.targets:
        p = Point(t.position[0], t.position[1])
        for o in scenario.obstacles:
            horizontal = o.footprint.distance(p)
            vertical = max(0.0, t.position[2] - o.ceiling, o.floor - t.position[2])
            assert np.hypot(horizontal, vertical) > margin, (t.id, o.id)


def test_zone_membership_brute_force(scenario):
    """Target.zone and ChallengingZone.target_ids agree with a direct 3D containment test."""
    for t in scenario.targets:
        holders = [
            z.id
            for z in scenario.zones
            if _inside_prism(z.footprint, z.floor, z.ceiling + 1e-9, t.position)
        ]
        assert holders == ([t.zone] if t.zone else [])
    for z in scenario.zones:
        assert set(z.target_ids) == {t.id for t in scenario.targets if t.zone == z.id}


def test_depot_in_the_open(scenario):
    """The depot is outside every obstacle and zone, at least 10 m from any building."""
    d = Point(scenario.depot.position[:2])
    for o in scenario.obstacles:
        assert o.footprint.distance(d) >= 10.0
    for z in scenario.zones:
        assert z.footprint.distance(d) > 10.0
    assert np.allclose(scenario.depot.position[:2], 0.0, atol=1e-6)  # origin = the depot


def test_zones_are_canyons_fit_for_fathers(scenario):
    """Zones barely overlap buildings, sit below the obstacles around them, have an open top
    and, where they hold targets, at least one lateral face with open air outside it."""
    for z in scenario.zones:
        near = [o for o in scenario.obstacles if o.footprint.distance(z.footprint) < 5.0]
        overlap = sum(o.footprint.intersection(z.footprint).area for o in scenario.obstacles)
        assert overlap / z.footprint.area < 0.02, z.id
        assert len(near) >= 2, z.id  # between buildings
        assert all(o.ceiling > z.ceiling for o in near), z.id
        assert not any(o.footprint.intersects(z.footprint.buffer(-0.5)) for o in scenario.obstacles)
        coords = list(z.footprint.exterior.coords)
        open_faces = 0
        for a, b in itertools.pairwise(coords):
            face = LineString([a, b])
            # a 3 m deep strip along the middle half of the face, outside the zone
            part = shapely.ops.substring(face, 0.25, 0.75, normalized=True)
            strip = part.buffer(3.0, cap_style="flat").difference(z.footprint)
            if not any(o.footprint.intersects(strip) for o in scenario.obstacles):
                open_faces += 1
        if z.target_ids:
            assert open_faces >= 1, z.id


def test_helsinki_centre_contents():
    """The default scenario: OSM buildings with height sources, ~15 targets, the zones asked for."""
    s = load_scenario(shipped_scenarios()["helsinki-centre"])
    assert s.attribution is not None and OSM_ATTRIBUTION in s.attribution
    counts = s.height_source_counts()
    assert counts["height"] > 0 and counts["levels"] > 0 and counts["default"] > 0
    assert len(s.buildings) > 50
    assert 13 <= len(s.targets) <= 18
    assert len(s.zones) >= 4
    assert any(z.fathers == 2 and z.target_ids for z in s.zones)
    assert any(not z.target_ids for z in s.zones)
    assert all(z.fathers <= s.fleet.uavs - 1 for z in s.zones)
    f = s.fleet
    assert (f.uavs, f.cruise_speed, f.challenging_speed) == (3, 8.0, 2.0)
    # about 400 m x 400 m of OSM data around 60.1707 N, 24.9398 E, clipped to the area
    lat, lon, _ = s.frame.to_geodetic(np.array([0.0, 0.0, 0.0]))
    assert abs(float(lat) - 60.1707) < 0.002 and abs(float(lon) - 24.9398) < 0.004
    x0, y0, x1, y1 = s.area.enu_bounds
    union = shapely.union_all([b.footprint for b in s.buildings])
    bx0, by0, bx1, by1 = union.bounds
    assert x0 - 1e-6 <= bx0 and bx1 <= x1 + 1e-6 and y0 - 1e-6 <= by0 and by1 <= y1 + 1e-6
    assert 300 < bx1 - bx0 < 520 and 300 < by1 - by0 < 520


def test_paper_synthetic_contents():
    """paper-synthetic follows Section 7.2: zones a-f, b and c empty, e two fathers, 14 + depot."""
    s = load_scenario(shipped_scenarios()["paper-synthetic"])
    assert [z.id for z in s.zones] == list("abcdef")
    empty = {z.id for z in s.zones if not z.target_ids}
    assert empty == {"b", "c"}
    assert {z.id: z.fathers for z in s.zones} == {"a": 1, "b": 1, "c": 1, "d": 1, "e": 2, "f": 1}
    assert len(s.targets) + 2 == 16  # the paper counts start and end
    inside = [t for t in s.targets if t.zone]
    assert len(inside) == 5
    assert all(t.service_time == 1.0 for t in inside)
    assert all(t.service_time == 0.0 for t in s.targets if not t.zone)
    f = s.fleet
    assert (f.uavs, f.cruise_speed, f.challenging_speed) == (3, 8.0, 2.0)
    assert s.attribution is None
    assert all(b.height_source == "feature" for b in s.buildings)
    x0, y0, x1, y1 = shapely.union_all([b.footprint for b in s.buildings]).bounds
    assert x1 - x0 == pytest.approx(300.0, abs=0.05)
    assert y1 - y0 == pytest.approx(280.0, abs=0.05)
    lat, lon, _ = s.frame.to_geodetic(np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0]))
    assert float(lat) == pytest.approx(40.857, abs=1e-5)
    assert float(lon) == pytest.approx(14.283, abs=1e-5)


@pytest.mark.parametrize("name", NAMES)
def test_positions_match_the_geojson(name):
    """Targets sit where the GeoJSON puts them (1 mm) at z = their alt above the flat ground."""
    folder = shipped_scenarios()[name]
    s = load_scenario(folder)
    data = json.loads((folder / "features.geojson").read_text())
    raw = {
        f["properties"]["id"]: f for f in data["features"] if f["properties"]["kind"] == "target"
    }
    for t in s.targets:
        lat, lon, _ = s.frame.to_geodetic(np.array(t.position))
        lon0, lat0 = raw[t.id]["geometry"]["coordinates"][:2]
        # metres per degree, ample for a 1 mm check over a few hundred metres
        north = (float(lat) - lat0) * 111_320.0
        east = (float(lon) - lon0) * 111_320.0 * np.cos(np.radians(lat0))
        assert np.hypot(north, east) < 0.05
        enu0 = s.frame.to_enu(lat0, lon0, s.ground_alt_amsl)
        assert np.hypot(*(np.array(t.position[:2]) - enu0[:2])) < 1e-3
        assert t.position[2] == raw[t.id]["properties"]["alt"]


def test_area_is_bounding_box_plus_margin():
    """The area of interest is the features' bounding box plus the 50 m default margin."""
    s = load_scenario(shipped_scenarios()["paper-synthetic"])
    pts = [Point(t.position[:2]) for t in s.targets] + [Point(s.depot.position[:2])]
    shapes = [z.footprint for z in s.zones] + [b.footprint for b in s.buildings]
    x0, y0, x1, y1 = shapely.union_all(pts + shapes).bounds
    assert s.area.enu_bounds == pytest.approx((x0 - 50, y0 - 50, x1 + 50, y1 + 50), abs=1e-6)
    corners = np.array([[x, y, 0.0] for x in (x0 - 50, x1 + 50) for y in (y0 - 50, y1 + 50)])
    lat, lon, _ = s.frame.to_geodetic(corners)
    expected = (lat.min(), lon.min(), lat.max(), lon.max())
    assert s.area.latlon_bounds == pytest.approx(expected, abs=1e-9)
