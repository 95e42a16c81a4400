"""OSM buildings from hand-written XML (and the same data as PBF): heights, parts, holes,
repairs, clipping and errors."""

from __future__ import annotations

from pathlib import Path

import osmium
import pytest
import shapely
from shapely.geometry import Polygon, box

from gcsplan.errors import ScenarioError
from gcsplan.geodesy import LocalFrame
from gcsplan.scenario.osm import LEVEL_HEIGHT, parse_length, parse_levels, read_osm_buildings

FRAME = LocalFrame(60.0, 25.0, 0.0)  # the frame of the ``osm`` fixture's metres

TOL = 0.02  # m: OSM stores 1e-7 degree, 1.1 cm north and 0.6 cm east at 60 N
AREA_TOL = 0.3  # m2 for a 10 m x 10 m square: 40 m of edge, each shifted by up to 1e-7 degree


def _read(tmp_path: Path, b, **kw):
    return read_osm_buildings(b.write(tmp_path / "b.osm"), FRAME, **kw)


def _by_source(result):
    out: dict[str, list] = {}
    for bl in result.buildings:
        out.setdefault(bl.source, []).append(bl)
    return out


@pytest.mark.parametrize(
    ("text", "metres"),
    [
        ("12", 12.0),
        ("12.5", 12.5),
        ("12,5", 12.5),
        ("12 m", 12.0),
        ("12m", 12.0),
        ("40 ft", 40 * 0.3048),
        ("40'", 40 * 0.3048),
        ("12'6\"", 12 * 0.3048 + 6 * 0.0254),
        ("10;14", 14.0),
        ("tall", None),
        ("", None),
        ("-3", None),
        ("12 storeys", None),
    ],
)
def test_parse_length(text, metres):
    """Height strings in metres and feet are read; unreadable ones give None."""
    got = parse_length(text)
    if metres is None:
        assert got is None
    else:
        assert got == pytest.approx(metres, abs=1e-6)


@pytest.mark.parametrize(("text", "levels"), [("3", 3.0), ("3.5", 3.5), ("2;4", 4.0),
                                              ("many", None), ("-1", None)])  # fmt: skip
def test_parse_levels(text, levels):
    """Level counts are read as numbers, the largest of a list; bad ones give None."""
    assert parse_levels(text) == levels


def test_height_sources(tmp_path, osm):
    """height (m and ft), levels (+ roof levels), default, min_height and min_level."""
    b = osm
    b.way(1, osm.rect(0, 0, 10, 10), building="yes", height="12")
    b.way(2, osm.rect(20, 0, 30, 10), building="yes", height="40 ft")
    b.way(3, osm.rect(40, 0, 50, 10), building="yes", building__levels="4", roof__levels="1")
    b.way(4, osm.rect(60, 0, 70, 10), building="yes", building__levels="4")
    b.way(5, osm.rect(80, 0, 90, 10), building="house")
    b.way(6, osm.rect(0, 20, 10, 30), building="yes", height="20", min_height="5")
    b.way(
        7, osm.rect(20, 20, 30, 30), building="yes", building__levels="6", building__min_level="2"
    )
    b.way(8, osm.rect(40, 20, 50, 30), building="yes", height="bogus", building__levels="2")
    got = {k: v[0] for k, v in _by_source(_read(tmp_path, b, default_height=17.0)).items()}
    expect = {
        "osm:way/1": (0.0, 12.0, "height"),
        "osm:way/2": (0.0, 12.192, "height"),
        "osm:way/3": (0.0, 5 * LEVEL_HEIGHT, "levels"),
        "osm:way/4": (0.0, 4 * LEVEL_HEIGHT, "levels"),
        "osm:way/5": (0.0, 17.0, "default"),
        "osm:way/6": (5.0, 20.0, "height"),
        "osm:way/7": (2 * LEVEL_HEIGHT, 6 * LEVEL_HEIGHT, "levels"),
        "osm:way/8": (0.0, 2 * LEVEL_HEIGHT, "levels"),
    }
    assert set(got) == set(expect)
    for source, (base, top, kind) in expect.items():
        assert got[source].base == pytest.approx(base)
        assert got[source].height == pytest.approx(top, abs=1e-6)
        assert got[source].height_source == kind
        assert got[source].footprint.area == pytest.approx(100.0, abs=AREA_TOL)


def test_unusable_tag_is_reported(tmp_path, osm):
    """An unreadable height tag falls through to the next rule and is named in a warning."""
    b = osm
    b.way(8, osm.rect(0, 0, 10, 10), building="yes", height="bogus")
    result = _read(tmp_path, b, default_height=9.0)
    assert result.buildings[0].height_source == "default"
    assert any("way/8" in w and "bogus" in w for w in result.warnings)


def test_parts_replace_outline(tmp_path, osm):
    """Two parts covering an outline replace it; each keeps its own height."""
    b = osm
    b.way(1, osm.rect(0, 0, 20, 10), building="yes", height="30")
    b.way(2, osm.rect(0, 0, 10, 10), building__part="yes", height="10")
    b.way(3, osm.rect(10, 0, 20, 10), building__part="yes", height="25", min_height="4")
    got = _by_source(_read(tmp_path, b))
    assert set(got) == {"osm:way/2", "osm:way/3"}
    assert got["osm:way/2"][0].height == 10.0
    assert (got["osm:way/3"][0].base, got["osm:way/3"][0].height) == (4.0, 25.0)


def test_uncovered_rest_of_outline_is_kept(tmp_path, osm):
    """A part covering half an outline replaces that half; the other half keeps the outline."""
    b = osm
    b.way(1, osm.rect(0, 0, 20, 10), building="yes", height="30")
    b.way(2, osm.rect(0, 0, 10, 10), building__part="yes", height="10")
    got = _by_source(_read(tmp_path, b))
    assert got["osm:way/2"][0].height == 10.0
    rest = got["osm:way/1"]
    assert len(rest) == 1 and rest[0].height == 30.0
    expected = Polygon(osm.rect(10, 0, 20, 10))
    assert rest[0].footprint.symmetric_difference(expected).area < 0.5


def test_multipolygon_with_hole(tmp_path, osm):
    """A multipolygon relation with an inner ring gives a footprint with that hole."""
    b = osm
    outer = b.way(11, osm.rect(0, 0, 40, 40))
    inner = b.way(12, osm.rect(15, 15, 25, 25))
    b.relation(100, [(outer, "outer"), (inner, "inner")], type="multipolygon",
               building="yes", building__levels="5")  # fmt: skip
    result = _read(tmp_path, b)
    assert len(result.buildings) == 1
    bl = result.buildings[0]
    assert bl.source == "osm:relation/100"
    assert bl.height == 5 * LEVEL_HEIGHT
    assert len(bl.footprint.interiors) == 1
    assert bl.footprint.area == pytest.approx(40 * 40 - 10 * 10, abs=0.5)
    assert not bl.footprint.contains(shapely.Point(20, 20))
    assert bl.footprint.contains(shapely.Point(5, 5))


def test_self_intersecting_way_is_repaired(tmp_path, osm):
    """A bow-tie footprint is repaired into valid polygons of the same area, with a warning."""
    b = osm
    b.way(7, [(0, 0), (20, 20), (20, 0), (0, 20), (0, 0)], building="yes")
    result = _read(tmp_path, b)
    assert any("repaired" in w and "way/7" in w for w in result.warnings)
    assert all(bl.footprint.is_valid for bl in result.buildings)
    # two triangles meeting at (10, 10), each 20 * 10 / 2
    assert sum(bl.footprint.area for bl in result.buildings) == pytest.approx(200.0, abs=0.5)


def test_clipping_to_area(tmp_path, osm):
    """Footprints are cut at the area of interest; those wholly outside are dropped."""
    b = osm
    b.way(1, osm.rect(-10, 0, 10, 10), building="yes")
    b.way(2, osm.rect(100, 100, 110, 110), building="yes")
    result = _read(tmp_path, b, area=box(0, -50, 50, 50))
    assert [bl.source for bl in result.buildings] == ["osm:way/1"]
    assert result.buildings[0].footprint.area == pytest.approx(100.0, abs=AREA_TOL)
    assert result.buildings[0].footprint.bounds[0] == pytest.approx(0.0, abs=TOL)


def test_skipped_and_ignored_objects(tmp_path, osm):
    """Unclosed ways are skipped with a warning; building=no and underground ones are ignored."""
    b = osm
    b.way(1, osm.rect(0, 0, 10, 10), closed=False, building="yes")
    b.way(2, osm.rect(20, 0, 30, 10), building="no")
    b.way(3, osm.rect(40, 0, 50, 10), building="yes", location="underground")
    b.way(4, osm.rect(60, 0, 70, 10), building="yes")
    b.way(5, osm.rect(80, 0, 90, 10), highway="pedestrian", area="yes")
    result = _read(tmp_path, b)
    assert [bl.source for bl in result.buildings] == ["osm:way/4"]
    assert any("way/1" in w and "could not be fully assembled" in w for w in result.warnings)


def test_footprint_position_matches_frame(tmp_path, osm):
    """A footprint comes back in ENU metres where the node coordinates put it."""
    b = osm
    b.way(1, osm.rect(100, -50, 130, -20), building="yes")
    fp = _read(tmp_path, b).buildings[0].footprint
    assert fp.symmetric_difference(Polygon(osm.rect(100, -50, 130, -20))).area < 30 * 4 * TOL


def test_pbf_gives_the_same_buildings(tmp_path, osm):
    """The same data written as PBF by pyosmium reads to the same buildings as the XML."""
    b = osm
    b.way(1, osm.rect(0, 0, 20, 10), building="yes", height="30")
    b.way(2, osm.rect(0, 0, 10, 10), building__part="yes", height="10")
    outer = b.way(11, osm.rect(40, 0, 80, 40))
    inner = b.way(12, osm.rect(55, 15, 65, 25))
    b.relation(100, [(outer, "outer"), (inner, "inner")], type="multipolygon", building="yes")
    b.way(7, [(0, 50), (20, 70), (20, 50), (0, 70), (0, 50)], building="yes", height="40 ft")
    xml = b.write(tmp_path / "b.osm")
    pbf = tmp_path / "b.osm.pbf"
    with osmium.SimpleWriter(str(pbf)) as writer:
        for obj in osmium.FileProcessor(str(xml)):
            if obj.is_node():
                writer.add_node(obj)
            elif obj.is_way():
                writer.add_way(obj)
            elif obj.is_relation():
                writer.add_relation(obj)
    a = read_osm_buildings(xml, FRAME)
    p = read_osm_buildings(pbf, FRAME)
    assert len(a.buildings) == len(p.buildings) == 5
    key = lambda bl: (bl.source, round(bl.footprint.centroid.x, 1))  # noqa: E731
    for x, y in zip(sorted(a.buildings, key=key), sorted(p.buildings, key=key), strict=True):
        assert (x.source, x.base, x.height, x.height_source) == (
            y.source, y.base, y.height, y.height_source)  # fmt: skip
        # PBF stores coordinates at 1e-7 degree (about 1 cm)
        assert x.footprint.symmetric_difference(y.footprint).area < 1.0


def test_malformed_xml_names_the_file(tmp_path):
    """Truncated XML is a ScenarioError naming the file."""
    path = tmp_path / "broken.osm"
    path.write_text('<osm version="0.6"><node id="1" lat="60" lon="25"/><way id="2">')
    with pytest.raises(ScenarioError, match=r"broken\.osm.*cannot read OSM"):
        read_osm_buildings(path, FRAME)


def test_missing_file(tmp_path):
    """A missing OSM file is a ScenarioError naming it."""
    with pytest.raises(ScenarioError, match=r"nothere\.osm.*not found"):
        read_osm_buildings(tmp_path / "nothere.osm", FRAME)
