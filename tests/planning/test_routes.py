"""Routes: the segment crossing test against exact arithmetic, and caches that follow changes."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

from gcsplan.planning.pipeline import stage_assignment, stage_edges
from gcsplan.planning.routes import (
    Routes,
    SegmentSet,
    crossing_mask,
    crossing_pairs,
)

SEEDS = range(12)


def _random_segments(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Segments on a coarse grid (shared ends, collinear overlaps) mixed with generic ones."""
    grid = rng.integers(0, 6, size=(n, 2, 3)).astype(float) * 10.0
    free = rng.uniform(0.0, 50.0, size=(n, 2, 3))
    pick = rng.random(n) < 0.5
    seg = np.where(pick[:, None, None], grid, free)
    return seg[:, 0], seg[:, 1]


def _reference(a0, a1, b0, b1, vertical) -> tuple[set[tuple[int, int]], set[tuple[int, int]]]:
    """(sure hits, ambiguous pairs) by exact rational arithmetic: a proper plan crossing more
    than 1 mm from every end, where the altitudes differ by less than ``vertical``."""
    hits, unsure = set(), set()
    for k, m in itertools.product(range(len(a0)), range(len(b0))):
        p, q = [Fraction(float(c)) for c in a0[k]], [Fraction(float(c)) for c in a1[k]]
        r, s = [Fraction(float(c)) for c in b0[m]], [Fraction(float(c)) for c in b1[m]]
        d1 = (q[0] - p[0], q[1] - p[1])
        d2 = (s[0] - r[0], s[1] - r[1])
        den = d1[0] * d2[1] - d1[1] * d2[0]
        la, lb = math.hypot(*map(float, d1)), math.hypot(*map(float, d2))
        if la == 0 or lb == 0 or abs(float(den)) <= 1e-6 * la * lb:
            if den != 0:
                unsure.add((k, m))
            continue  # parallel (or a point): never a proper crossing
        w = (r[0] - p[0], r[1] - p[1])
        t = (w[0] * d2[1] - w[1] * d2[0]) / den
        u = (w[0] * d1[1] - w[1] * d1[0]) / den
        za = p[2] + t * (q[2] - p[2])
        zb = r[2] + u * (s[2] - r[2])
        margins = [float(t) * la - 1e-3, (1 - float(t)) * la - 1e-3,
                   float(u) * lb - 1e-3, (1 - float(u)) * lb - 1e-3,
                   vertical - abs(float(za - zb))]
        if min(abs(x) for x in margins) < 1e-6:
            unsure.add((k, m))
        elif min(margins) > 0:
            hits.add((k, m))
    return hits, unsure


@pytest.mark.parametrize("seed", SEEDS)
def test_crossing_pairs_match_exact_reference(seed):
    """Every pair the exact reference is sure of is classified the same way."""
    rng = np.random.default_rng(seed)
    a0, a1 = _random_segments(rng, 25)
    b0, b1 = _random_segments(rng, 30)
    vertical = float(rng.uniform(2.0, 20.0))
    hits, unsure = _reference(a0, a1, b0, b1, vertical)
    ki, mi = crossing_pairs(a0, a1, b0, b1, vertical)
    got = set(zip(ki.tolist(), mi.tolist(), strict=True))
    assert hits, "the instance should have crossings"
    assert got - unsure == hits - unsure


@pytest.mark.parametrize("seed", SEEDS)
def test_dense_mask_equals_prefiltered_pairs(seed):
    """crossing_mask (no box prefilter) finds exactly the pairs of crossing_pairs."""
    rng = np.random.default_rng(100 + seed)
    a0, a1 = _random_segments(rng, 20)
    b0, b1 = _random_segments(rng, 15)
    mask = crossing_mask(a0, a1, b0, b1, 5.0)
    ki, mi = crossing_pairs(a0, a1, b0, b1, 5.0)
    dense = np.zeros_like(mask)
    dense[ki, mi] = True
    assert np.array_equal(mask, dense)


def test_crossing_pairs_symmetric():
    """Swapping the two sets swaps the pairs (a crossing does not depend on the order)."""
    rng = np.random.default_rng(7)
    a0, a1 = _random_segments(rng, 40)
    ki, mi = crossing_pairs(a0, a1, a0, a1, 4.0)
    assert ki.size > 0
    assert set(zip(ki.tolist(), mi.tolist(), strict=True)) == set(
        zip(mi.tolist(), ki.tolist(), strict=True))


def test_segment_set_columns_and_concat():
    """SegmentSet columns hold the documented quantities; concat equals one set of all."""
    rng = np.random.default_rng(3)
    a0, a1 = _random_segments(rng, 12)
    s = SegmentSet.of(a0, a1)
    assert np.allclose(s.p0, a0)
    assert np.allclose(s.d, a1[:, :2] - a0[:, :2])
    assert np.allclose(s.dz, a1[:, 2] - a0[:, 2])
    assert np.allclose(s.length, np.linalg.norm(a1[:, :2] - a0[:, :2], axis=1))
    assert np.all(s.lo <= s.hi)
    parts = [SegmentSet.of(a0[i:j], a1[i:j]) for i, j in ((0, 5), (5, 5), (5, 12))]
    assert np.array_equal(SegmentSet.concat(parts).rows, s.rows)
    assert len(SegmentSet.of_polyline(a0[:1])) == 0


def _assigned(city_factory, seed: int) -> Routes:
    sc = city_factory(seed)
    _, table, info, zones = stage_edges(sc)
    return stage_assignment(sc, table, info, zones)


def _brute_leg_count(routes: Routes, h: int, legs) -> int:
    """Leg segments crossing some other route, from explicit polylines (no caches)."""
    n = 0
    for a, b in legs:
        p = routes.table.path(a, b)
        for k in range(p.shape[0] - 1):
            for g in range(routes.m):
                if g == h:
                    continue
                q = routes.path_of(routes.routes[g])
                if crossing_pairs(p[k : k + 1], p[k + 1 : k + 2], q[:-1], q[1:],
                                  routes.vertical)[0].size:
                    n += 1
                    break
    return n


@pytest.mark.parametrize("seed", range(6))
def test_caches_follow_route_changes(seed, city_factory):
    """After random route edits, cached segments and crossing counts equal fresh ones."""
    routes = _assigned(city_factory, seed)
    rng = np.random.default_rng(seed)
    free = [p for r in routes.routes for p in r[1:-1] if routes.info[p].zone is None]
    for _ in range(4):
        h = int(rng.integers(routes.m))
        inner = [p for p in routes.routes[h][1:-1] if p in free]
        if len(inner) >= 2:
            i, j = sorted(rng.choice(len(inner), 2, replace=False).tolist())
            # swap two free targets of this route (son blocks and fathers stay put)
            route = list(routes.routes[h])
            a, b = route.index(inner[i]), route.index(inner[j])
            route[a], route[b] = route[b], route[a]
            routes.set_route(h, route)
        fresh = Routes(routes.table, routes.info, routes.m, routes.vertical,
                       routes=[list(r) for r in routes.routes])
        every, owner = routes.segment_set()
        ref = SegmentSet.concat([SegmentSet.of_polyline(fresh.path_of(r)) for r in fresh.routes])
        assert np.array_equal(every.rows, ref.rows)
        assert np.array_equal(owner, np.repeat(np.arange(routes.m),
                                               [len(fresh.path_of(r)) - 1 for r in fresh.routes]))
        targets = [p for p in range(1, len(routes.info)) if routes.info[p].kind == "target"]
        cands = []
        for _ in range(8):
            g = int(rng.integers(routes.m))
            r = routes.routes[g]
            k = int(rng.integers(2, len(r))) if len(r) > 2 else 1
            p = int(rng.choice(targets))
            cands.append((g, [(r[k - 1], p), (p, r[k])]))
        got = routes.crossing_counts(cands)
        assert np.array_equal(got, fresh.crossing_counts(cands))
        for (g, legs), n in zip(cands, got.tolist(), strict=True):
            if 0 not in (legs[0][0], legs[-1][1]):  # no depot interleaving to add
                assert n == _brute_leg_count(routes, g, legs)


def test_leg_segments_match_paths_and_table_growth(city_factory):
    """Leg segment sets equal the segments of the table's paths, also after points are added."""
    routes = _assigned(city_factory, 1)
    n = len(routes.table)
    keys = [(a, b) for a in range(0, n, 3) for b in range(1, n, 4) if a != b]
    keys = [k for k in keys if np.isfinite(routes.table.lengths[k])]
    for key, s in zip(keys, routes.leg_segment_sets(keys), strict=True):
        assert np.array_equal(s.rows, SegmentSet.of_polyline(routes.table.path(*key)).rows)
        assert routes.leg_segments(*key) is s
    new = routes.table.add_points(np.array([[5.0, 5.0, 20.0]]), partners=[0], via=[False])
    q = int(new[0])
    s = routes.leg_segments(0, q)
    assert np.array_equal(s.rows, SegmentSet.of_polyline(routes.table.path(0, q)).rows)


def test_copy_keeps_caches_independent(city_factory):
    """A copy's route change leaves the original's segments and counts as they were."""
    routes = _assigned(city_factory, 2)
    before = routes.segment_set()[0].rows.copy()
    twin = routes.copy()
    h = int(np.argmax([len(r) for r in twin.routes]))
    r = twin.routes[h]
    twin.set_route(h, [r[0], *r[1:-1][::-1], r[-1]])
    assert np.array_equal(routes.segment_set()[0].rows, before)
    assert not np.array_equal(twin.route_segments(h).rows, routes.route_segments(h).rows)


@pytest.mark.parametrize("seed", range(4))
def test_segments_of_equals_polyline_segments(seed, city_factory):
    """Segments assembled from kept leg sets equal those of the whole polyline, bit for bit."""
    routes = _assigned(city_factory, seed)
    rng = np.random.default_rng(seed)
    points = [p for p in range(1, len(routes.info)) if routes.info[p].kind == "target"]
    for _ in range(10):
        inner = rng.permutation(points)[: int(rng.integers(0, 6))].tolist()
        route = [0, *inner, 0]
        want = SegmentSet.of_polyline(routes.path_of(route))
        assert np.array_equal(routes.segments_of(route).rows, want.rows)


def test_point_polyline_distances_rows_independent():
    """Distances from many points equal each point's alone and a brute-force projection."""
    from gcsplan.planning.routes import _point_polyline_distances

    rng = np.random.default_rng(5)
    for _ in range(40):
        poly = rng.uniform(-100, 100, (int(rng.integers(2, 7)), 3))
        pts = rng.uniform(-100, 100, (int(rng.integers(1, 9)), 3))
        many = _point_polyline_distances(pts, [poly])[:, 0]
        for i, x in enumerate(pts):
            assert _point_polyline_distances(pts[i : i + 1], [poly])[0, 0] == many[i]
            best = min(
                float(np.linalg.norm(x - (a + np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)),
                                                      0, 1) * (b - a))))
                for a, b in itertools.pairwise(poly)
            )
            assert many[i] == pytest.approx(best, abs=1e-9)


def test_point_polyline_distances_of_many_polylines_match_brute_force():
    """Points against several polylines at once (single points, repeated and reversed rows)
    give per polyline the brute-force minimum over its segments."""
    from gcsplan.planning.routes import _point_polyline_distances

    def seg_dist(x, a, b):
        d = b - a
        dd = float(d @ d)
        t = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((x - a) @ d) / dd))
        return math.dist(x, a + t * d)

    rng = np.random.default_rng(11)
    for _ in range(60):
        polys = []
        for _ in range(int(rng.integers(1, 6))):
            p = rng.uniform(-50, 50, (int(rng.integers(1, 6)), 3))
            if p.shape[0] > 2 and rng.random() < 0.3:
                p[1] = p[0]
            polys.append(p[::-1] if rng.random() < 0.5 else p)
        pts = rng.uniform(-60, 60, (int(rng.integers(1, 7)), 3))
        got = _point_polyline_distances(pts, polys)
        assert got.shape == (pts.shape[0], len(polys))
        for i, x in enumerate(pts):
            for e, p in enumerate(polys):
                pairs = list(itertools.pairwise(p)) if p.shape[0] > 1 else [(p[0], p[0])]
                want = min(seg_dist(x, a, b) for a, b in pairs)
                assert got[i, e] == pytest.approx(want, abs=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_target_edge_distances_follow_any_edge_order(seed, city_factory):
    """Cached target-to-edge distances (more edges than the first matrix holds, asked in
    shuffled, repeated orders) equal a direct distances_to_edges call."""
    routes = _assigned(city_factory, seed)
    n = len(routes.table)
    rng = np.random.default_rng(seed)
    targets = sorted(int(k) for k in rng.choice(np.arange(1, n), size=min(6, n - 1),
                                                 replace=False))
    every = [(a, b) for a, b in itertools.combinations(range(n), 2)
             if np.isfinite(routes.table.lengths[a, b])]
    for _ in range(5):
        pick = [every[int(k)] for k in rng.integers(0, len(every), int(rng.integers(1, 40)))]
        got = routes.target_edge_distances(targets, pick)
        want = routes.distances_to_edges(routes.table.points[targets], pick)
        assert np.array_equal(got, want)


def test_order_memo_is_per_plan_and_matches_the_check(city_factory):
    """Remembered zone-order checks equal zone_order_acyclic, including cyclic orders, and a
    new plan's routes start with nothing remembered."""
    from gcsplan.planning.routes import zone_order_acyclic

    routes = _assigned(city_factory, 1)
    rng = np.random.default_rng(3)
    for _ in range(200):
        seqs = tuple(tuple(str(z) for z in rng.choice(list("abcd"), int(rng.integers(0, 4)),
                                                          replace=False))
                     for _ in range(int(rng.integers(1, 4))))
        assert routes.order_acyclic(seqs) == zone_order_acyclic(seqs)
    assert routes.order_acyclic((("a", "b"), ("b", "a"))) is False
    assert len(routes._orders) > 0
    fresh = Routes(routes.table, routes.info, routes.m, routes.vertical)
    assert len(fresh._orders) == 0


@pytest.mark.parametrize("seed", range(4))
def test_interleave_matches_the_array_forms(seed):
    """The scalar depot-bearing interleave test agrees with the array versions on random
    bearings, bearings on either ray of the arc, empty arcs and full turns."""
    from gcsplan.planning.routes import _interleave, _interleave_many, _interleave_rows

    rng = np.random.default_rng(seed)
    pool = np.concatenate([rng.uniform(-4.0, 4.0, 60),
                           [0.0, math.pi, -math.pi, 2 * math.pi, 1e-10, math.pi / 2]])
    a = rng.choice(pool, (200, 2))
    b = rng.choice(pool, (200, 2))
    b[:40, 0] = a[:40, 0]  # on the arc's first ray
    b[40:80, 1] = a[40:80, 1]  # on its second ray
    a[80:100, 1] = a[80:100, 0]  # empty arc
    rows = _interleave_rows(a[:, 0], a[:, 1], b[:, 0], b[:, 1])
    for k in range(a.shape[0]):
        want = bool(_interleave_many((a[k, 0], a[k, 1]), b[:, 0], b[:, 1])[k])
        assert _interleave((float(a[k, 0]), float(a[k, 1])), (float(b[k, 0]), float(b[k, 1]))) \
            is want
        assert bool(rows[k, k]) is want
    assert _interleave((0.0, 1.0), None) is False


def test_zone_event_tuple_equals_zone_events(city_factory):
    """The kept zone-visit tuple of every route equals the listed visits."""
    routes = _assigned(city_factory, 3)
    for r in routes.routes:
        assert routes.zone_event_tuple(r) == tuple(routes.zone_events(r))
