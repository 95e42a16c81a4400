"""Edge-table fast paths: many blockers, added points, shared visibility, against references."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely

from gcsplan.planning.edges import EdgeTable
from gcsplan.planning.obstacles import TOL, ObstacleField
from gcsplan.planning.visibility import Visibility


def _grid_city(scenario_factory, seed: int, n_buildings: int = 70):
    """A flat scene: ``n_buildings`` tall small blocks on a jittered grid, six targets."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n_buildings)))
    blocks = []
    for k in range(n_buildings):
        cx = (k % side) * 24.0 + rng.uniform(-3, 3)
        cy = (k // side) * 24.0 + rng.uniform(-3, 3)
        w, h = rng.uniform(4, 9, 2)
        blocks.append((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2, 40.0))
    inflated = shapely.union_all([shapely.box(*b[:4]).buffer(4.0) for b in blocks])
    pts: list[tuple[float, float, float]] = []
    while len(pts) < 7:
        x, y = rng.uniform(-20, side * 24.0, 2)
        if not inflated.contains(shapely.Point(x, y)):
            pts.append((float(x), float(y), 20.0))
    return scenario_factory(pts[1:], buildings=blocks, depot=pts[0], uavs=2)


def _visibility_reference(field: ObstacleField, pts: np.ndarray) -> np.ndarray:
    """All-pairs 2D shortest paths over every footprint corner and the points: an edge is
    free when it meets no footprint shrunk by TOL; then Floyd-Warshall in numpy."""
    corners = np.vstack([shapely.get_coordinates(p.footprint)[:-1] for p in field.prisms])
    nodes = np.vstack([pts[:, :2], corners])
    n = nodes.shape[0]
    iu, ju = np.triu_indices(n, k=1)
    lines = shapely.linestrings(np.stack([nodes[iu], nodes[ju]], axis=1))
    shrunk = shapely.buffer(np.array([p.footprint for p in field.prisms]), -TOL, join_style="mitre")
    hit_line, _ = shapely.STRtree(shrunk).query(lines, predicate="intersects")
    free = np.ones(iu.shape[0], dtype=bool)
    free[hit_line] = False
    d = np.full((n, n), np.inf)
    np.fill_diagonal(d, 0.0)
    length = np.hypot(*(nodes[ju] - nodes[iu]).T)
    d[iu[free], ju[free]] = length[free]
    d[ju[free], iu[free]] = length[free]
    for k in range(n):
        d = np.minimum(d, d[:, k, None] + d[None, k, :])
    return d[: pts.shape[0], : pts.shape[0]]


@pytest.mark.parametrize("seed", range(2))
def test_lengths_with_more_than_64_blockers_equal_a_plain_visibility_graph(seed,
                                                                         scenario_factory):
    """With more blockers than one 64-bit word holds, lengths equal a dense reference graph."""
    sc = _grid_city(scenario_factory, seed)
    field = ObstacleField.from_scenario(sc)
    assert len(field) > 64
    pts = np.array([sc.depot.position] + [t.position for t in sc.targets])
    table = EdgeTable(field, pts, [None] * len(pts))
    ref = _visibility_reference(field, pts)
    assert np.allclose(table.lengths, ref, rtol=1e-9, atol=1e-7)
    straight = np.linalg.norm(pts[:, None, :2] - pts[None, :, :2], axis=2)
    assert np.any(table.lengths > straight + 1.0)  # the blocks do bend paths
    for i, j in itertools.combinations(range(len(pts)), 2):
        assert field.polyline_clear(table.path(i, j))


@pytest.mark.parametrize("seed", range(6))
def test_a_few_added_points_close_the_metric_like_a_fresh_table(seed, city_factory):
    """One or two father points added with partners get the lengths a table built with every
    point gives them, and obey the triangle inequality through every via point."""
    sc = city_factory(seed, n_targets=9, altitude=(12.0, 45.0) if seed % 2 else 20.0)
    field = ObstacleField.from_scenario(sc)
    pts = np.array([sc.depot.position] + [t.position for t in sc.targets])
    zones = [None] + [t.zone for t in sc.targets]
    table = EdgeTable(field, pts, zones)
    rng = np.random.default_rng(seed)
    extra = np.c_[rng.uniform(-150, 150, (40, 2)), rng.uniform(15, 30, 40)]
    extra = extra[~field.inside(extra)][: 1 + seed % 2]
    partners = [0, *map(int, rng.choice(np.arange(1, len(pts)), 2, replace=False))]
    idx = table.add_points(extra, partners=partners, via=[False] * len(extra))
    fresh = EdgeTable(field, table.points, zones + [None] * len(extra),
                      via=[True] * len(pts) + [False] * len(extra))
    d = table.lengths
    for k in idx.tolist():
        assert np.allclose(d[k, partners], fresh.lengths[k, partners], rtol=1e-9, atol=1e-9)
        assert np.array_equal(d[k], d[:, k])
        for m in partners:
            if np.isfinite(d[k, m]):  # the partner's own zone is open to this pair
                sons = {zones[m]: 1} if zones[m] is not None else {}
                assert field.polyline_clear(table.path(k, m), uav=1, sons=sons)
    via = [v for v in range(len(pts)) if zones[v] is None]
    for k in idx.tolist():
        for v in via:
            ok = np.isfinite(d[k, v])
            assert np.all(~ok | (d[k] <= d[k, v] + d[v] + 1e-7))


def test_visibility_is_built_once_per_field(city_factory):
    """Two tables on one field share its visibility structure; another field gets its own."""
    sc = city_factory(1, n_targets=5)
    field = ObstacleField.from_scenario(sc)
    pts = np.array([sc.depot.position] + [t.position for t in sc.targets])
    zones = [None] + [t.zone for t in sc.targets]
    a, b = EdgeTable(field, pts, zones), EdgeTable(field, pts[:4], zones[:4])
    assert a.vis is b.vis
    other = EdgeTable(ObstacleField.from_scenario(sc), pts, zones)
    assert other.vis is not a.vis
    assert np.array_equal(other.lengths, a.lengths)
    zids = tuple(dict.fromkeys(z for z in field.zone_ids if z is not None))
    assert Visibility.of(field, zids) is a.vis
