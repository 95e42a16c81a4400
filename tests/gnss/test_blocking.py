"""Ray/prism blocking: hand-computed cases and a brute-force reference on random cities."""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon, box

from gcsplan.gnss.blocking import inside_buildings, shadow, walls_of
from gcsplan.gnss.grid import make_grid
from gcsplan.gnss.visibility import VisibilityParams, compute_visibility


def _direction(el_deg: float, az_deg: float) -> np.ndarray:
    el, az = np.radians(el_deg), np.radians(az_deg)
    return np.array([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)])


def _blocked_at(point, z, direction, buildings) -> bool:
    """shadow() for a one-point grid at (point, z)."""
    grid = make_grid((point[0] - 0.5, point[1] - 0.5, point[0] + 0.5, point[1] + 0.5), 1.0, [z])
    return bool(shadow(grid, walls_of(buildings), direction)[0, 0, 0])


def _reference(q, z, d, buildings) -> bool:
    """Brute force: the ray's horizontal trace between the heights base and top meets F."""
    horiz = np.hypot(d[0], d[1])
    h, cot = d[:2] / horiz, horiz / d[2]
    for b in buildings:
        t0, t1 = max(0.0, (b.base - z) * cot), (b.height - z) * cot
        if t1 < t0:
            continue
        seg = LineString([q + t0 * h, q + t1 * h]) if t1 > t0 else Point(q + t0 * h)
        if seg.intersects(b.footprint):
            return True
    return False


def test_hand_computed_wall_blocks_below_the_roof_line(building_factory):
    """Point (0.5, 0.5) at 2 m, wall 9.5 m east, roof 20 m: blocked below atan(18 / 9.5) = 62.2°."""
    tower = building_factory(box(10.0, -5.0, 20.0, 5.0), 20.0)
    p = (0.5, 0.5)
    assert _blocked_at(p, 2.0, _direction(45.0, 90.0), [tower])  # meets the wall at 11.5 m
    assert _blocked_at(p, 2.0, _direction(62.0, 90.0), [tower])  # 2 + 9.5 tan 62 = 19.87 m
    assert not _blocked_at(p, 2.0, _direction(62.5, 90.0), [tower])  # 20.25 m: over the roof
    assert not _blocked_at(p, 2.0, _direction(30.0, 270.0), [tower])  # facing away
    assert not _blocked_at(p, 2.0, _direction(30.0, 0.0), [tower])  # north: misses the tower


def test_hand_computed_raised_part_blocks_through_its_base(building_factory):
    """A slab 8-12 m over the point: steep rays hit its underside, shallow ones pass below."""
    slab = building_factory(box(-3.0, -3.0, 3.0, 3.0), 12.0, base=8.0)
    p = (0.5, 0.5)
    # at 80 deg the ray is at 8 m after (8 - 2) / tan 80 = 1.06 m: still under the slab
    assert _blocked_at(p, 2.0, _direction(80.0, 0.0), [slab])
    # at 30 deg it reaches the slab's edge (2.5 m north) at 3.4 m and 8 m only 10.4 m out
    assert not _blocked_at(p, 2.0, _direction(30.0, 0.0), [slab])
    # above the slab nothing blocks
    assert not _blocked_at(p, 13.0, _direction(30.0, 0.0), [slab])


def test_courtyard_is_seen_through_its_opening(building_factory):
    """A point in a 20 m courtyard of a 30 m block sees the zenith, not a 45 deg satellite."""
    ring = Polygon(box(-30, -30, 30, 30).exterior.coords, [box(-10, -10, 10, 10).exterior.coords])
    block = building_factory(ring, 30.0)
    assert not _blocked_at((0.5, 0.5), 5.0, _direction(89.0, 10.0), [block])
    assert _blocked_at((0.5, 0.5), 5.0, _direction(45.0, 10.0), [block])


@pytest.mark.parametrize("seed", range(6))
def test_shadow_equals_brute_force_on_random_cities(seed, city_factory, building_factory):
    """Every sampled point agrees with a shapely segment-intersection reference."""
    rng = np.random.default_rng(seed)
    buildings = city_factory(rng, 100.0, 9)
    l_shape = Polygon([(-60, -60), (-40, -60), (-40, -50), (-50, -50), (-50, -40), (-60, -40)])
    buildings.append(building_factory(l_shape, 25.0))
    buildings.append(building_factory(box(55, 55, 65, 70), 30.0, base=12.0))
    grid = make_grid((-70.3, -70.7, 70.1, 70.2), 1.7, [3.0, 11.0, 20.0])
    walls = walls_of(buildings)
    inside = inside_buildings(grid, walls)
    checked = 0
    for _ in range(5):
        d = _direction(rng.uniform(5, 85), rng.uniform(0, 360))
        sh = shadow(grid, walls, d)
        for _ in range(250):
            li, j, i = rng.integers(3), rng.integers(len(grid.y)), rng.integers(len(grid.x))
            if inside[li, j, i]:
                continue
            q = np.array([grid.x[i], grid.y[j]])
            assert sh[li, j, i] == _reference(q, grid.levels[li], d, buildings), (li, j, i, d)
            checked += 1
    assert checked > 800


def test_inside_buildings_respects_base_and_top(building_factory):
    """Points inside a footprint are inside only at levels between its base and top."""
    b = building_factory(box(-10, -10, 10, 10), 15.0, base=5.0)
    grid = make_grid((-20, -20, 20, 20), 2.0, [2.0, 10.0, 20.0])
    inside = inside_buildings(grid, walls_of([b]))
    xx, yy = np.meshgrid(grid.x, grid.y)
    in_foot = (np.abs(xx) <= 10) & (np.abs(yy) <= 10)
    assert not inside[0].any() and not inside[2].any()
    assert np.array_equal(inside[1], in_foot)


def test_canyon_floor_sees_fewer_satellites_than_the_roofs(scenario_factory, building_factory):
    """In a 10 m wide, 60 m deep street the floor sees fewer satellites than the roofs do."""
    left = building_factory(box(-200, -35, 200, -5), 60.0)
    right = building_factory(box(-200, 5, 200, 35), 60.0)
    scenario = scenario_factory([left, right], bounds=(-10.0, -4.0, 10.0, 4.0))
    when = datetime(2026, 6, 1, 10, tzinfo=UTC)
    vm = compute_visibility(scenario, when, VisibilityParams(spacing=2.0, levels=(2.0, 65.0)))
    floor, roofs = vm.n_visible[0], vm.n_visible[1]
    assert np.all(roofs == len(vm.sky))
    assert np.all(floor < roofs)
    assert np.all(floor <= len(vm.sky) // 2)
