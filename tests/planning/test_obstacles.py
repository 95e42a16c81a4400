"""ObstacleField: inflation, zone rules and vectorised queries against brute-force references."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.affinity import rotate
from shapely.geometry import Polygon, box

from gcsplan.planning.obstacles import ObstacleField, inflate_footprint
from gcsplan.planning.summary import summarise

BOXES = [(40.0, -20.0, 60.0, 20.0, 30.0), (-50.0, 30.0, -10.0, 70.0, 12.0)]
ZONES = [((-40.0, -60.0, -20.0, -30.0, 25.0), 1), ((20.0, 40.0, 50.0, 70.0, 18.0), 2)]


def _scenario(make_scenario):
    # z0 holds t1; z1 has no target.
    return make_scenario([(-30.0, -45.0, 10.0), (90.0, 0.0, 20.0)], buildings=BOXES, zones=ZONES)


def _box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Euclidean distance from p to the axis-aligned box [lo, hi] (0 inside)."""
    return float(np.linalg.norm(np.maximum(0.0, np.maximum(lo - p, p - hi))))


def test_inflated_footprint_contains_round_buffer():
    """The mitred inflation contains the exact round buffer, also for sharp and concave shapes."""
    rng = np.random.default_rng(3)
    for _ in range(30):
        k = int(rng.integers(3, 9))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(5, 30, k)
        poly = Polygon(np.c_[rad * np.cos(ang), rad * np.sin(ang)])
        if not poly.is_valid:
            continue
        parts = inflate_footprint(poly, 3.0)
        union = parts[0] if len(parts) == 1 else parts[0].union(parts[1])
        assert poly.buffer(3.0, quad_segs=32).difference(union).area < 1e-6


@pytest.mark.parametrize("seed", range(5))
def test_inside_matches_box_reference(seed, scenario_factory):
    """inside() agrees with an analytic inflated-box test wherever the box corners do not matter."""
    field = ObstacleField.from_scenario(_scenario(scenario_factory))
    rng = np.random.default_rng(seed)
    pts = np.c_[rng.uniform(-80, 100, 4000), rng.uniform(-80, 100, 4000), rng.uniform(0, 40, 4000)]
    got = field.inside(pts)  # uav None: every zone blocks
    m = 3.0
    expected = np.zeros(len(pts), dtype=bool)
    for x0, y0, x1, y1, c in BOXES:
        expected |= (
            (pts[:, 0] > x0 - m) & (pts[:, 0] < x1 + m) & (pts[:, 1] > y0 - m)
            & (pts[:, 1] < y1 + m) & (pts[:, 2] < c + m)
        )
    for (x0, y0, x1, y1, c), _ in ZONES:
        expected |= (
            (pts[:, 0] > x0) & (pts[:, 0] < x1) & (pts[:, 1] > y0) & (pts[:, 1] < y1)
            & (pts[:, 2] < c)
        )
    assert np.array_equal(got, expected)


def test_zone_rules(scenario_factory):
    """A zone with targets blocks all but its son; a zone without targets blocks everyone."""
    field = ObstacleField.from_scenario(_scenario(scenario_factory))
    in_z0 = np.array([[-30.0, -45.0, 10.0]])
    in_z1 = np.array([[30.0, 50.0, 10.0]])
    assert field.inside(in_z0, uav=None).all()
    assert field.inside(in_z0, uav=2, sons={"z0": 1}).all()
    assert not field.inside(in_z0, uav=1, sons={"z0": 1}).any()
    assert field.inside(in_z1, uav=1, sons={"z0": 1, "z1": 1}).all()
    assert field.which(in_z0, uav=2, sons={"z0": 1}) == ["z0"]
    assert field.which(in_z0, uav=1, sons={"z0": 1}) == [None]


def test_points_above_ceiling_and_on_boundary_are_outside(scenario_factory):
    """Points above the raised ceiling, or exactly on the inflated boundary, are not inside."""
    field = ObstacleField.from_scenario(_scenario(scenario_factory))
    pts = np.array([[50.0, 0.0, 33.5], [37.0, 0.0, 10.0], [50.0, 0.0, 32.9], [50.0, 0.0, 0.0]])
    assert field.inside(pts).tolist() == [False, False, True, True]


@pytest.mark.parametrize("seed", range(8))
def test_segments_clear_matches_dense_sampling(seed, scenario_factory):
    """segments_clear() equals a 5 cm sampling of each segment tested with shapely points."""
    sc = _scenario(scenario_factory)
    field = ObstacleField.from_scenario(sc)
    rng = np.random.default_rng(100 + seed)
    a = np.c_[rng.uniform(-80, 100, 30), rng.uniform(-80, 100, 30), rng.uniform(0, 40, 30)]
    b = np.c_[rng.uniform(-80, 100, 30), rng.uniform(-80, 100, 30), rng.uniform(0, 40, 30)]
    got = field.segments_clear(a, b, uav=1, sons={"z0": 1})
    solids = [(box(*bx[:4]).buffer(3.0, join_style="mitre"), bx[4] + 3.0) for bx in BOXES]
    solids.append((box(*ZONES[1][0][:4]), ZONES[1][0][4]))  # z1: no targets, blocks uav 1
    for i in range(len(a)):
        n = int(np.linalg.norm(b[i] - a[i]) / 0.05) + 2
        s = a[i] + np.linspace(0, 1, n)[:, None] * (b[i] - a[i])
        hit = False
        margin_min = np.inf
        for poly, ceil in solids:
            low = s[s[:, 2] < ceil]
            if len(low) == 0:
                continue
            hit |= bool(shapely.contains_xy(poly, low[:, 0], low[:, 1]).any())
            near = shapely.distance(poly.exterior, shapely.points(low[:, :2]))
            margin_min = min(margin_min, float(near.min()))
        if margin_min < 0.1:
            continue  # grazing: sampling cannot decide
        assert got[i] == (not hit), i


def test_segment_over_a_low_building_is_clear_only_above_its_ceiling(scenario_factory):
    """A prism blocks a segment only where the segment is below the raised ceiling."""
    field = ObstacleField.from_scenario(_scenario(scenario_factory))
    a = np.array([[-30.0, 50.0, 16.0], [-30.0, 50.0, 14.0], [-70.0, 50.0, 30.0]])
    b = np.array([[-30.0, 90.0, 16.0], [-30.0, 90.0, 14.0], [-30.0, 50.0, 10.0]])
    assert field.segments_clear(a, b).tolist() == [True, False, False]
    assert field.blocking(a, b) == [None, "b1", "b1"]


def test_vertical_segments(scenario_factory):
    """A vertical climb is blocked inside a footprint below the ceiling, clear beside it."""
    field = ObstacleField.from_scenario(_scenario(scenario_factory))
    a = np.array([[50.0, 0.0, 0.0], [70.0, 0.0, 0.0], [50.0, 0.0, 34.0]])
    b = np.array([[50.0, 0.0, 20.0], [70.0, 0.0, 40.0], [50.0, 0.0, 40.0]])
    assert field.segments_clear(a, b).tolist() == [False, True, True]


@pytest.mark.parametrize("seed", range(4))
def test_clearance_equals_box_distance(seed, scenario_factory):
    """clearance() equals the analytic distance to inflated boxes outside and is <= 0 inside."""
    sc = scenario_factory([(90.0, 0.0, 20.0)], buildings=BOXES)
    field = ObstacleField.from_scenario(sc)
    rng = np.random.default_rng(seed)
    pts = np.c_[rng.uniform(-80, 100, 300), rng.uniform(-80, 100, 300), rng.uniform(0, 45, 300)]
    got = field.clearance(pts, max_distance=1000.0)
    for p, g in zip(pts, got, strict=True):
        d = min(
            _box_distance(p, np.array([x0 - 3, y0 - 3, -np.inf]), np.array([x1 + 3, y1 + 3, c + 3]))
            for x0, y0, x1, y1, c in BOXES
        )
        if d > 0:
            assert g == pytest.approx(d, abs=1e-6)
        else:
            assert g <= 0


def test_from_summary_equals_from_scenario(scenario_factory):
    """The field rebuilt from a ScenarioSummary answers every query like the original."""
    sc = _scenario(scenario_factory)
    f1 = ObstacleField.from_scenario(sc)
    f2 = ObstacleField.from_summary(summarise(sc))
    rng = np.random.default_rng(9)
    pts = np.c_[rng.uniform(-80, 100, 2000), rng.uniform(-80, 100, 2000), rng.uniform(0, 40, 2000)]
    for uav, sons in [(None, None), (1, {"z0": 1}), (2, {"z0": 1})]:
        assert np.array_equal(f1.inside(pts, uav, sons), f2.inside(pts, uav, sons))
        assert np.array_equal(
            f1.segments_clear(pts[:-1], pts[1:], uav, sons),
            f2.segments_clear(pts[:-1], pts[1:], uav, sons),
        )


@pytest.mark.parametrize("seed", range(4))
def test_inside_fast_path_equals_the_indexed_path(seed, scenario_factory, monkeypatch):
    """inside() gives the same answer by its dense candidate test as through the STRtree
    query, for every UAV and son assignment, near boundaries and on them."""
    import gcsplan.planning.obstacles as obstacles

    field = ObstacleField.from_scenario(_scenario(scenario_factory))
    rng = np.random.default_rng(seed)
    corners = np.vstack([shapely.get_coordinates(p.footprint) for p in field.prisms])
    pts = np.c_[rng.uniform(-80, 100, (3000, 2)), rng.uniform(0, 40, 3000)]
    pts[:500, :2] = corners[rng.integers(0, len(corners), 500)]  # on the boundaries
    pts[500:800, 2] = rng.choice([c.ceiling for c in field.prisms], 300)  # at the ceilings
    cases = [(None, None), (1, {"z0": 1}), (2, {"z0": 1}), (1, {"z0": 2})]
    dense = [field.inside(pts, uav, sons) for uav, sons in cases]
    monkeypatch.setattr(obstacles, "_DENSE_PAIRS", 0)
    for (uav, sons), got in zip(cases, dense, strict=True):
        pi, ki = field._point_hits(pts)
        ref = np.zeros(len(pts), dtype=bool)
        ref[pi[field.active(uav, sons)[ki]]] = True
        assert np.array_equal(got, ref)
        assert np.array_equal(field.inside(pts, uav, sons), ref)
    assert dense[0].any() and not dense[0].all()


def test_inflation_without_sharp_corners_skips_nothing_it_needs(monkeypatch):
    """Footprints with no corner under 60 degrees inflate exactly as with the round-buffer
    check forced on every footprint, and the check still runs where a corner is sharp."""
    import gcsplan.planning.obstacles as obstacles

    rng = np.random.default_rng(11)
    polys = []
    for _ in range(60):
        x, y = rng.uniform(-300, 300, 2)
        k = int(rng.integers(3, 10))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        g = Polygon(np.c_[x + 20 * np.cos(ang), y + 15 * np.sin(ang)])
        polys.append(g if g.is_valid else box(x, y, x + 12, y + 7))
        polys.append(rotate(box(x, y, x + rng.uniform(2, 40), y + 9), k * 17.0))
    flags = obstacles._has_sharp_vertex(np.array(polys, dtype=object))
    assert flags.any() and not flags.all()
    assert not obstacles._has_sharp_vertex(np.array([box(0, 0, 5, 2)], dtype=object))[0]
    quick = obstacles.inflate_footprints(polys, 3.0)
    monkeypatch.setattr(obstacles, "_has_sharp_vertex", lambda g: np.ones(len(g), dtype=bool))
    forced = obstacles.inflate_footprints(polys, 3.0)
    for q, f in zip(quick, forced, strict=True):
        assert len(q) == len(f)
        assert all(shapely.equals_exact(a, b, 0.0) for a, b in zip(q, f, strict=True))
