"""Load a scenario folder (``scenario.toml`` + GeoJSON features + optional OSM) into a Scenario.

The folder layout and every key are described in ``scenarios/README.md``. The
result is in one local ENU frame about the ``origin`` (default: the depot) at
``ground_alt_amsl``. Any problem with the input raises
:class:`~gcsplan.errors.ScenarioError` whose one-line message names the file, the
key or feature, and what is wrong; repairs the loader accepts are listed in
``Scenario.warnings``.
"""

from __future__ import annotations

import importlib.resources
import time
from pathlib import Path

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon, box

from ..errors import GcsplanError, ScenarioError
from ..geodesy import LocalFrame
from .config import ScenarioConfig, read_config
from .features import Feature, FeatureSet, read_features
from .model import AreaOfInterest, Building, ChallengingZone, Depot, Prism, Scenario, Target
from .osm import osm_buildings, read_osm_areas
from .prisms import merge_buildings
from .validate import (
    check_extent,
    check_point_clear,
    check_zones,
    check_zones_disjoint,
    targets_near_obstacles,
    zone_of_targets,
)

__all__ = [
    "DEFAULT_SCENARIO",
    "OSM_ATTRIBUTION",
    "default_scenario_dir",
    "load_scenario",
    "load_with_timings",
    "shipped_scenarios",
]

DEFAULT_SCENARIO = "helsinki-centre"
"""The shipped scenario used when no folder is given."""

OSM_ATTRIBUTION = "© OpenStreetMap contributors, ODbL 1.0"
"""Carried by every scenario, file and figure made from OpenStreetMap data."""


def shipped_scenarios() -> dict[str, Path]:
    """The scenarios shipped with the package: folder name -> folder path.

    Found through ``importlib.resources`` so that they are there both in a source
    checkout and after ``pip install``.
    """
    root = Path(str(importlib.resources.files("gcsplan") / "_shipped"))
    if not root.is_dir():
        return {}
    return {p.name: p.resolve() for p in sorted(root.iterdir()) if (p / "scenario.toml").is_file()}


def default_scenario_dir() -> Path:
    """The folder of the shipped default scenario (``helsinki-centre``)."""
    shipped = shipped_scenarios()
    if DEFAULT_SCENARIO not in shipped:
        raise ScenarioError(
            f"the shipped scenario {DEFAULT_SCENARIO!r} is missing from this installation"
        )
    return shipped[DEFAULT_SCENARIO]


def _locate(path: str | Path | None) -> Path:
    """The scenario.toml for a folder, a scenario.toml path, a shipped scenario's name
    (when no such path exists), or None (the default)."""
    if path is None:
        return default_scenario_dir() / "scenario.toml"
    p = Path(path)
    if p.is_dir():
        toml = p / "scenario.toml"
        if not toml.is_file():
            raise ScenarioError(f"{p}: not a scenario folder (no scenario.toml in it)")
        return toml
    if not p.exists():
        shipped = shipped_scenarios()
        if str(path) in shipped:
            return shipped[str(path)] / "scenario.toml"
        hint = f" (shipped scenarios: {', '.join(shipped)})" if shipped else ""
        raise ScenarioError(f"{p}: no such scenario folder or file{hint}")
    return p


def _single_depot(fs: FeatureSet) -> Feature:
    depots = fs.of("depot")
    if not depots:
        raise ScenarioError(f"{fs.path}: no depot (one Point feature with kind 'depot' is needed)")
    if len(depots) > 1:
        raise ScenarioError(
            f"{fs.path}: {len(depots)} depots (features[{depots[0].index}] and "
            f"features[{depots[1].index}]); exactly one is allowed"
        )
    return depots[0]


def _frame(cfg: ScenarioConfig, depot: Feature) -> LocalFrame:
    lat, lon = cfg.origin if cfg.origin is not None else (depot.geometry.y, depot.geometry.x)
    try:
        return LocalFrame(lat, lon, cfg.ground_alt_amsl)
    except GcsplanError as exc:
        raise ScenarioError(f"{cfg.path}: {exc}") from None


def _points_enu(frame: LocalFrame, feats: list[Feature]) -> NDArray[np.float64]:
    """ENU of Point features, z = their ``alt`` above ground; shape (n, 3)."""
    if not feats:
        return np.zeros((0, 3))
    lon = np.array([f.geometry.x for f in feats])
    lat = np.array([f.geometry.y for f in feats])
    enu = frame.to_enu(lat, lon, frame.alt)
    enu[:, 2] = [f.props["alt"] for f in feats]
    return enu


def _shapes_enu(frame: LocalFrame, feats: list[Feature]) -> list[Polygon]:
    """ENU footprints of the polygon features (one vectorised projection)."""
    if not feats:
        return []

    def convert(lonlat: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.ascontiguousarray(frame.to_enu(lonlat[:, 1], lonlat[:, 0], frame.alt)[:, :2])

    return list(shapely.transform(np.asarray([f.geometry for f in feats], dtype=object), convert))


def _area(
    frame: LocalFrame, shapes: list[shapely.Geometry], margin: float
) -> tuple[AreaOfInterest, Polygon]:
    x0, y0, x1, y1 = shapely.total_bounds(np.asarray(shapes, dtype=object))
    enu = (x0 - margin, y0 - margin, x1 + margin, y1 + margin)
    corners = np.array([[enu[0], enu[1], 0], [enu[2], enu[1], 0], [enu[2], enu[3], 0],
                        [enu[0], enu[3], 0]], dtype=float)  # fmt: skip
    lat, lon, _ = frame.to_geodetic(corners)
    latlon = (float(lat.min()), float(lon.min()), float(lat.max()), float(lon.max()))
    return AreaOfInterest(tuple(float(v) for v in enu), latlon), box(*enu)  # type: ignore[arg-type]


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and check a scenario.

    Parameters
    ----------
    path : str or Path, optional
        A scenario folder, its ``scenario.toml``, or the name of a shipped scenario
        (``"paper-synthetic"``) when no such path exists. None loads the shipped
        default (:func:`default_scenario_dir`).

    Returns
    -------
    Scenario
        In local ENU metres; ``obstacles`` are merged building prisms plus no-fly
        prisms, not inflated.

    Raises
    ------
    ScenarioError
        For any missing, malformed or inconsistent input.
    """
    return load_with_timings(path)[0]


def load_with_timings(path: str | Path | None = None) -> tuple[Scenario, dict[str, float]]:
    """:func:`load_scenario`, also returning seconds spent per stage.

    Stages: ``parse`` (TOML, GeoJSON, OSM file and area assembly), ``convert``
    (projection to ENU, repairs, parts, clipping, heights), ``prisms`` (merging),
    ``validate`` (cross-checks), ``total``.
    """
    clock = time.perf_counter
    t0 = clock()
    toml = _locate(path)
    cfg = read_config(toml)
    fs = read_features(cfg.features)
    raw_osm = read_osm_areas(cfg.osm) if cfg.osm is not None else None
    t1 = clock()

    depot_f = _single_depot(fs)
    target_fs = fs.of("target")
    if not target_fs:
        raise ScenarioError(
            f"{fs.path}: no targets (a mission needs Point features of kind 'target')"
        )
    frame = _frame(cfg, depot_f)
    points = _points_enu(frame, [depot_f, *target_fs])
    zone_fs, nofly_fs, bldg_fs = fs.of("challenging"), fs.of("no_fly"), fs.of("building")
    shapes = _shapes_enu(frame, zone_fs + nofly_fs + bldg_fs)
    zone_shapes = shapes[: len(zone_fs)]
    nofly_shapes = shapes[len(zone_fs) : len(zone_fs) + len(nofly_fs)]
    bldg_shapes = shapes[len(zone_fs) + len(nofly_fs) :]
    # Derived zones do not widen the area of interest: they come from it, and letting them grow it
    # would move the OSM clip (and so the zones) on every re-derivation.
    user_shapes = [
        shp for f, shp in zip(zone_fs, zone_shapes, strict=True) if f.props["origin"] == "user"
    ]
    area, area_box = _area(
        frame,
        [*shapely.points(points[:, :2]), *user_shapes, *nofly_shapes, *bldg_shapes],
        cfg.area_margin,
    )
    check_extent(fs.path, area.enu_bounds)

    warnings: list[str] = []
    buildings: list[Building] = []
    if raw_osm is not None:
        osm = osm_buildings(raw_osm, frame, area_box, cfg.default_building_height)
        warnings.extend(osm.warnings)
        buildings.extend(osm.buildings)
        if not osm.buildings:
            warnings.append(
                f"{raw_osm.path}: no building lies in the area of interest; are the features "
                "in [lon, lat] order and in the same place as the OSM data?"
            )
    for f, shp in zip(bldg_fs, bldg_shapes, strict=True):
        for poly in shapely.get_parts(shp):
            buildings.append(
                Building(
                    poly,
                    f.props["min_height"],
                    f.props["height"],
                    "feature",
                    f"{fs.path.name}#{f.index}",
                )
            )
    t2 = clock()

    building_prisms = merge_buildings(buildings)
    nofly: list[Prism] = []
    for n, (f, shp) in enumerate(zip(nofly_fs, nofly_shapes, strict=True), start=1):
        parts = list(shapely.get_parts(shp))
        for k, poly in enumerate(parts, start=1):
            pid = f.id or f"no_fly-{n}"
            pid = f"{pid}.{k}" if len(parts) > 1 else pid
            nofly.append(Prism(pid, "no_fly", poly, f.props["floor"], f.props["ceiling"],
                               (f"{fs.path.name}#{f.index}",)))  # fmt: skip
    obstacles = (*building_prisms, *nofly)
    t3 = clock()

    depot = Depot(tuple(float(v) for v in points[0]))  # type: ignore[arg-type]
    check_point_clear(fs.path, depot_f.label, depot.position, obstacles)
    zones0 = [
        ChallengingZone(
            f.id,  # type: ignore[arg-type]
            shp,
            f.props["ceiling"],
            f.props["fathers"],
            f.props["floor"],
            origin=f.props["origin"],
        )
        for f, shp in zip(zone_fs, zone_shapes, strict=True)
    ]
    for z, f in zip(zones0, zone_fs, strict=True):
        if z.footprint.covers(shapely.Point(depot.position[:2])) and (
            z.floor <= depot.position[2] <= z.ceiling
        ):
            raise ScenarioError(
                f"{fs.path}: {depot_f.label} lies inside {f.label}; the depot must be where "
                "every UAV has GNSS"
            )
    targets0 = [
        Target(f.id, tuple(float(v) for v in p), f.props["service_time"])  # type: ignore[arg-type]
        for f, p in zip(target_fs, points[1:], strict=True)
    ]
    zone_labels = {z.id: f.label for z, f in zip(zones0, zone_fs, strict=True)}
    check_zones_disjoint(fs.path, zone_labels, zones0)
    labels = [f.label for f in target_fs]
    for label, t in zip(labels, targets0, strict=True):
        check_point_clear(fs.path, label, t.position, obstacles)
    per_target, per_zone = zone_of_targets(fs.path, labels, targets0, zones0)
    targets = tuple(
        Target(t.id, t.position, t.service_time, z)
        for t, z in zip(targets0, per_target, strict=True)
    )
    zones = tuple(
        ChallengingZone(
            z.id, z.footprint, z.ceiling, z.fathers, z.floor, per_zone[z.id], origin=z.origin
        )
        for z in zones0
    )
    warnings += check_zones(fs.path, zone_labels, zones, building_prisms, cfg.fleet.uavs)
    warnings += targets_near_obstacles(
        fs.path, labels, targets, obstacles, cfg.planning.safety_margin
    )
    t4 = clock()

    attributions = [OSM_ATTRIBUTION] if raw_osm is not None else []
    if cfg.attribution and cfg.attribution not in attributions:
        attributions.append(cfg.attribution)
    scenario = Scenario(
        name=cfg.name,
        directory=toml.parent.resolve(),
        frame=frame,
        ground_alt_amsl=cfg.ground_alt_amsl,
        depot=depot,
        targets=targets,
        buildings=tuple(buildings),
        obstacles=obstacles,
        zones=zones,
        fleet=cfg.fleet,
        planning=cfg.planning,
        area=area,
        default_building_height=cfg.default_building_height,
        attribution="; ".join(attributions) or None,
        description=cfg.description,
        warnings=tuple(warnings),
    )
    timings = {"parse": t1 - t0, "convert": t2 - t1, "prisms": t3 - t2, "validate": t4 - t3}
    timings["total"] = clock() - t0
    return scenario, timings
