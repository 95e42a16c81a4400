"""The vectorised segment-polygon test against GEOS, including degenerate configurations."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.affinity import rotate

from gcsplan.planning.obstacles import TOL, SegmentIndex, inflate_footprint
from gcsplan.planning.segment_polygon import PolygonEdges


def _polygons(rng: np.random.Generator, n: int = 10) -> list[shapely.Geometry]:
    out = []
    for _ in range(n):
        x, y = rng.uniform(-200, 200, 2)
        g = shapely.box(x, y, x + rng.uniform(5, 60), y + rng.uniform(5, 60))
        if rng.random() < 0.4:
            g = rotate(g, rng.uniform(0, 90))
        if rng.random() < 0.3:  # a courtyard: a hole
            g = g.difference(shapely.box(x + 2, y + 2, x + 4, y + 4))
        g = inflate_footprint(g, 3.0)[0]
        if rng.random() < 0.2:  # many edges: the GEOS path
            g = shapely.Point(x, y).buffer(rng.uniform(5, 30), quad_segs=8)
        if rng.random() < 0.5:
            g = shapely.buffer(g, -TOL, join_style="mitre")
        out.append(g)
    return out


def _segments(rng: np.random.Generator, polys: list[shapely.Geometry], n: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """Random segments, a third of them starting at a vertex, some ending at one, some
    on the line through a vertex (touching, grazing and collinear cases)."""
    verts = np.vstack([shapely.get_coordinates(p) for p in polys])
    a = rng.uniform(-250, 250, (n, 2))
    b = rng.uniform(-250, 250, (n, 2))
    m = n // 3
    a[:m] = verts[rng.integers(0, len(verts), m)]
    b[: m // 2] = verts[rng.integers(0, len(verts), m // 2)]
    q = m // 4
    t = rng.uniform(-1.0, 2.0, (q, 1))
    c = verts[rng.integers(0, len(verts), q)]
    b[m : m + q] = a[m : m + q] + t * (c - a[m : m + q])
    return a, b


@pytest.mark.parametrize("seed", range(12))
def test_meets_equals_geos(seed: int) -> None:
    """PolygonEdges.meets gives exactly shapely.intersects on random and degenerate pairs."""
    rng = np.random.default_rng(seed)
    polys = _polygons(rng)
    a, b = _segments(rng, polys, 1500)
    k = rng.integers(0, len(polys), a.shape[0])
    edges = PolygonEdges(polys)
    ref = shapely.intersects(edges.polygons[k], shapely.linestrings(np.stack([a, b], axis=1)))
    assert np.array_equal(edges.meets(a, b, k), ref)


@pytest.mark.parametrize("seed", range(6))
def test_segment_index_equals_brute_force(seed: int) -> None:
    """SegmentIndex.segment_hits returns exactly the (segment, polygon) pairs GEOS finds by
    testing every pair, sorted by segment then polygon, on the dense and the tree path."""
    rng = np.random.default_rng(100 + seed)
    polys = _polygons(rng, 8)
    a, b = _segments(rng, polys, 400)
    index = SegmentIndex(polys)
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    ref = shapely.intersects(np.array(polys, dtype=object)[None, :], lines[:, None])
    want = np.nonzero(ref)
    got = index.segment_hits(a, b)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    import gcsplan.planning.obstacles as obstacles

    saved = obstacles._DENSE_PAIRS
    obstacles._DENSE_PAIRS = 0  # force the STRtree path
    try:
        tree = index.segment_hits(a, b)
    finally:
        obstacles._DENSE_PAIRS = saved
    assert np.array_equal(tree[0], want[0]) and np.array_equal(tree[1], want[1])


def test_empty_polygon_never_met() -> None:
    """An empty geometry has no edges and no inside: no segment meets it."""
    edges = PolygonEdges([shapely.Polygon(), shapely.box(0, 0, 1, 1)])
    a = np.array([[-1.0, 0.5], [-1.0, 0.5]])
    b = np.array([[2.0, 0.5], [2.0, 0.5]])
    assert edges.meets(a, b, np.array([0, 1])).tolist() == [False, True]


@pytest.mark.parametrize("sides", [(4,), (5, 6, 7, 8), (3, 4, 8)])
def test_meets_equals_geos_for_each_block_width(sides: tuple[int, ...]) -> None:
    """Rectangles alone (4-edge blocks) and polygons of up to 8 edges (8-edge blocks) give
    exactly shapely.intersects, touching and collinear configurations included."""
    rng = np.random.default_rng(sum(sides))
    polys = []
    for _ in range(12):
        k = int(rng.choice(sides))
        x, y = rng.uniform(-100, 100, 2)
        square = np.arange(4) * np.pi / 2
        ang = square if k == 4 else np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(5, 25)
        g = shapely.Polygon(np.c_[x + rad * np.cos(ang), y + rad * np.sin(ang)])
        if not g.is_valid or g.area < 1.0:
            g = shapely.box(x, y, x + 10, y + 10)
        polys.append(rotate(g, rng.uniform(0, 90)))
    a, b = _segments(rng, polys, 2000)
    k = rng.integers(0, len(polys), a.shape[0])
    edges = PolygonEdges(polys)
    assert edges.width == (4 if max(sides) == 4 else 8)
    ref = shapely.intersects(edges.polygons[k], shapely.linestrings(np.stack([a, b], axis=1)))
    assert np.array_equal(edges.meets(a, b, k), ref)
