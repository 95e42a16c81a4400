"""Small scenario factories for the GNSS tests (no files needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon, box

from gcsplan.geodesy import LocalFrame
from gcsplan.scenario.model import (
    AreaOfInterest,
    Building,
    ChallengingZone,
    Depot,
    FleetParams,
    Prism,
    Scenario,
    Target,
)


def building(footprint: Polygon, height: float, base: float = 0.0, tag: str = "b") -> Building:
    """A building prism from ``base`` to ``height`` metres above ground."""
    return Building(
        footprint=footprint, base=base, height=height, height_source="feature", source=tag
    )


def make_scenario(
    buildings: Sequence[Building] = (),
    targets: Sequence[Target] = (),
    zones: Sequence[ChallengingZone] = (),
    bounds: tuple[float, float, float, float] = (-100.0, -100.0, 100.0, 100.0),
    lat: float = 45.0,
    lon: float = 7.0,
    directory: Path | None = None,
    attribution: str | None = None,
) -> Scenario:
    """A scenario in ENU about (lat, lon) with the given buildings, targets and zones."""
    frame = LocalFrame(lat, lon, 0.0)
    x0, y0, x1, y1 = bounds
    la0, lo0, _ = frame.to_geodetic([x0, y0, 0.0])
    la1, lo1, _ = frame.to_geodetic([x1, y1, 0.0])
    obstacles = tuple(
        Prism(f"b{i}", "building", b.footprint, b.base, b.height) for i, b in enumerate(buildings)
    )
    return Scenario(
        name="test",
        directory=directory or Path("."),
        frame=frame,
        ground_alt_amsl=0.0,
        depot=Depot((x0 + 1.0, y0 + 1.0, 0.0)),
        targets=tuple(targets),
        buildings=tuple(buildings),
        obstacles=obstacles,
        zones=tuple(zones),
        fleet=FleetParams(uavs=3, cruise_speed=8.0, challenging_speed=2.0),
        area=AreaOfInterest((x0, y0, x1, y1), (float(la0), float(lo0), float(la1), float(lo1))),
        attribution=attribution,
    )


def random_city(rng: np.random.Generator, size: float = 200.0, n: int = 30) -> list[Building]:
    """Non-overlapping box buildings (one per block of a jittered street grid)."""
    out: list[Building] = []
    blocks = int(np.ceil(np.sqrt(n)))
    pitch = size / blocks
    for i in range(blocks):
        for j in range(blocks):
            if len(out) >= n:
                break
            street = rng.uniform(6.0, 14.0)
            x0 = -size / 2 + i * pitch + street / 2
            y0 = -size / 2 + j * pitch + street / 2
            w = pitch - street - rng.uniform(0.0, 6.0)
            h = pitch - street - rng.uniform(0.0, 6.0)
            out.append(building(box(x0, y0, x0 + w, y0 + h), float(rng.uniform(8.0, 40.0))))
    return out


@pytest.fixture
def scenario_factory():
    """The :func:`make_scenario` factory."""
    return make_scenario


@pytest.fixture
def city_factory():
    """The :func:`random_city` factory."""
    return random_city


@pytest.fixture
def building_factory():
    """The :func:`building` factory."""
    return building


def _lonlat(frame: LocalFrame, x: float, y: float) -> list[float]:
    lat, lon, _ = frame.to_geodetic([x, y, 0.0])
    return [round(float(lon), 9), round(float(lat), 9)]


def _polygon_feature(frame: LocalFrame, poly: Polygon, props: dict) -> dict:
    ring = [_lonlat(frame, x, y) for x, y in poly.exterior.coords]
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def write_canyon_scenario(directory: Path, lat: float = 60.17, lon: float = 24.94) -> Path:
    """A scenario folder: two 80 m blocks with an 8 m street between them (x -60..60,
    y -64..-56), the depot in the open at the origin, target t1 in the street at 5 m,
    t2 in the open at 12 m, and one user zone 'u1' in the open south of the blocks."""
    import json

    directory.mkdir(parents=True, exist_ok=True)
    frame = LocalFrame(lat, lon, 0.0)
    features = [
        {"type": "Feature", "properties": {"kind": "depot"},
         "geometry": {"type": "Point", "coordinates": _lonlat(frame, 0.0, 0.0)}},
        {"type": "Feature", "properties": {"kind": "target", "id": "t1", "alt": 5.0},
         "geometry": {"type": "Point", "coordinates": _lonlat(frame, 10.0, -60.0)}},
        {"type": "Feature", "properties": {"kind": "target", "id": "t2", "alt": 12.0},
         "geometry": {"type": "Point", "coordinates": _lonlat(frame, 30.0, 10.0)}},
        _polygon_feature(frame, box(-20, -130, 20, -110), {"kind": "challenging", "id": "u1",
                                                           "ceiling": 12.0, "fathers": 1}),
        _polygon_feature(frame, box(-60, -100, 60, -64), {"kind": "building", "height": 80.0}),
        _polygon_feature(frame, box(-60, -56, 60, -20), {"kind": "building", "height": 80.0,
                                                         "name": "north block"}),
    ]  # fmt: skip
    (directory / "features.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features}, indent=1)
    )
    (directory / "scenario.toml").write_text(
        'name = "canyon"\nfeatures = "features.geojson"\nground_alt_amsl = 0.0\n\n'
        "[fleet]\nuavs = 5\ncruise_speed = 8.0\nchallenging_speed = 2.0\n"
    )
    return directory


@pytest.fixture
def canyon_dir(tmp_path: Path) -> Path:
    """A scenario folder written by :func:`write_canyon_scenario`."""
    return write_canyon_scenario(tmp_path / "canyon")
