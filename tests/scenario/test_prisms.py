"""Merging buildings into obstacle prisms, against a brute-force grouping."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from gcsplan.scenario.model import Building
from gcsplan.scenario.prisms import MERGE_TOLERANCE, merge_buildings


def _b(x0, y0, x1, y1, height=10.0, base=0.0, name="b"):
    return Building(box(x0, y0, x1, y1), base, height, "feature", name)


def test_touching_footprints_merge():
    """Two boxes sharing a wall become one prism: union footprint, highest top, lowest base."""
    prisms = merge_buildings([_b(0, 0, 10, 10, 12, 0, "a"), _b(10, 0, 20, 10, 30, 2, "b")])
    assert len(prisms) == 1
    p = prisms[0]
    assert p.footprint.area == pytest.approx(200.0)
    assert p.footprint.equals(box(0, 0, 20, 10))
    assert (p.floor, p.ceiling, p.kind) == (0.0, 30.0, "building")
    assert set(p.sources) == {"a", "b"}


def test_overlapping_and_chained_footprints_merge():
    """Overlap merges; A-B-C touching in a chain is one group even though A and C are apart."""
    prisms = merge_buildings([_b(0, 0, 10, 10), _b(5, 5, 15, 15), _b(15, 0, 25, 10),
                              _b(40, 0, 50, 10)])  # fmt: skip
    assert len(prisms) == 2
    big = max(prisms, key=lambda p: p.footprint.area)
    assert big.footprint.area == pytest.approx(100 + 100 - 25 + 100)


def test_gap_below_tolerance_is_closed():
    """A mapping gap narrower than the tolerance joins the two footprints into one polygon."""
    gap = MERGE_TOLERANCE * 0.6
    prisms = merge_buildings([_b(0, 0, 10, 10), _b(10 + gap, 0, 20, 10)])
    assert len(prisms) == 1
    assert prisms[0].footprint.geom_type == "Polygon"
    assert prisms[0].footprint.covers(box(0, 0, 20, 10).buffer(-0.01))


def test_separate_buildings_stay_apart():
    """Buildings further apart than the tolerance stay separate prisms with their own heights."""
    prisms = merge_buildings([_b(0, 0, 10, 10, 5), _b(12, 0, 20, 10, 40)])
    assert sorted(p.ceiling for p in prisms) == [5.0, 40.0]


def test_courtyard_stays_a_hole():
    """Four wings around a courtyard merge into one prism with the courtyard as a hole."""
    wings = [_b(0, 0, 30, 5), _b(0, 25, 30, 30), _b(0, 5, 5, 25), _b(25, 5, 30, 25)]
    (p,) = merge_buildings(wings)
    assert len(p.footprint.interiors) == 1
    assert not p.footprint.contains(shapely.Point(15, 15))


def _components(buildings, tol):
    """Brute-force groups: union-find over all pairs closer than tol."""
    parent = list(range(len(buildings)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(buildings)):
        for j in range(i + 1, len(buildings)):
            if buildings[i].footprint.distance(buildings[j].footprint) <= tol:
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(len(buildings)):
        groups.setdefault(find(i), []).append(i)
    return list(groups.values())


@pytest.mark.parametrize("seed", range(12))
def test_random_layouts_against_brute_force(seed):
    """Random boxes: prism count, coverage, ceilings, disjointness match brute-force groups."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 40))
    xy = rng.uniform(0, 200, (n, 2))
    size = rng.uniform(3, 25, (n, 2))
    heights = rng.uniform(3, 60, n)
    buildings = [
        _b(x, y, x + w, y + h, float(z), 0.0, f"b{i}")
        for i, ((x, y), (w, h), z) in enumerate(zip(xy, size, heights, strict=True))
    ]
    prisms = merge_buildings(buildings)
    groups = _components(buildings, MERGE_TOLERANCE)
    assert len(prisms) == len(groups)
    for group in groups:
        names = {f"b{i}" for i in group}
        (owner,) = [p for p in prisms if set(p.sources) == names]
        assert owner.ceiling == pytest.approx(max(heights[i] for i in group))
        for i in group:
            assert owner.footprint.buffer(1e-6).covers(buildings[i].footprint)
    for i, a in enumerate(prisms):
        for b in prisms[i + 1 :]:
            assert a.footprint.intersection(b.footprint).area < 1e-9
    assert len({p.id for p in prisms}) == len(prisms)


def test_empty():
    """No buildings give no prisms."""
    assert merge_buildings([]) == ()
