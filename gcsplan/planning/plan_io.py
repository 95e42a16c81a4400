"""FleetPlan <-> JSON, exactly.

Floats are written with Python's shortest round-trip representation, so
``load_plan(save_plan(p))`` gives back the same numbers bit for bit. The JSON
keys are a contract other tools rely on (README, "Plan JSON").
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError
from .model import (
    FatherRole,
    FleetPlan,
    ObstacleSummary,
    ScenarioSummary,
    Trajectory,
    UavPlan,
    Waypoint,
    ZonePlan,
    ZoneSummary,
)

__all__ = [
    "PLAN_FORMAT_VERSION",
    "atomic_write_text",
    "load_plan",
    "plan_from_dict",
    "plan_to_dict",
    "save_plan",
]

PLAN_FORMAT_VERSION = 1
_AXES = ("x", "y", "z")


def _ring(coords: Any) -> list[list[float]]:
    return [[float(x), float(y)] for x, y in coords]


def _trajectory_to_dict(tr: Trajectory) -> dict[str, Any]:
    return {
        "start_time": tr.start_time,
        "segment_times": tr.segment_times.tolist(),
        "coefficients": {ax: tr.coefficients[i].tolist() for i, ax in enumerate(_AXES)},
    }


def plan_to_dict(plan: FleetPlan) -> dict[str, Any]:
    """The JSON-ready dictionary of a plan (see README, "Plan JSON")."""
    s = plan.scenario
    return {
        "format": "gcsplan-plan",
        "version": PLAN_FORMAT_VERSION,
        "scenario": {
            "name": s.name,
            "origin": dict(s.origin),
            "ground_alt_amsl": s.ground_alt_amsl,
            "depot": list(s.depot),
            "targets": {k: list(v) for k, v in s.targets.items()},
            "obstacles": [
                {
                    "id": o.id,
                    "kind": o.kind,
                    "footprint": _ring(o.footprint),
                    "holes": [_ring(h) for h in o.holes],
                    "floor": o.floor,
                    "ceiling": o.ceiling,
                }
                for o in s.obstacles
            ],
            "zones": [
                {
                    "id": z.id,
                    "footprint": _ring(z.footprint),
                    "floor": z.floor,
                    "ceiling": z.ceiling,
                    "fathers_needed": z.fathers_needed,
                    "target_ids": list(z.target_ids),
                }
                for z in s.zones
            ],
            "cruise_speed": s.cruise_speed,
            "challenging_speed": s.challenging_speed,
            "max_acceleration": s.max_acceleration,
            "safety_margin": s.safety_margin,
            "attribution": s.attribution,
        },
        "uavs": [
            {
                "id": u.id,
                "home": list(u.home),
                "waypoints": [
                    {
                        "kind": w.kind,
                        "id": w.id,
                        "enu": list(w.enu),
                        "arrival": w.arrival,
                        "departure": w.departure,
                        "stop": w.stop,
                        "zone": w.zone,
                    }
                    for w in u.waypoints
                ],
                "targets": list(u.target_ids),
                "path_length": u.path_length,
                "flight_time": u.flight_time,
                "max_speed": u.max_speed,
                "max_acceleration": u.max_acceleration,
                "trajectory": None if u.trajectory is None else _trajectory_to_dict(u.trajectory),
            }
            for u in plan.uavs
        ],
        "zones": [
            {
                "id": z.id,
                "son": z.son,
                "fathers": list(z.father_ids),
                "father_points": [
                    {"uav": f.uav, "point": list(f.point), "face": f.face, "mode": f.mode}
                    for f in z.fathers
                ],
                "entry": z.entry,
                "exit": z.exit,
            }
            for z in plan.zones
        ],
        "mission_time": plan.mission_time,
        "min_separation": plan.min_separation,
        "timings": dict(plan.timings),
        "metrics": dict(plan.metrics),
    }


def _clean(obj: Any) -> Any:
    """Refuse NaN/inf (JSON has none) and turn numpy scalars into Python numbers."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError("plan holds a non-finite number")
    return obj


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (no half-written file)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_plan(plan: FleetPlan, path: str | os.PathLike[str]) -> Path:
    """Write the plan as JSON at ``path`` atomically; returns the path."""
    p = Path(path)
    text = json.dumps(_clean(plan_to_dict(plan)), indent=1, allow_nan=False)
    atomic_write_text(p, text + "\n")
    return p


def _req(d: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(d, Mapping) or key not in d:
        raise FormatError(f"{where}: missing key {key!r}")
    return d[key]


def _point(v: Any, where: str) -> tuple[float, float, float]:
    if not isinstance(v, list) or len(v) != 3 or not all(isinstance(c, int | float) for c in v):
        raise FormatError(f"{where}: expected [x, y, z] metres, got {v!r}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _ring_in(v: Any, where: str) -> tuple[tuple[float, float], ...]:
    try:
        return tuple((float(x), float(y)) for x, y in v)
    except (TypeError, ValueError):
        raise FormatError(f"{where}: expected a ring of [x, y] pairs") from None


def _trajectory_from(d: Mapping[str, Any], where: str) -> Trajectory:
    coefs = _req(d, "coefficients", where)
    try:
        arr = np.array([coefs[ax] for ax in _AXES], dtype=float)
        return Trajectory(
            start_time=float(_req(d, "start_time", where)),
            segment_times=np.array(_req(d, "segment_times", where), dtype=float),
            coefficients=arr,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise FormatError(f"{where}: bad trajectory ({exc})") from None


def plan_from_dict(d: Mapping[str, Any], source: str = "plan") -> FleetPlan:
    """Rebuild a FleetPlan from :func:`plan_to_dict` output; FormatError names what is wrong."""
    if not isinstance(d, Mapping) or d.get("format") != "gcsplan-plan":
        raise FormatError(f'{source}: not a gcsplan plan (no "format": "gcsplan-plan")')
    if d.get("version") != PLAN_FORMAT_VERSION:
        raise FormatError(
            f"{source}: plan format version {d.get('version')!r} is not supported "
            f"(expected {PLAN_FORMAT_VERSION})"
        )
    sd = _req(d, "scenario", source)
    w = f"{source}: scenario"
    scenario = ScenarioSummary(
        name=str(_req(sd, "name", w)),
        origin={
            k: float(_req(_req(sd, "origin", w), k, f"{w}.origin")) for k in ("lat", "lon", "alt")
        },
        ground_alt_amsl=float(_req(sd, "ground_alt_amsl", w)),
        depot=_point(_req(sd, "depot", w), f"{w}.depot"),
        targets={str(k): _point(v, f"{w}.targets.{k}") for k, v in _req(sd, "targets", w).items()},
        obstacles=tuple(
            ObstacleSummary(
                id=str(_req(o, "id", f"{w}.obstacles[{i}]")),
                kind=_req(o, "kind", f"{w}.obstacles[{i}]"),
                footprint=_ring_in(
                    _req(o, "footprint", f"{w}.obstacles[{i}]"), f"{w}.obstacles[{i}]"
                ),
                holes=tuple(_ring_in(h, f"{w}.obstacles[{i}].holes") for h in o.get("holes", [])),
                floor=float(_req(o, "floor", f"{w}.obstacles[{i}]")),
                ceiling=float(_req(o, "ceiling", f"{w}.obstacles[{i}]")),
            )
            for i, o in enumerate(_req(sd, "obstacles", w))
        ),
        zones=tuple(
            ZoneSummary(
                id=str(_req(z, "id", f"{w}.zones[{i}]")),
                footprint=_ring_in(_req(z, "footprint", f"{w}.zones[{i}]"), f"{w}.zones[{i}]"),
                floor=float(_req(z, "floor", f"{w}.zones[{i}]")),
                ceiling=float(_req(z, "ceiling", f"{w}.zones[{i}]")),
                fathers_needed=int(_req(z, "fathers_needed", f"{w}.zones[{i}]")),
                target_ids=tuple(str(t) for t in _req(z, "target_ids", f"{w}.zones[{i}]")),
            )
            for i, z in enumerate(_req(sd, "zones", w))
        ),
        cruise_speed=float(_req(sd, "cruise_speed", w)),
        challenging_speed=float(_req(sd, "challenging_speed", w)),
        max_acceleration=float(_req(sd, "max_acceleration", w)),
        safety_margin=float(_req(sd, "safety_margin", w)),
        attribution=sd.get("attribution"),
    )
    uavs = []
    for i, ud in enumerate(_req(d, "uavs", source)):
        wu = f"{source}: uavs[{i}]"
        wps = []
        for j, wd in enumerate(_req(ud, "waypoints", wu)):
            ww = f"{wu}.waypoints[{j}]"
            wps.append(
                Waypoint(
                    kind=_req(wd, "kind", ww),
                    id=wd.get("id"),
                    enu=_point(_req(wd, "enu", ww), ww),
                    arrival=float(_req(wd, "arrival", ww)),
                    departure=float(_req(wd, "departure", ww)),
                    stop=bool(wd.get("stop", False)),
                    zone=wd.get("zone"),
                )
            )
        tr = ud.get("trajectory")
        uavs.append(
            UavPlan(
                id=int(_req(ud, "id", wu)),
                waypoints=tuple(wps),
                path_length=float(_req(ud, "path_length", wu)),
                flight_time=float(_req(ud, "flight_time", wu)),
                home=_point(_req(ud, "home", wu), f"{wu}.home"),
                trajectory=None if tr is None else _trajectory_from(tr, f"{wu}.trajectory"),
                max_speed=ud.get("max_speed"),
                max_acceleration=ud.get("max_acceleration"),
            )
        )
    zones = []
    for i, zd in enumerate(_req(d, "zones", source)):
        wz = f"{source}: zones[{i}]"
        zones.append(
            ZonePlan(
                id=str(_req(zd, "id", wz)),
                son=zd.get("son"),
                fathers=tuple(
                    FatherRole(
                        uav=int(_req(f, "uav", wz)),
                        point=_point(_req(f, "point", wz), f"{wz}.father_points"),
                        face=str(_req(f, "face", wz)),
                        mode=_req(f, "mode", wz),
                    )
                    for f in zd.get("father_points", [])
                ),
                entry=zd.get("entry"),
                exit=zd.get("exit"),
            )
        )
    return FleetPlan(
        scenario=scenario,
        uavs=tuple(uavs),
        zones=tuple(zones),
        mission_time=float(_req(d, "mission_time", source)),
        min_separation=d.get("min_separation"),
        timings={str(k): float(v) for k, v in d.get("timings", {}).items()},
        metrics=dict(d.get("metrics", {})),
    )


def load_plan(path: str | os.PathLike[str]) -> FleetPlan:
    """Read a plan JSON file; FormatError (one line naming the file) if it is not one."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise FormatError(f"{p}: cannot read plan ({exc.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(
            f"{p}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    return plan_from_dict(data, str(p))
