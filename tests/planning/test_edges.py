"""Edge costs: brute-force shortest paths, symmetry, triangle inequality, free polylines."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, box

from gcsplan.planning.edges import EdgeTable
from gcsplan.planning.obstacles import ObstacleField


def _table(sc):
    field = ObstacleField.from_scenario(sc)
    pts = np.array([sc.depot.position] + [t.position for t in sc.targets])
    zones = [None] + [t.zone for t in sc.targets]
    return field, EdgeTable(field, pts, zones)


def _brute_force_2d(p, q, polys, max_corners=3):
    """Shortest p -> q path through at most ``max_corners`` polygon corners, by enumeration."""
    corners = [c for poly in polys for c in list(poly.exterior.coords)[:-1]]

    def free(a, b):
        line = LineString([a, b])
        return not any(shapely.relate_pattern(line, poly, "T********") for poly in polys)

    best = np.inf
    for k in range(max_corners + 1):
        for seq in itertools.permutations(corners, k):
            pts = [p, *seq, q]
            length = sum(np.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(pts))
            if length < best and all(free(a, b) for a, b in itertools.pairwise(pts)):
                best = length
    return best


@pytest.mark.parametrize("seed", range(6))
def test_lengths_equal_brute_force_on_small_scenes(seed, scenario_factory):
    """Every pair's length equals an exhaustive search over corner sequences (flat scenes)."""
    rng = np.random.default_rng(seed)
    buildings = []
    for _ in range(2):
        x, y = rng.uniform(-40, 40, 2)
        w, h = rng.uniform(10, 30, 2)
        buildings.append((x - w / 2, y - h / 2, x + w / 2, y + h / 2, 50.0))
    pts = []
    while len(pts) < 4:
        x, y = rng.uniform(-70, 70, 2)
        if all(not box(*b[:4]).buffer(4.0).contains(shapely.Point(x, y)) for b in buildings):
            pts.append((x, y, 20.0))
    sc = scenario_factory(pts, buildings=buildings, depot=(pts[0][0], pts[0][1], 20.0))
    field, table = _table(sc)
    polys = [p.footprint for p in field.prisms]
    allp = table.points
    for i, j in itertools.combinations(range(len(allp)), 2):
        ref = _brute_force_2d(tuple(allp[i, :2]), tuple(allp[j, :2]), polys)
        assert table.lengths[i, j] == pytest.approx(ref, rel=1e-9, abs=1e-7)


@pytest.mark.parametrize("seed", range(12))
def test_random_city_paths_are_free_symmetric_and_metric(seed, city_factory):
    """Polylines avoid every blocking prism, match their lengths, and lengths form a metric."""
    sc = city_factory(seed, n_targets=10, altitude=(12.0, 45.0) if seed % 2 else 20.0)
    field, table = _table(sc)
    n = len(table)
    d = table.lengths
    assert np.all(np.isfinite(d))
    assert np.array_equal(d, d.T)
    zone_of = [None] + [t.zone for t in sc.targets]
    outside = [k for k in range(n) if zone_of[k] is None]
    # triangle inequality through points outside zones
    for k in outside:
        assert np.all(d <= d[:, k, None] + d[None, k, :] + 1e-7)
    solids = [
        (ob.footprint.buffer(sc.planning.safety_margin - 1e-4), ob.ceiling + 3.0)
        for ob in sc.obstacles
    ]
    for i, j in itertools.combinations(range(n), 2):
        poly = table.path(i, j)
        assert np.allclose(poly[0], table.points[i]) and np.allclose(poly[-1], table.points[j])
        legs = np.linalg.norm(np.diff(poly, axis=0), axis=1)
        assert np.all(legs > 1e-9)
        assert legs.sum() == pytest.approx(d[i, j], rel=1e-9, abs=1e-9)
        assert np.allclose(table.path(j, i), poly[::-1])
        # the zones of the endpoints are open to this pair, every other zone blocks
        sons = {z: 1 for z in (zone_of[i], zone_of[j]) if z is not None}
        assert field.polyline_clear(poly, uav=1, sons=sons)
        # independent check: sample the polyline against the round buffers with shapely
        for a, b in itertools.pairwise(poly):
            s = a + np.linspace(0, 1, 50)[:, None] * (b - a)
            for footprint, ceiling in solids:
                low = s[s[:, 2] < ceiling - 1e-6]
                assert not shapely.contains_xy(footprint, low[:, 0], low[:, 1]).any()


def test_rooftop_target_is_reached_by_climbing_first(scenario_factory):
    """A target above a roof is reached by a vertical leg at the low end, then level flight."""
    sc = scenario_factory(
        [(50.0, 0.0, 35.0)], buildings=[(40.0, -10.0, 60.0, 10.0, 30.0)], depot=(0.0, 0.0, 10.0)
    )
    _, table = _table(sc)
    poly = table.path(0, 1)
    assert np.allclose(poly[0], [0, 0, 10]) and np.allclose(poly[1], [0, 0, 35])
    assert table.lengths[0, 1] == pytest.approx(25.0 + 50.0)


def test_low_building_is_overflown_by_the_straight_segment(scenario_factory):
    """A building below the segment (ceiling + margin under it) does not bend the path."""
    sc = scenario_factory([(100.0, 0.0, 20.0)], buildings=[(40.0, -10.0, 60.0, 10.0, 16.9)])
    _, table = _table(sc)
    assert table.lengths[0, 1] == pytest.approx(100.0)
    sc2 = scenario_factory([(100.0, 0.0, 20.0)], buildings=[(40.0, -10.0, 60.0, 10.0, 17.1)])
    _, table2 = _table(sc2)
    assert table2.lengths[0, 1] > 100.0


def test_zone_is_an_obstacle_unless_an_endpoint_is_inside(scenario_factory):
    """Pairs outside a zone go around it; a pair with an endpoint inside flies straight in."""
    sc = scenario_factory(
        [(100.0, 0.0, 15.0), (50.0, 0.0, 15.0)],
        zones=[((40.0, -10.0, 60.0, 10.0, 30.0), 1)],
        depot=(0.0, 0.0, 15.0),
    )
    _, table = _table(sc)
    assert sc.targets[1].zone == "z0"
    assert table.lengths[0, 2] == pytest.approx(50.0)
    assert table.lengths[2, 1] == pytest.approx(50.0)
    assert table.lengths[0, 1] > 100.0 + 1.0


def test_add_points_reuses_the_graph_and_matches_a_fresh_table(city_factory):
    """Points added later get the same lengths as in a table built with them from the start."""
    sc = city_factory(5, n_targets=8)
    field, table = _table(sc)
    extra = np.array([[120.0, -100.0, 25.0], [-110.0, 90.0, 20.0]])
    ok = ~field.inside(extra)
    extra = extra[ok]
    idx = table.add_points(extra)
    zones = [None] + [t.zone for t in sc.targets] + [None] * len(idx)
    fresh = EdgeTable(field, table.points, zones)
    for k in idx:
        assert np.allclose(table.lengths[k, : idx[0]], fresh.lengths[k, : idx[0]], atol=1e-7)


@pytest.mark.parametrize("seed", range(8))
def test_paths_never_pass_through_a_point_marked_not_via(seed, city_factory):
    """A point added with via=False is no corner of any path between two other points, and
    no length is shorter than with every point a via point (which these scenes use)."""
    sc = city_factory(seed, n_targets=10, altitude=(12.0, 45.0) if seed % 2 else 20.0)
    field = ObstacleField.from_scenario(sc)
    pts = np.array([sc.depot.position] + [t.position for t in sc.targets])
    zones = [None] + [t.zone for t in sc.targets]
    free = [k for k in range(len(pts)) if zones[k] is None]
    plain = EdgeTable(field, pts, zones)
    n = len(pts)
    # the points other paths pass through (if any), and two more at random
    passed = {
        k for i, j in itertools.combinations(range(n), 2) for k in free[1:]
        if k not in (i, j)
        and np.linalg.norm(plain.path(i, j)[1:-1] - pts[k], axis=1).min(initial=np.inf) < 1e-6
    }
    rng = np.random.default_rng(seed)
    blocked = sorted(passed | {int(k) for k in rng.choice(free[1:], size=2, replace=False)})
    via = [k not in blocked for k in range(n)]
    table = EdgeTable(field, pts, zones, via)
    for i, j in itertools.combinations(range(n), 2):
        for k in blocked:
            if k in (i, j):
                continue
            inner = table.path(i, j)[1:-1]
            assert np.linalg.norm(inner - pts[k], axis=1).min(initial=np.inf) > 1e-6
        assert table.lengths[i, j] >= plain.lengths[i, j] - 1e-9
    with pytest.raises(ValueError, match="via"):
        EdgeTable(field, pts, zones, via[:-1])


@pytest.mark.parametrize("seed", range(6))
def test_batched_paths_equal_one_at_a_time_paths(seed, city_factory):
    """paths() of random pairs (both orientations, repeats, i == j) equals path() of each
    pair on an identical table that builds its polylines one by one."""
    sc = city_factory(seed, n_targets=10, altitude=(12.0, 45.0) if seed % 2 else 20.0)
    _, batched = _table(sc)
    _, single = _table(sc)
    rng = np.random.default_rng(seed)
    n = len(batched)
    for _ in range(4):
        keys = [(int(a), int(b)) for a, b in rng.integers(0, n, (int(rng.integers(1, 15)), 2))]
        keys.append(keys[0])
        pts, sizes = batched.paths(keys)
        want = [single.path(a, b) for a, b in keys]
        assert sizes == [w.shape[0] for w in want]
        assert np.array_equal(pts, np.concatenate(want))
    # every pair, asked after the batches, still equals the one-by-one build
    for i, j in itertools.permutations(range(n), 2):
        assert np.array_equal(batched.path(i, j), single.path(i, j))


@pytest.mark.parametrize("seed", range(3))
def test_polylines_equal_one_at_a_time_paths(seed, city_factory):
    """polylines() of random pairs, in order and orientation, equals path() of each pair on
    an identical table that builds its polylines one by one."""
    sc = city_factory(seed + 10, n_targets=8, altitude=(12.0, 45.0) if seed % 2 else 20.0)
    _, batched = _table(sc)
    _, single = _table(sc)
    rng = np.random.default_rng(seed)
    n = len(batched)
    for _ in range(3):
        keys = [(int(a), int(b)) for a, b in rng.integers(0, n, (int(rng.integers(1, 12)), 2))]
        got = batched.polylines(keys)
        assert len(got) == len(keys)
        for (a, b), poly in zip(keys, got, strict=True):
            assert np.array_equal(poly, single.path(a, b))
