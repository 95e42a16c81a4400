"""``fleet.json``: what an export folder holds, per UAV, and when things are planned to happen.

Top level: ``format`` ("gcsplan-fleet"), ``version``, ``scenario``, ``origin`` (lat, lon, alt),
``mission_start_utc`` (ISO 8601 or null), the export options (``firmware``, ``alt_frame``,
``sync``, ``tolerance_m``, ``setpoint_rate_hz``, ``speed_model``), ``mission_time_s``,
``attribution`` (when the plan carries one), ``files`` (fleet-wide files), ``idle_uavs`` (UAVs
of the plan with nothing to fly, which get no files), ``zones`` and ``uavs``.

Per UAV: ``id``, ``sysid`` (MAVLink system id, default the id), ``home`` (``lat``, ``lon``,
``alt_amsl``, ``enu``), ``files`` (``plan``, ``waypoints``, ``setpoints``, names relative to the
folder), ``fence`` (the polygons in its ``.plan`` geoFence and the ones left out, with why),
``roles`` (zone id -> role, mode, entry, exit), ``sync_points``, ``takeoff``/``landing``
(altitude, the vertical rate that keeps the planned times, and when a plan that climbs or
descends on a slope is joined or left: null when the plan is vertical there), ``flight_time_s``,
``max_commanded_speed_mps``, ``warnings`` and ``items``: for every item of the upload list (as
uploaded to this firmware: ArduPilot's start with home at seq 0) its ``seq``, ``command``,
``t_arrival`` and ``t_departure`` (s from mission start) and ``label``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcsplan.errors import FormatError, ParameterError
from gcsplan.geodesy import e7_to_deg
from gcsplan.planning.model import FleetPlan
from gcsplan.planning.plan_io import atomic_write_text

from .jsontext import dumps
from .mission import SyncPoint, UavMission

__all__ = [
    "MANIFEST_FORMAT",
    "MANIFEST_VERSION",
    "Manifest",
    "ManifestUav",
    "manifest_document",
    "read_fleet_manifest",
    "read_manifest",
    "write_manifest",
]

MANIFEST_FORMAT = "gcsplan-fleet"
MANIFEST_VERSION = 1


def _uav_entry(
    m: UavMission, files: Mapping[str, str], sysid: int, plan: FleetPlan
) -> dict[str, Any]:
    roles: dict[str, Any] = {}
    for z in plan.zones:
        if z.son == m.uav:
            roles[z.id] = {"role": "son", "mode": None, "entry": z.entry, "exit": z.exit}
        for f in z.fathers:
            if f.uav == m.uav:
                roles[z.id] = {"role": "father", "mode": f.mode, "entry": z.entry, "exit": z.exit}
    takeoff_alt = next(it.z for it in m.items if it.command == 22)
    return {
        "id": m.uav,
        "sysid": sysid,
        "home": {
            "lat": float(e7_to_deg(m.home_e7[0])),
            "lon": float(e7_to_deg(m.home_e7[1])),
            "alt_amsl": m.home_alt_amsl,
            "enu": list(m.home_enu),
        },
        "files": dict(files),
        "fence": {
            "in": "plan",
            "polygons": [{"id": f.id, "kind": f.kind} for f in m.fence if not f.skipped],
            "skipped": [
                {"id": f.id, "kind": f.kind, "reason": f.skipped} for f in m.fence if f.skipped
            ],
        },
        "roles": roles,
        "sync_points": [
            {
                "zone": s.zone,
                "role": s.role,
                "mode": s.mode,
                "entry": s.entry,
                "exit": s.exit,
                "seq": s.seq,
                "arrival": s.arrival,
                "delay_seq": s.delay_seq,
                "delay_until_utc": s.delay_until_utc,
                "release": s.release,
            }
            for s in m.sync_points
        ],
        "takeoff": {
            "altitude_m": takeoff_alt,
            "climb_rate_mps": m.climb_rate,
            "joins_plan_at_s": m.extra.get("follows_plan_from_s"),
        },
        "landing": {
            "descent_rate_mps": m.descent_rate,
            "leaves_plan_at_s": m.extra.get("follows_plan_until_s"),
        },
        "flight_time_s": m.flight_time,
        "max_commanded_speed_mps": m.extra.get("max_commanded_speed"),
        "warnings": list(m.warnings),
        "items": [
            {"seq": it.seq, "command": it.command, "t_arrival": a, "t_departure": d, "label": lb}
            for it, a, d, lb in zip(m.items, m.arrival, m.departure, m.labels, strict=True)
        ],
    }


def manifest_document(
    plan: FleetPlan,
    missions: Sequence[UavMission],
    files: Mapping[int, Mapping[str, str]],
    *,
    tolerance: float,
    setpoint_rate: float,
    start_utc: str | None = None,
    sysids: Mapping[int, int] | None = None,
    fleet_files: Mapping[str, str] | None = None,
    idle: Sequence[int] = (),
) -> dict[str, Any]:
    """The ``fleet.json`` object (see the module docstring)."""
    s = plan.scenario
    first = missions[0] if missions else None
    accel = first.acceleration if first else math.inf
    return {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "scenario": s.name,
        "origin": dict(s.origin),
        "ground_alt_amsl": s.ground_alt_amsl,
        "mission_start_utc": start_utc,
        "firmware": first.firmware if first else None,
        "alt_frame": first.alt_frame if first else None,
        "sync": first.sync if first else None,
        "tolerance_m": tolerance,
        "setpoint_rate_hz": setpoint_rate,
        "speed_model": {
            "acceleration_mps2": None if math.isinf(accel) else accel,
            "stops": "at holds, NAV_DELAYs, the end of the takeoff, before the landing, and "
            "where the plan rests (short holds; always at a son's zone entry and exit)",
            "switch": "a pass-through waypoint ends its leg when the vehicle enters its "
            "acceptance radius (param2); legs are timed from switch to switch",
        },
        "mission_time_s": max((m.flight_time for m in missions), default=0.0),
        "attribution": s.attribution,
        "files": dict(fleet_files or {}),
        "idle_uavs": list(idle),
        "zones": [
            {
                "id": z.id,
                "son": z.son,
                "fathers": [{"uav": f.uav, "mode": f.mode} for f in z.fathers],
                "entry": z.entry,
                "exit": z.exit,
            }
            for z in plan.zones
        ],
        "uavs": [
            _uav_entry(m, files[m.uav], (sysids or {}).get(m.uav, m.uav), plan) for m in missions
        ],
    }


def write_manifest(path: str | os.PathLike[str], doc: Mapping[str, Any]) -> Path:
    """Write ``fleet.json`` atomically; returns the path."""
    p = Path(path)
    atomic_write_text(p, dumps(doc, depth=4, indent=1) + "\n")
    return p


@dataclass(frozen=True)
class ManifestUav:
    """One UAV of a manifest: the fields other tools use, typed."""

    id: int
    sysid: int
    home_lat: float
    home_lon: float
    home_alt_amsl: float
    home_enu: tuple[float, float, float]
    files: Mapping[str, str]
    sync_points: tuple[SyncPoint, ...]
    item_times: tuple[tuple[int, int, float, float, str], ...]
    """``(seq, command, t_arrival, t_departure, label)`` per uploaded item."""
    raw: Mapping[str, Any]


@dataclass(frozen=True)
class Manifest:
    """A read ``fleet.json``: ``document`` is the whole JSON object, ``uavs`` typed entries."""

    path: Path
    document: Mapping[str, Any]
    uavs: tuple[ManifestUav, ...]

    def file(self, uav: int, kind: str) -> Path:
        """Absolute path of a UAV's ``plan``, ``waypoints`` or ``setpoints`` file."""
        for u in self.uavs:
            if u.id == uav:
                return self.path.parent / u.files[kind]
        raise KeyError(uav)


def _req(d: Any, key: str, where: str, kind: type | tuple[type, ...] = object) -> Any:
    if not isinstance(d, Mapping) or key not in d:
        raise FormatError(f"{where}: missing key {key!r}")
    v = d[key]
    if kind is not object and (
        not isinstance(v, kind) or (isinstance(v, bool) and kind in (int, float))
    ):
        raise FormatError(f"{where}: {key!r} has the wrong type ({type(v).__name__})")
    return v


def _num(d: Any, key: str, where: str) -> float:
    return float(_req(d, key, where, (int, float)))


def read_manifest(path: str | os.PathLike[str]) -> Manifest:
    """Read and check ``fleet.json``; FormatError (one line naming file and key) if malformed."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise FormatError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(
            f"{p}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        raise FormatError(f'{p}: not a fleet manifest (no "format": "{MANIFEST_FORMAT}")')
    if doc.get("version") != MANIFEST_VERSION:
        raise FormatError(
            f"{p}: manifest version {doc.get('version')!r} is not supported "
            f"(expected {MANIFEST_VERSION})"
        )
    uavs = []
    for i, u in enumerate(_req(doc, "uavs", str(p), list)):
        w = f"{p}: uavs[{i}]"
        home = _req(u, "home", w, dict)
        files = _req(u, "files", w, dict)
        for kind in ("plan", "waypoints", "setpoints"):
            _req(files, kind, f"{w}.files", str)
        syncs = []
        for j, s in enumerate(_req(u, "sync_points", w, list)):
            ws = f"{w}.sync_points[{j}]"
            syncs.append(
                SyncPoint(
                    zone=str(_req(s, "zone", ws, str)),
                    role=str(_req(s, "role", ws, str)),
                    mode=s.get("mode"),
                    entry=_num(s, "entry", ws),
                    exit=_num(s, "exit", ws),
                    seq=int(_req(s, "seq", ws, int)),
                    arrival=_num(s, "arrival", ws),
                    delay_seq=s.get("delay_seq"),
                    delay_until_utc=s.get("delay_until_utc"),
                    release=s.get("release"),
                )
            )
        times = []
        for j, it in enumerate(_req(u, "items", w, list)):
            wi = f"{w}.items[{j}]"
            times.append(
                (
                    int(_req(it, "seq", wi, int)),
                    int(_req(it, "command", wi, int)),
                    _num(it, "t_arrival", wi),
                    _num(it, "t_departure", wi),
                    str(it.get("label", "")),
                )
            )
        enu = _req(home, "enu", f"{w}.home", list)
        if len(enu) != 3:
            raise FormatError(f"{w}.home: 'enu' must be [x, y, z], got {enu!r}")
        uavs.append(
            ManifestUav(
                id=int(_req(u, "id", w, int)),
                sysid=int(_req(u, "sysid", w, int)),
                home_lat=_num(home, "lat", f"{w}.home"),
                home_lon=_num(home, "lon", f"{w}.home"),
                home_alt_amsl=_num(home, "alt_amsl", f"{w}.home"),
                home_enu=(float(enu[0]), float(enu[1]), float(enu[2])),
                files=files,
                sync_points=tuple(syncs),
                item_times=tuple(times),
                raw=u,
            )
        )
    return Manifest(path=p, document=doc, uavs=tuple(uavs))


def read_fleet_manifest(
    path: str | os.PathLike[str], only: Sequence[int] | None = None
) -> tuple[Manifest, list[ManifestUav]]:
    """The manifest of an export folder (or of its ``fleet.json`` itself), and its UAVs in
    manifest order, only those in ``only`` if given (what ``--uav`` picks).

    Raises
    ------
    FormatError
        No such folder, or a missing or malformed manifest (the message names it).
    ParameterError
        ``only`` names a UAV the manifest does not have.
    """
    p = Path(path)
    if not p.exists():
        raise FormatError(f"{p}: no such export folder (expected a folder with fleet.json)")
    manifest = read_manifest(p / "fleet.json" if p.is_dir() else p)
    ids = [u.id for u in manifest.uavs]
    for uav in only or ():
        if uav not in ids:
            raise ParameterError(f"--uav {uav}: {manifest.path} has UAVs {ids}")
    return manifest, [u for u in manifest.uavs if not only or u.id in only]
