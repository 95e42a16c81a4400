"""Small scenario factories for the planning tests (built from the model, no files)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shapely import contains_xy
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from gcsplan.geodesy import LocalFrame
from gcsplan.scenario.model import (
    ChallengingZone,
    Depot,
    FleetParams,
    PlanningParams,
    Prism,
    Scenario,
    Target,
)

Box = tuple[float, float, float, float, float]
"""(min_x, min_y, max_x, max_y, ceiling) metres."""


def make_scenario(
    targets: Sequence[tuple[float, float, float]] | np.ndarray,
    *,
    buildings: Sequence[Box] = (),
    zones: Sequence[tuple[Box, int]] = (),
    depot: tuple[float, float, float] = (0.0, 0.0, 20.0),
    uavs: int = 3,
    cruise: float = 8.0,
    chall: float = 2.0,
    service: float = 0.0,
    zone_service: float = 1.0,
    planning: PlanningParams | None = None,
    name: str = "test",
) -> Scenario:
    """A scenario with box buildings and box zones; targets inside a zone belong to it."""
    zone_polys = [(f"z{i}", box(*b[:4]), b[4], r) for i, (b, r) in enumerate(zones)]
    tlist: list[Target] = []
    members: dict[str, list[str]] = {z[0]: [] for z in zone_polys}
    for i, (x, y, z) in enumerate(np.asarray(targets, dtype=float)):
        tid = f"t{i + 1}"
        zid = None
        for zname, poly, ceiling, _ in zone_polys:
            near = Polygon.from_bounds(x - 1e-3, y - 1e-3, x + 1e-3, y + 1e-3)
            if poly.contains(near) and z < ceiling:
                zid = zname
        if zid is not None:
            members[zid].append(tid)
        tlist.append(
            Target(tid, (float(x), float(y), float(z)), zone_service if zid else service, zid)
        )
    obstacles = tuple(
        Prism(f"b{i}", "building", box(*b[:4]), 0.0, float(b[4])) for i, b in enumerate(buildings)
    )
    zone_objs = tuple(
        ChallengingZone(zname, poly, float(ceiling), int(r), 0.0, tuple(members[zname]))
        for zname, poly, ceiling, r in zone_polys
    )
    return Scenario(
        name=name,
        directory=Path("."),
        frame=LocalFrame(40.857, 14.283, 10.0),
        ground_alt_amsl=10.0,
        depot=Depot(depot),
        targets=tuple(tlist),
        buildings=(),
        obstacles=obstacles,
        zones=zone_objs,
        fleet=FleetParams(uavs=uavs, cruise_speed=cruise, challenging_speed=chall),
        planning=planning or PlanningParams(),
    )


def random_city(
    seed: int,
    *,
    n_targets: int = 12,
    n_buildings: int = 8,
    n_zones: int = 2,
    uavs: int = 4,
    size: float = 300.0,
    altitude: float | tuple[float, float] = 20.0,
    planning: PlanningParams | None = None,
) -> Scenario:
    """A seeded random city: non-overlapping box buildings and zones, free targets."""
    rng = np.random.default_rng(seed)
    half = size / 2
    placed: list[Polygon] = [box(-15, -15, 15, 15)]  # keep the depot area free
    buildings: list[Box] = []
    zones: list[tuple[Box, int]] = []

    def place(w_range: tuple[float, float]) -> tuple[float, float, float, float] | None:
        for _ in range(200):
            w, h = rng.uniform(*w_range, size=2)
            x, y = rng.uniform(-half + w, half - w), rng.uniform(-half + h, half - h)
            cand = box(x - w / 2, y - h / 2, x + w / 2, y + h / 2)
            if all(cand.distance(p) > 8.0 for p in placed):
                placed.append(cand)
                return cand.bounds
        return None

    for _ in range(n_buildings):
        b = place((15.0, 45.0))
        if b is not None:
            buildings.append((*b, float(rng.uniform(15.0, 60.0))))
    for _ in range(n_zones):
        b = place((25.0, 45.0))
        if b is not None:
            zones.append(((*b, float(rng.uniform(25.0, 40.0))), int(rng.integers(1, 3))))
    pts: list[tuple[float, float, float]] = []
    blocked = [box(*b[:4]).buffer(4.0) for b in buildings]
    for zb, _ in zones:  # one or two targets inside each zone
        zpoly = box(*zb[:4])
        for _ in range(int(rng.integers(1, 3))):
            inner = zpoly.buffer(-4.0)
            minx, miny, maxx, maxy = inner.bounds
            z = 15.0 if isinstance(altitude, float | int) else float(rng.uniform(10.0, 20.0))
            pts.append((float(rng.uniform(minx, maxx)), float(rng.uniform(miny, maxy)), z))
    zone_polys = [box(*zb[:4]).buffer(4.0) for zb, _ in zones]
    while len(pts) < n_targets:
        x, y = rng.uniform(-half, half, size=2)
        spot = Polygon.from_bounds(x, y, x + 0.01, y + 0.01)
        if any(p.contains(spot) for p in blocked + zone_polys):
            continue
        if isinstance(altitude, float | int):
            z = float(altitude)
        else:
            z = float(rng.uniform(*altitude))
        pts.append((float(x), float(y), z))
    return make_scenario(
        pts, buildings=buildings, zones=zones, uavs=uavs, planning=planning, name=f"city-{seed}"
    )


def district(base: Scenario, n_targets: int, uavs: int, seed: int) -> Scenario:
    """``base`` with its zone targets kept and random targets added up to ``n_targets``:
    uniform over the buildings' extent, 10-50 m up, outside every inflated obstacle, 5 m
    clear of every zone's footprint, 15 m from the depot and 4 m from each other (the
    random-target experiment of the paper's Table 4)."""
    from gcsplan.planning.obstacles import ObstacleField

    rng = np.random.default_rng(seed)
    field = ObstacleField.from_scenario(base)
    lo = np.min([b.footprint.bounds[:2] for b in base.obstacles], axis=0)
    hi = np.max([b.footprint.bounds[2:] for b in base.obstacles], axis=0)
    keep = [t for t in base.targets if t.zone]
    taken = [np.asarray(t.position, dtype=float) for t in keep]
    zones = unary_union([z.footprint for z in base.zones]).buffer(base.planning.safety_margin + 2)
    depot = np.asarray(base.depot.position, dtype=float)
    new: list[Target] = []
    while len(keep) + len(new) < n_targets:
        cand = np.column_stack([rng.uniform(lo[0], hi[0], 32), rng.uniform(lo[1], hi[1], 32),
                                rng.uniform(10.0, 50.0, 32)])
        ok = ~field.inside(cand) & ~contains_xy(zones, cand[:, 0], cand[:, 1])
        ok &= np.hypot(*(cand[:, :2] - depot[:2]).T) >= 15.0
        for p in cand[ok]:
            if len(keep) + len(new) == n_targets:
                break
            if all(np.linalg.norm(p - q) >= 4.0 for q in taken):
                taken.append(p)
                new.append(Target(f"x{len(new) + 1}", (float(p[0]), float(p[1]), float(p[2]))))
    return replace(base, name=f"{base.name}-x{n_targets}-{seed}",
                   targets=tuple(keep + new)).with_uavs(uavs)


@pytest.fixture
def two_boxes() -> Scenario:
    """Two buildings between the depot and two targets, no zones."""
    return make_scenario(
        [(100.0, 0.0, 20.0), (0.0, 100.0, 20.0)],
        buildings=[(40.0, -20.0, 60.0, 20.0, 50.0), (-20.0, 40.0, 20.0, 60.0, 10.0)],
    )


@pytest.fixture(scope="session")
def scenario_factory():
    """The :func:`make_scenario` factory (tests cannot import conftest in importlib mode)."""
    return make_scenario


@pytest.fixture(scope="session")
def city_factory():
    """The :func:`random_city` factory."""
    return random_city


@pytest.fixture(scope="session")
def district_factory():
    """The :func:`district` factory."""
    return district
