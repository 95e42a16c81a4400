"""Failing cells -> zones: coverage, fathers, merging with user zones, targets."""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from gcsplan.errors import ParameterError
from gcsplan.gnss.cells import cells_polygon, level_regions
from gcsplan.gnss.regions import ZoneParams, failing_cells, fathers_needed
from gcsplan.gnss.visibility import VisibilityParams
from gcsplan.gnss.zones import analyse, derive_zones
from gcsplan.scenario.model import ChallengingZone, Target

WHEN = datetime(2026, 6, 1, 10, tzinfo=UTC)


@pytest.mark.parametrize(
    ("sats", "coop", "clocks", "fathers"),
    [
        (2, "rf-ranging", 1, 2),  # the paper's example: two ranges complete four measurements
        (2, "camera", 1, 1),  # ... or one camera father with two angles
        (0, "rf-ranging", 1, 4),
        (0, "camera", 1, 2),
        (1, "camera", 1, 2),  # 3 missing, 2 per father -> 2
        (3, "camera", 1, 1),
        (3, "rf-ranging", 1, 1),
        (4, "rf-ranging", 1, 0),
        (7, "camera", 1, 0),
        (3, "rf-ranging", 2, 2),  # two clocks: five unknowns
        (4, "camera", 2, 1),
        (5, "rf-ranging", 2, 0),
    ],
)
def test_fathers_needed_arithmetic(sats, coop, clocks, fathers):
    """Fathers bring satellites + father measurements to 3 + clocks (4 with one system)."""
    assert fathers_needed(sats, coop, clocks) == fathers


def test_fathers_needed_is_vectorised():
    """Array input gives the element-wise scalar results."""
    rng = np.random.default_rng(0)
    sats, clocks = rng.integers(0, 9, 50), rng.integers(0, 3, 50)
    for coop in ("rf-ranging", "camera"):
        out = fathers_needed(sats, coop, clocks)
        assert list(out) == [
            fathers_needed(int(s), coop, int(c)) for s, c in zip(sats, clocks, strict=True)
        ]


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"coop": "lidar"}, "coop: expected one of"),
        ({"pdop_max": 0.5}, "pdop_max"),
        ({"min_satellites": 0}, "min_satellites"),
        ({"min_area": -1.0}, "min_area"),
    ],
)
def test_zone_params_are_validated(kwargs, pattern):
    """Out-of-range zone parameters raise ParameterError naming the parameter."""
    with pytest.raises(ParameterError, match=pattern):
        ZoneParams(**kwargs)


@pytest.mark.parametrize("seed", range(4))
def test_random_masks_polygonise_exactly(seed, scenario_factory):
    """The union of cells has area n * d^2 and holds exactly the set cells' centres."""
    from gcsplan.gnss.grid import make_grid

    rng = np.random.default_rng(seed)
    grid = make_grid((-31.0, -17.0, 29.0, 23.0), 2.0, [10.0])
    mask = rng.random((len(grid.y), len(grid.x))) < 0.45
    poly = cells_polygon(mask, grid)
    xx, yy = np.meshgrid(grid.x, grid.y)
    assert poly.area == pytest.approx(mask.sum() * 4.0)
    assert np.array_equal(shapely.contains_xy(poly, xx, yy), mask)
    regions = level_regions(mask[None], grid)[0]
    assert sum(p.area for p in regions) == pytest.approx(mask.sum() * 4.0)
    assert all(p.is_valid and p.geom_type == "Polygon" for p in regions)


def _city(city_factory, seed):
    return city_factory(np.random.default_rng(seed), 160.0, 16)


@pytest.mark.parametrize("seed", range(3))
def test_zones_cover_exactly_the_failing_cells_of_their_level(seed, scenario_factory, city_factory):
    """One level: zone footprints hold exactly the failing cell centres; areas add up."""
    buildings = _city(city_factory, seed)
    scenario = scenario_factory(buildings, bounds=(-80.0, -80.0, 80.0, 80.0), lat=60.17, lon=24.94)
    a = analyse(
        scenario,
        WHEN,
        VisibilityParams(spacing=2.0, levels=(8.0,)),
        ZoneParams(min_area=0.0, pdop_max=4.0),
    )
    grid = a.visibility.grid
    assert a.failing.any() and a.summaries
    xx, yy = np.meshgrid(grid.x, grid.y)
    union = shapely.union_all([s.zone.footprint for s in a.summaries])
    assert np.array_equal(shapely.contains_xy(union, xx, yy), a.failing[0])
    solid = shapely.union_all([b.footprint for b in buildings if b.height >= 8.0])
    cells = cells_polygon(a.failing[0], grid)
    assert union.area + cells.intersection(solid).area == pytest.approx(a.failing[0].sum() * 4.0)
    for s in a.summaries:
        assert s.zone.origin == "derived" and s.zone.ceiling == 8.0 and s.levels == (8.0,)
        assert s.fathers >= 1
        assert not s.zone.footprint.intersection(solid).area > 1e-6


def test_stacked_levels_merge_into_one_prism(scenario_factory, building_factory):
    """A canyon failing at 5 and 20 m gives one zone per street with ceiling 20 m, and every
    failing cell of every level lies in a zone reaching that level."""
    walls = [
        building_factory(box(-60, -40, 60, -4), 80.0),
        building_factory(box(-60, 4, 60, 40), 80.0),
    ]
    scenario = scenario_factory(walls, bounds=(-50.0, -10.0, 50.0, 10.0), lat=60.17, lon=24.94)
    a = analyse(scenario, WHEN, VisibilityParams(spacing=2.0, levels=(5.0, 20.0, 90.0)))
    grid = a.visibility.grid
    assert a.failing[0].any() and a.failing[1].any() and not a.failing[2].any()
    assert len(a.summaries) == 1
    zone = a.summaries[0].zone
    assert zone.ceiling == 20.0 and a.summaries[0].levels == (5.0, 20.0)
    xx, yy = np.meshgrid(grid.x, grid.y)
    inside = shapely.contains_xy(zone.footprint, xx, yy)
    assert np.all(inside[a.failing[0]]) and np.all(inside[a.failing[1]])
    assert a.summaries[0].worst_satellites == int(a.visibility.n_visible[a.failing].min())


def test_user_zone_wins_and_ids_do_not_clash(scenario_factory, building_factory):
    """A user zone 'g1' over half the canyon stays as given; derived ones avoid it, skip 'g1'."""
    walls = [
        building_factory(box(-60, -40, 60, -4), 80.0),
        building_factory(box(-60, 4, 60, 40), 80.0),
    ]
    user = ChallengingZone("g1", box(-50, -4, 0, 4), ceiling=12.0, fathers=2)
    scenario = scenario_factory(walls, zones=[user], bounds=(-50.0, -10.0, 50.0, 10.0), lat=60.17)
    a = analyse(scenario, WHEN, VisibilityParams(spacing=2.0, levels=(5.0,)))
    assert a.scenario.zone("g1") == user
    derived = [z for z in a.scenario.zones if z.origin == "derived"]
    assert derived and all(z.id != "g1" for z in derived)
    assert len({z.id for z in a.scenario.zones}) == len(a.scenario.zones)
    for z in derived:
        assert z.footprint.intersection(user.footprint).area < 1e-9
        assert z.footprint.bounds[0] >= 0.0 - 1e-9


def test_targets_in_a_derived_zone_are_assigned_to_it(scenario_factory, building_factory):
    """A target at 5 m in the canyon belongs to the derived zone; one over the roofs to none."""
    walls = [
        building_factory(box(-60, -40, 60, -4), 80.0),
        building_factory(box(-60, 4, 60, 40), 80.0),
    ]
    targets = [Target("low", (1.0, 1.0, 5.0), 2.0), Target("high", (1.0, 1.0, 95.0))]
    scenario = scenario_factory(
        walls, targets=targets, bounds=(-50.0, -10.0, 50.0, 10.0), lat=60.17
    )
    out = derive_zones(scenario, WHEN, VisibilityParams(spacing=2.0, levels=(5.0, 95.0)))
    zone = next(z for z in out.zones if z.origin == "derived")
    assert out.target("low").zone == zone.id and out.target("high").zone is None
    assert zone.target_ids == ("low",)
    assert out.target("low").service_time == 2.0


def test_small_regions_are_dropped(scenario_factory, city_factory):
    """With a minimum area, every derived zone is at least that large and fewer remain."""
    scenario = scenario_factory(
        _city(city_factory, 5), bounds=(-80.0, -80.0, 80.0, 80.0), lat=60.17
    )
    vp = VisibilityParams(spacing=2.0, levels=(8.0,))
    few = analyse(scenario, WHEN, vp, ZoneParams(min_area=60.0, pdop_max=4.0))
    many = analyse(scenario, WHEN, vp, ZoneParams(min_area=0.0, pdop_max=4.0))
    assert all(s.area >= 60.0 for s in few.summaries)
    assert len(few.summaries) < len(many.summaries)


def test_pdop_only_failure_needs_one_father(scenario_factory):
    """Open sky failing only a strict PDOP limit: one zone, all satellites seen, one father,
    and a warning that the depot lies in it."""
    scenario = scenario_factory(bounds=(-20.0, -20.0, 20.0, 20.0))
    a = analyse(
        scenario, WHEN, VisibilityParams(spacing=4.0, levels=(10.0,)), ZoneParams(pdop_max=1.01)
    )
    assert len(a.summaries) == 1
    s = a.summaries[0]
    assert s.worst_satellites == len(a.visibility.sky) and s.fathers == 1
    assert s.area == pytest.approx(40.0 * 40.0)
    assert any("depot" in w for w in a.warnings)


def test_fathers_of_a_zone_come_from_its_worst_cell(scenario_factory, building_factory):
    """The zone's fathers equal the largest per-cell need over its failing cells (RF and camera)."""
    walls = [
        building_factory(box(-60, -40, 60, -4), 80.0),
        building_factory(box(-60, 4, 60, 40), 80.0),
    ]
    scenario = scenario_factory(walls, bounds=(-50.0, -10.0, 50.0, 10.0), lat=60.17)
    for coop in ("rf-ranging", "camera"):
        a = analyse(
            scenario, WHEN, VisibilityParams(spacing=2.0, levels=(5.0,)), ZoneParams(coop=coop)
        )
        vm = a.visibility
        need = np.maximum(fathers_needed(vm.n_visible[a.failing], coop, vm.clocks[a.failing]), 1)
        assert [s.fathers for s in a.summaries] == [int(need.max())]


def test_derived_zones_of_an_earlier_run_are_replaced(scenario_factory, building_factory):
    """Zones marked derived (or named in replace_ids) are dropped before deriving again."""
    walls = [
        building_factory(box(-60, -40, 60, -4), 80.0),
        building_factory(box(-60, 4, 60, 40), 80.0),
    ]
    scenario = scenario_factory(walls, bounds=(-50.0, -10.0, 50.0, 10.0), lat=60.17)
    vp = VisibilityParams(spacing=2.0, levels=(5.0,))
    first = analyse(scenario, WHEN, vp).scenario
    as_user = replace(first, zones=tuple(replace(z, origin="user") for z in first.zones))
    again = analyse(first, WHEN, vp).scenario
    by_id = analyse(as_user, WHEN, vp, replace_ids=[z.id for z in first.zones]).scenario
    for out in (again, by_id):
        assert [(z.id, z.ceiling, z.fathers) for z in out.zones] == [
            (z.id, z.ceiling, z.fathers) for z in first.zones
        ]


def test_failing_cells_exclude_building_interiors(scenario_factory, building_factory):
    """Points inside a building never fail (they are not airspace)."""
    scenario = scenario_factory(
        [building_factory(box(-10, -10, 10, 10), 30.0)], bounds=(-20, -20, 20, 20)
    )
    a = analyse(
        scenario, WHEN, VisibilityParams(spacing=2.0, levels=(10.0,)), ZoneParams(pdop_max=1.01)
    )
    assert not (a.failing & a.visibility.inside).any()
    assert failing_cells(a.visibility, ZoneParams(pdop_max=1.01)).sum() == a.failing.sum()
