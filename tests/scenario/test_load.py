"""The loader on small scenarios written in the test: frames, ids, zones, merges, warnings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import box

from gcsplan.errors import ScenarioError
from gcsplan.geodesy import LocalFrame
from gcsplan.scenario.load import OSM_ATTRIBUTION, load_scenario

REF = LocalFrame(60.0, 25.0, 0.0)

TOML = """name = "t"
{extra}
[fleet]
uavs = {uavs}
cruise_speed = 8.0
challenging_speed = 2.0
"""


def _ll(x: float, y: float) -> list[float]:
    lat, lon, _ = REF.to_geodetic(np.array([x, y, 0.0]))
    return [round(float(lon), 9), round(float(lat), 9)]


def _poly(x0, y0, x1, y1) -> dict:
    ring = [_ll(x0, y0), _ll(x1, y0), _ll(x1, y1), _ll(x0, y1), _ll(x0, y0)]
    return {"type": "Polygon", "coordinates": [ring]}


def _feature(kind: str, geometry: dict, **props) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": {"kind": kind, **props}}


def _point(x, y) -> dict:
    return {"type": "Point", "coordinates": _ll(x, y)}


def _write(tmp_path: Path, features: list[dict], extra: str = "", uavs: int = 3, osm: str = ""):
    (tmp_path / "scenario.toml").write_text(TOML.format(extra=extra, uavs=uavs))
    (tmp_path / "features.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features})
    )
    if osm:
        (tmp_path / "b.osm").write_text(osm)
    return tmp_path


BASE = [
    _feature("depot", _point(0, 0)),
    _feature("target", _point(100, 0), id="t1", alt=10.0),
]


def test_origin_defaults_to_depot_and_can_be_set(tmp_path):
    """Without [origin] the depot is (0, 0); with it the depot sits where the origin puts it."""
    s = load_scenario(_write(tmp_path, BASE))
    assert s.depot.position == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
    assert s.target("t1").position == pytest.approx((100.0, 0.0, 10.0), abs=1e-3)
    lat, lon, _ = REF.to_geodetic(np.array([-50.0, -20.0, 0.0]))
    extra = f"origin = {{ lat = {float(lat)!r}, lon = {float(lon)!r} }}"
    s2 = load_scenario(_write(tmp_path, BASE, extra=extra))
    assert s2.depot.position == pytest.approx((50.0, 20.0, 0.0), abs=1e-3)
    assert s2.frame.lat == pytest.approx(float(lat))


def test_ground_altitude_goes_to_the_frame(tmp_path):
    """ground_alt_amsl is the frame's altitude; heights in the file stay above ground."""
    s = load_scenario(_write(tmp_path, BASE, extra="ground_alt_amsl = 42.5"))
    assert s.frame.alt == 42.5 and s.ground_alt_amsl == 42.5
    assert s.target("t1").position[2] == 10.0


def test_toml_path_is_accepted(tmp_path):
    """load_scenario takes the scenario.toml itself as well as its folder."""
    folder = _write(tmp_path, BASE)
    assert load_scenario(folder / "scenario.toml").name == load_scenario(folder).name == "t"


def test_ids_and_zone_membership(tmp_path):
    """Feature-level and integer ids are read as strings; membership is 3D with the boundary in."""
    feats = [
        *BASE,
        {"type": "Feature", "id": "fid", "geometry": _point(30, 5),
         "properties": {"kind": "target", "alt": 5.0}},
        _feature("target", _point(30, 15), id=7, alt=5.0),
        _feature("target", _point(30, 10), id="high", alt=25.0),
        _feature("target", _point(40, 10), id="edge", alt=5.0),
        _feature("challenging", _poly(20, 0, 40, 20), id="z", ceiling=20.0, fathers=2),
    ]  # fmt: skip
    s = load_scenario(_write(tmp_path, feats))
    assert [t.id for t in s.targets] == ["t1", "fid", "7", "high", "edge"]
    assert s.zone("z").target_ids == ("fid", "7", "edge")
    assert s.target("high").zone is None and s.target("t1").zone is None
    assert s.target("edge").zone == "z"


def test_empty_zone_may_ask_more_fathers_than_the_fleet(tmp_path):
    """A zone without targets is an obstacle; its fathers count is not checked against the fleet."""
    feats = [*BASE, _feature("challenging", _poly(20, 20, 40, 40), id="z", ceiling=20, fathers=5)]
    s = load_scenario(_write(tmp_path, feats, uavs=2))
    assert s.zone("z").target_ids == ()


def test_no_fly_multipolygon_and_building_prisms(tmp_path):
    """A MultiPolygon no-fly zone gives one prism per part; touching buildings merge."""
    a, b = _poly(20, 20, 30, 30), _poly(50, 20, 60, 30)
    multi = {"type": "MultiPolygon", "coordinates": [a["coordinates"], b["coordinates"]]}
    feats = [
        *BASE,
        _feature("no_fly", multi, id="nf", floor=0.0, ceiling=80.0),
        _feature("no_fly", _poly(20, -40, 30, -30), ceiling=50.0),
        _feature("building", _poly(0, 50, 10, 60), height=12.0),
        _feature("building", _poly(10, 50, 20, 60), height=30.0, min_height=3.0),
    ]
    s = load_scenario(_write(tmp_path, feats))
    nofly = {o.id: o for o in s.obstacles if o.kind == "no_fly"}
    assert set(nofly) == {"nf.1", "nf.2", "no_fly-2"}
    assert nofly["nf.1"].ceiling == 80.0 and nofly["no_fly-2"].ceiling == 50.0
    (merged,) = [o for o in s.obstacles if o.kind == "building"]
    assert merged.ceiling == 30.0 and merged.floor == 0.0
    assert merged.footprint.area == pytest.approx(200.0, rel=1e-3)
    assert len(s.buildings) == 2 and {b.height_source for b in s.buildings} == {"feature"}


OSM = """<?xml version='1.0' encoding='UTF-8'?>
<osm version="0.6">
{nodes}
 <way id="5" version="1">{refs}<tag k="building" v="yes"/><tag k="building:levels" v="4"/></way>
</osm>
"""


def _osm_box(x0, y0, x1, y1) -> str:
    nodes, refs = [], []
    for i, (x, y) in enumerate([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], start=1):
        lon, lat = _ll(x, y)
        nodes.append(f' <node id="{i}" version="1" lat="{lat:.7f}" lon="{lon:.7f}"/>')
        refs.append(f'<nd ref="{i}"/>')
    return OSM.format(nodes="\n".join(nodes), refs="".join([*refs, refs[0]]))


def test_osm_and_feature_buildings_merge_and_attribution(tmp_path):
    """An OSM building touching a GeoJSON building is one obstacle; OSM attribution is kept."""
    feats = [*BASE, _feature("building", _poly(10, 50, 20, 60), height=30.0)]
    extra = 'osm = "b.osm"\nattribution = "Survey by the city"'
    s = load_scenario(_write(tmp_path, feats, extra=extra, osm=_osm_box(0, 50, 10, 60)))
    assert s.height_source_counts() == {"height": 0, "levels": 1, "default": 0, "feature": 1}
    (merged,) = s.obstacles
    assert merged.ceiling == 30.0 and len(merged.sources) == 2
    assert s.attribution is not None
    assert s.attribution.startswith(OSM_ATTRIBUTION) and "Survey by the city" in s.attribution


def test_osm_buildings_are_clipped_to_the_area(tmp_path):
    """OSM footprints are cut at the features' bounding box plus area_margin."""
    extra = 'osm = "b.osm"\narea_margin = 10.0'
    s = load_scenario(_write(tmp_path, BASE, extra=extra, osm=_osm_box(-100, 5, 200, 30)))
    assert s.area.enu_bounds == pytest.approx((-10, -10, 110, 10), abs=1e-3)
    (b,) = s.buildings
    assert b.footprint.bounds == pytest.approx((-10, 5, 110, 10), abs=0.02)


def test_osm_far_from_features_warns(tmp_path):
    """OSM data that misses the area of interest gives a warning about lon/lat order."""
    s = load_scenario(_write(tmp_path, BASE, extra='osm = "b.osm"', osm=_osm_box(900, 0, 950, 50)))
    assert s.buildings == ()
    assert any("no building lies in the area" in w for w in s.warnings)


def test_warnings_for_margin_and_zone_overlap(tmp_path):
    """A target inside the safety margin and a zone partly inside a building are warned about."""
    feats = [
        *BASE,
        _feature("building", _poly(50, 50, 70, 70), height=20.0),
        _feature("target", _point(60, 48), id="close", alt=5.0),
        _feature("challenging", _poly(65, 30, 85, 60), id="z", ceiling=10.0, fathers=1),
    ]
    s = load_scenario(_write(tmp_path, feats))
    assert any("'close'" in w and "safety margin" in w for w in s.warnings)
    assert any("'z'" in w and "inside buildings" in w for w in s.warnings)


def test_target_above_roof_is_allowed(tmp_path):
    """A target above a building's roof is outside the obstacle; at roof level it is inside."""
    feats = [*BASE, _feature("building", _poly(50, 50, 70, 70), height=20.0)]
    ok = [*feats, _feature("target", _point(60, 60), id="roof", alt=25.0)]
    assert load_scenario(_write(tmp_path, ok)).target("roof").position[2] == 25.0
    bad = [*feats, _feature("target", _point(60, 60), id="roof", alt=19.0)]
    with pytest.raises(ScenarioError, match="'roof'"):
        load_scenario(_write(tmp_path, bad))


def test_target_in_no_fly_band_above_floor(tmp_path):
    """A no-fly prism from 30 m to 60 m blocks targets inside the band only."""
    nofly = _feature("no_fly", _poly(50, 50, 70, 70), floor=30.0, ceiling=60.0)
    below = [*BASE, nofly, _feature("target", _point(60, 60), id="low", alt=10.0)]
    assert load_scenario(_write(tmp_path, below)).target("low").zone is None
    inside = [*BASE, nofly, _feature("target", _point(60, 60), id="mid", alt=45.0)]
    with pytest.raises(ScenarioError, match="no-fly"):
        load_scenario(_write(tmp_path, inside))


def test_area_includes_all_features(tmp_path):
    """The area of interest covers every feature plus the margin."""
    feats = [*BASE, _feature("no_fly", _poly(-80, 60, -60, 90), ceiling=50.0)]
    s = load_scenario(_write(tmp_path, feats))
    area = box(*s.area.enu_bounds)
    assert area.buffer(-49.9).covers(box(-80, 0, 100, 90).buffer(-0.01))
    assert s.area.enu_bounds == pytest.approx((-130, -50, 150, 140), abs=1e-3)


def test_wgs84_crs_member_is_accepted(tmp_path):
    """An old-style GeoJSON crs member naming CRS84 is accepted."""
    folder = _write(tmp_path, BASE)
    data = json.loads((folder / "features.geojson").read_text())
    data["crs"] = {"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}
    (folder / "features.geojson").write_text(json.dumps(data))
    assert load_scenario(folder).target("t1").position[0] == pytest.approx(100.0, abs=1e-3)
