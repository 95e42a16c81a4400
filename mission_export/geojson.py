"""``routes.geojson``: trajectories, mission waypoints, zones and obstacles, to open in a GIS.

An RFC 7946 FeatureCollection in WGS84 longitude, latitude (2-D positions: RFC 7946 heights are
above the ellipsoid, ours are above ground or sea level, so heights go in properties instead).
Every feature has a ``layer`` property:

- ``trajectory``: one LineString per UAV, the planned polynomial sampled every ``dt`` seconds;
- ``mission``: one LineString per UAV through its mission waypoints (the legs it flies);
- ``waypoint``: one Point per positioned mission item with ``uav``, ``seq``, ``command``,
  ``label``, ``alt_m`` (in the mission's altitude frame, see ``alt_frame``), ``hold_s``,
  ``t_arrival`` and ``t_departure``;
- ``zone``: challenging zones (``floor_m``, ``ceiling_m``, ``son``, ``fathers``, ``entry``,
  ``exit``); ``obstacle``: buildings and no-fly zones (``kind``, ``floor_m``, ``ceiling_m``);
- ``target``: the targets, with their height above ground ``height_m``.

When the plan carries an attribution (OpenStreetMap data: "© OpenStreetMap contributors"), the
collection has an ``attribution`` member and every feature an ``attribution`` property.
"""

from __future__ import annotations

import gc
import json
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from gcsplan.errors import FormatError
from gcsplan.geodesy import LocalFrame, e7_to_deg
from gcsplan.planning.model import FleetPlan
from gcsplan.planning.plan_io import atomic_write_text

from .items import POSITION_COMMANDS
from .jsontext import dumps
from .mission import UavMission

__all__ = ["read_routes", "routes_document", "write_routes"]

_DECIMALS = 8
_GEOMETRIES = {"Point", "LineString", "Polygon"}


def _lonlat(frame: LocalFrame, xyz: np.ndarray) -> list[list[float]]:
    lat, lon, _ = frame.to_geodetic(np.atleast_2d(xyz))
    pairs = np.column_stack([np.atleast_1d(lon), np.atleast_1d(lat)])
    out: list[list[float]] = np.round(pairs, _DECIMALS).tolist()
    return out


def _ring(frame: LocalFrame, coords: Sequence[tuple[float, float]]) -> list[list[float]]:
    ring = np.asarray(coords, dtype=float)
    pts = _lonlat(frame, np.column_stack([ring, np.zeros(len(ring))]))
    if pts[0] != pts[-1]:
        pts.append(pts[0])
    return pts


def _feature(
    geometry: dict[str, Any], props: dict[str, Any], attribution: str | None
) -> dict[str, Any]:
    if attribution:
        props = {**props, "attribution": attribution}
    return {"type": "Feature", "geometry": geometry, "properties": props}


def _waypoints(m: UavMission) -> list[tuple[list[float], int]]:
    """``([lon, lat], item index)`` of every positioned item (not ArduPilot's home item)."""
    items = m.items
    keep = np.array([it.command in POSITION_COMMANDS for it in items], dtype=bool)
    if m.has_home_item and len(keep):
        keep[0] = False
    idx = np.flatnonzero(keep)
    x = np.array([items[k].x for k in idx.tolist()], dtype=np.int64)
    y = np.array([items[k].y for k in idx.tolist()], dtype=np.int64)
    lat = np.round(np.asarray(e7_to_deg(x), dtype=float), _DECIMALS)
    lon = np.round(np.asarray(e7_to_deg(y), dtype=float), _DECIMALS)
    coords: list[list[float]] = np.column_stack([lon, lat]).tolist()
    return list(zip(coords, idx.tolist(), strict=True))


def _waypoint_features(
    m: UavMission, points: list[tuple[list[float], int]], attribution: str | None
) -> list[dict[str, Any]]:
    """The ``waypoint`` Point features of one mission (see the module docstring)."""
    items, labels, arrival, departure = m.items, m.labels, m.arrival, m.departure
    uav, frame = m.uav, m.alt_frame
    feats = []
    for c, k in points:
        it = items[k]
        props = {
            "layer": "waypoint",
            "uav": uav,
            "seq": it.seq,
            "command": it.command,
            "label": labels[k],
            "alt_m": it.z,
            "alt_frame": frame,
            "hold_s": it.param1 if it.command == 16 else 0.0,
            "t_arrival": arrival[k],
            "t_departure": departure[k],
        }
        if attribution:
            props["attribution"] = attribution
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": c},
                "properties": props,
            }
        )
    return feats


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector while a large acyclic document is built.

    The document holds tens of thousands of small dicts and lists (a 20-UAV export: ~13k
    waypoint features and ~65k coordinate pairs); making them sets off a run of collections,
    several of them over every live object of the process, which free nothing here (the
    document has no reference cycles) and cost about as much as building it. Reference
    counting still frees everything as usual; the collector's previous state is restored.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def routes_document(
    plan: FleetPlan, missions: Sequence[UavMission], dt: float = 0.5
) -> dict[str, Any]:
    """The FeatureCollection of the module docstring."""
    with _collector_paused():
        return _routes_document(plan, missions, dt)


def _routes_document(plan: FleetPlan, missions: Sequence[UavMission], dt: float) -> dict[str, Any]:
    s = plan.scenario
    frame = s.frame
    attr = s.attribution
    feats: list[dict[str, Any]] = []
    for u in plan.uavs:
        if u.trajectory is None:
            continue
        _, p = u.trajectory.sample(dt)
        feats.append(
            _feature(
                {"type": "LineString", "coordinates": _lonlat(frame, p)},
                {"layer": "trajectory", "uav": u.id, "flight_time_s": u.trajectory.end_time},
                attr,
            )
        )
    for m in missions:
        points = _waypoints(m)
        feats += _waypoint_features(m, points, attr)
        feats.append(
            _feature(
                {"type": "LineString", "coordinates": [c for c, _ in points]},
                {"layer": "mission", "uav": m.uav, "items": len(m.items)},
                attr,
            )
        )
    zplans = {z.id: z for z in plan.zones}
    for z in s.zones:
        zp = zplans.get(z.id)
        props = {
            "layer": "zone",
            "id": z.id,
            "floor_m": z.floor,
            "ceiling_m": z.ceiling,
            "son": zp.son if zp else None,
            "fathers": list(zp.father_ids) if zp else [],
            "entry": zp.entry if zp else None,
            "exit": zp.exit if zp else None,
            "targets": list(z.target_ids),
        }
        feats.append(
            _feature({"type": "Polygon", "coordinates": [_ring(frame, z.footprint)]}, props, attr)
        )
    for o in s.obstacles:
        rings = [_ring(frame, o.footprint), *(_ring(frame, h) for h in o.holes)]
        props = {
            "layer": "obstacle",
            "id": o.id,
            "kind": o.kind,
            "floor_m": o.floor,
            "ceiling_m": o.ceiling,
        }
        feats.append(_feature({"type": "Polygon", "coordinates": rings}, props, attr))
    for tid, tp in s.targets.items():
        feats.append(
            _feature(
                {"type": "Point", "coordinates": _lonlat(frame, np.array(tp))[0]},
                {"layer": "target", "id": tid, "height_m": tp[2]},
                attr,
            )
        )
    doc: dict[str, Any] = {"type": "FeatureCollection", "name": s.name}
    if attr:
        doc["attribution"] = attr
    doc["features"] = feats
    return doc


def write_routes(path: str | os.PathLike[str], doc: dict[str, Any]) -> Path:
    """Write the collection atomically; returns the path."""
    p = Path(path)
    atomic_write_text(p, dumps(doc, depth=2, indent=1) + "\n")
    return p


def _check_position(c: Any, where: str) -> None:
    if not (isinstance(c, list) and len(c) >= 2 and all(isinstance(v, int | float) for v in c)):
        raise FormatError(f"{where}: expected [lon, lat], got {c!r}")
    if not (-180 <= c[0] <= 180 and -90 <= c[1] <= 90):
        raise FormatError(f"{where}: {c!r} is not a longitude, latitude")


def read_routes(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and check a routes file; returns the FeatureCollection; FormatError if malformed."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise FormatError(f"{p}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise FormatError(
            f"{p}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise FormatError(f"{p}: not a GeoJSON FeatureCollection")
    feats = doc.get("features")
    if not isinstance(feats, list):
        raise FormatError(f"{p}: missing key 'features'")
    for i, f in enumerate(feats):
        w = f"{p}: features[{i}]"
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise FormatError(f"{w}: not a Feature")
        g = f.get("geometry")
        if not isinstance(g, dict) or g.get("type") not in _GEOMETRIES:
            raise FormatError(f"{w}: geometry must be one of {sorted(_GEOMETRIES)}")
        if not isinstance(f.get("properties"), dict) or "layer" not in f["properties"]:
            raise FormatError(f"{w}: properties need a 'layer'")
        c = g.get("coordinates")
        if g["type"] == "Point":
            _check_position(c, f"{w}.geometry")
        elif g["type"] == "LineString":
            if not isinstance(c, list):
                raise FormatError(f"{w}.geometry: coordinates must be a list")
            for j, q in enumerate(c):
                _check_position(q, f"{w}.geometry.coordinates[{j}]")
        else:
            if not isinstance(c, list) or not c:
                raise FormatError(f"{w}.geometry: a Polygon needs at least one ring")
            for j, ring in enumerate(c):
                if not isinstance(ring, list) or len(ring) < 4 or ring[0] != ring[-1]:
                    raise FormatError(f"{w}.geometry: ring {j} must be closed with >= 4 positions")
                for q in ring:
                    _check_position(q, f"{w}.geometry.coordinates[{j}]")
    return doc
