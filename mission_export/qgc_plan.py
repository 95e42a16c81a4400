"""QGroundControl ``.plan`` files (JSON): writer and reader.

The layout follows what QGroundControl writes and what its loader and MAVSDK's
``mission_raw.import_qgroundcontrol_mission`` require::

    {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
     "mission": {"version": 2, "firmwareType": 12 | 3, "vehicleType": 2,
                 "cruiseSpeed": ..., "hoverSpeed": ..., "globalPlanAltitudeMode": 1 | 2,
                 "plannedHomePosition": [lat, lon, alt AMSL],
                 "items": [{"type": "SimpleItem", "command": ..., "frame": ...,
                            "params": [p1, p2, p3, p4, lat, lon, alt], "autoContinue": true,
                            "doJumpId": n, "AMSLAltAboveTerrain": null, "Altitude": alt,
                            "AltitudeMode": 1 | 2}, ...]},
     "geoFence": {"version": 2, "polygons": [{"polygon": [[lat, lon], ...],
                  "inclusion": false, "version": 1}, ...], "circles": []},
     "rallyPoints": {"version": 2, "points": []}}

- NaN parameters (no change, e.g. yaw) are written as ``null``, as QGroundControl does.
- ``AltitudeMode``/``Altitude``/``AMSLAltAboveTerrain`` appear only on items with a position
  (QGroundControl's ``specifiesAltitude``); mode 1 is relative to home, 2 is AMSL.
- Home is never an item: it is ``plannedHomePosition``. For ArduPilot (firmwareType 3),
  QGroundControl and MAVSDK insert it as item 0 when they load the file; our reader does the
  same in :meth:`QgcPlan.upload_items`.
- ``doJumpId`` numbers items from 1, QGroundControl's sequence with its home at 0.
- ``rallyPoints`` is written even when empty: MAVSDK refuses a file without it.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcsplan.errors import FormatError
from gcsplan.geodesy import deg_to_e7, e7_to_deg
from gcsplan.planning.plan_io import atomic_write_text

from .item_read import plan_items
from .item_text import plan_item_texts
from .items import MavCmd, MavFrame, MissionItem, MissionType, wire_float
from .jsontext import RawJson, dumps, encode_value
from .mission import FIRMWARE_TYPE, UavMission, home_item, upload_list

__all__ = ["QgcPlan", "plan_document", "plan_text", "read_qgc_plan", "write_qgc_plan"]

VEHICLE_QUADROTOR = 2
_ALT_MODE = {int(MavFrame.GLOBAL_RELATIVE_ALT): 1, int(MavFrame.GLOBAL): 2}
_FIRMWARE_NAME = {v: k for k, v in FIRMWARE_TYPE.items()}
# The items list is at level 2 of the document (top, "mission", "items"), indented by 4.
_ITEM_PAD = " " * 12
_ITEMS_END = " " * 8


@dataclass(frozen=True)
class QgcPlan:
    """What a ``.plan`` file holds, as MAVLink items.

    ``items`` are the mission items without home (seq from 0); ``home`` the planned home
    (lat, lon in degE7, altitude m AMSL); ``fence`` the geofence items (mission_type 1),
    ``rally`` the rally points (mission_type 2); ``firmware`` is ``"px4"``, ``"ardupilot"`` or
    ``None`` for another firmwareType.
    """

    items: tuple[MissionItem, ...]
    home_e7: tuple[int, int]
    home_alt_amsl: float
    firmware_type: int
    vehicle_type: int
    cruise_speed: float
    hover_speed: float
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()

    @property
    def firmware(self) -> str | None:
        """``"px4"``, ``"ardupilot"`` or None."""
        return _FIRMWARE_NAME.get(self.firmware_type)

    def upload_items(self) -> tuple[MissionItem, ...]:
        """The upload list: home as seq 0 for ArduPilot, the items alone for PX4."""
        home = home_item(self.home_e7, self.home_alt_amsl)
        return upload_list(self.items, self.firmware or "px4", home)


def _num(v: float) -> float | None:
    return None if math.isnan(v) else v


def _item_json(it: MissionItem, lat: float, lon: float, jump: int) -> dict[str, Any]:
    """One SimpleItem; ``lat``/``lon`` are its x/y in degrees, ``jump`` its doJumpId."""
    positional = it.has_position and it.frame != MavFrame.MISSION
    x, y = (float(it.x), float(it.y)) if it.frame == MavFrame.MISSION else (lat, lon)
    out: dict[str, Any] = {}
    if positional:
        out["AMSLAltAboveTerrain"] = None
        out["Altitude"] = _num(it.z)
        out["AltitudeMode"] = _ALT_MODE.get(it.frame, 1)
    out["autoContinue"] = bool(it.autocontinue)
    out["command"] = int(it.command)
    out["doJumpId"] = jump
    out["frame"] = int(it.frame)
    out["params"] = [
        _num(it.param1),
        _num(it.param2),
        _num(it.param3),
        _num(it.param4),
        x,
        y,
        _num(it.z),
    ]
    out["type"] = "SimpleItem"
    return out


def _jnum(v: float) -> str:
    """The JSON text of ``_num(v)``: ``null`` for NaN, a float as ``json`` writes it."""
    if v != v:
        return "null"
    if type(v) is float and v - v == 0.0:  # a finite plain float: json writes its repr
        return float.__repr__(v)
    return encode_value(v)  # ints, bools, float subclasses; refuses inf like json


def _item_text(it: MissionItem, lat: float, lon: float, jump: int) -> RawJson:
    """``encode_value(_item_json(it, lat, lon, jump))``, rendered directly (no dict)."""
    mission = it.frame == MavFrame.MISSION
    x, y = (float(it.x), float(it.y)) if mission else (lat, lon)
    z = _jnum(it.z)
    head = ""
    if it.has_position and not mission:
        mode = _ALT_MODE.get(it.frame, 1)
        head = f'"AMSLAltAboveTerrain": null, "Altitude": {z}, "AltitudeMode": {mode}, '
    return RawJson(
        f'{{{head}"autoContinue": {"true" if it.autocontinue else "false"}, '
        f'"command": {int(it.command)}, "doJumpId": {jump}, "frame": {int(it.frame)}, '
        f'"params": [{_jnum(it.param1)}, {_jnum(it.param2)}, {_jnum(it.param3)}, '
        f'{_jnum(it.param4)}, {_jnum(x)}, {_jnum(y)}, {z}], "type": "SimpleItem"}}'
    )


def _degrees(items: tuple[MissionItem, ...]) -> tuple[list[float], list[float]]:
    lat = np.asarray(e7_to_deg(np.array([it.x for it in items], dtype=np.int64))).tolist()
    lon = np.asarray(e7_to_deg(np.array([it.y for it in items], dtype=np.int64))).tolist()
    return lat, lon


def _items_json(items: tuple[MissionItem, ...]) -> list[dict[str, Any]]:
    lat, lon = _degrees(items)
    return [
        _item_json(it, a, b, n)
        for n, (it, a, b) in enumerate(zip(items, lat, lon, strict=True), start=1)
    ]


def _items_text(items: tuple[MissionItem, ...]) -> list[RawJson]:
    """Every item's SimpleItem text, one item at a time (the reference for the fast path)."""
    lat, lon = _degrees(items)
    return [
        _item_text(it, a, b, n)
        for n, (it, a, b) in enumerate(zip(items, lat, lon, strict=True), start=1)
    ]


def _items_block(items: tuple[MissionItem, ...]) -> RawJson:
    """The ``mission.items`` list as written at its place in the file (indent 4, level 2).

    Exactly what :func:`dumps` makes of :func:`_items_text`; the items are rendered a column
    at a time where their field types allow (:func:`plan_item_texts`).
    """
    if not items:
        return RawJson("[]")
    lat, lon = _degrees(items)
    fast = plan_item_texts(items, lat, lon)
    texts: list[str] = list(_items_text(items)) if fast is None else fast
    return RawJson("[\n" + _ITEM_PAD + (",\n" + _ITEM_PAD).join(texts) + "\n" + _ITEMS_END + "]")


def _polygons(fence: tuple[MissionItem, ...]) -> list[dict[str, Any]]:
    polys: list[dict[str, Any]] = []
    i = 0
    while i < len(fence):
        n = int(fence[i].param1)
        ring = fence[i : i + n]
        inclusion = fence[i].command == MavCmd.FENCE_POLYGON_VERTEX_INCLUSION
        polys.append(
            {
                "inclusion": inclusion,
                "polygon": [[float(e7_to_deg(v.x)), float(e7_to_deg(v.y))] for v in ring],
                "version": 1,
            }
        )
        i += max(n, 1)
    return polys


def plan_document(mission: UavMission, hover_speed: float | None = None) -> dict[str, Any]:
    """The ``.plan`` JSON object of one UAV's mission."""
    return _document(mission, hover_speed, _items_json(mission.mission_slice))


def plan_text(mission: UavMission, hover_speed: float | None = None) -> str:
    """The ``.plan`` file text of one UAV's mission: :func:`plan_document` as written.

    The items are rendered straight to JSON text (the same text the encoder gives for
    their objects), which is most of the work for a long mission.
    """
    doc = _document(mission, hover_speed, _items_block(mission.mission_slice))
    return dumps(doc, depth=3) + "\n"


def _document(mission: UavMission, hover_speed: float | None, items: Any) -> dict[str, Any]:
    alt_mode = 1 if mission.alt_frame == "relative" else 2
    speed = mission.cruise_speed
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": _polygons(mission.fence_items), "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": speed,
            "firmwareType": FIRMWARE_TYPE[mission.firmware],
            "globalPlanAltitudeMode": alt_mode,
            "hoverSpeed": speed if hover_speed is None else hover_speed,
            "items": items,
            "plannedHomePosition": [
                float(e7_to_deg(mission.home_e7[0])),
                float(e7_to_deg(mission.home_e7[1])),
                mission.home_alt_amsl,
            ],
            "vehicleType": VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def write_qgc_plan(path: str | os.PathLike[str], mission: UavMission) -> Path:
    """Write one UAV's ``.plan`` atomically; returns the path."""
    p = Path(path)
    atomic_write_text(p, plan_text(mission))
    return p


# ----------------------------------------------------------------------------- reader


def _get(d: Any, key: str, where: str, kind: type | tuple[type, ...]) -> Any:
    if not isinstance(d, dict) or key not in d:
        raise FormatError(f"{where}: missing key {key!r}")
    v = d[key]
    if not isinstance(v, kind) or (isinstance(v, bool) and kind is not bool):
        raise FormatError(f"{where}: {key!r} has the wrong type ({type(v).__name__})")
    return v


def _version(d: Any, where: str, expected: int) -> None:
    v = _get(d, "version", where, int)
    if v != expected:
        raise FormatError(f"{where}: version {v} is not supported (expected {expected})")


def _float(v: Any, where: str) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise FormatError(f"{where}: expected a number or null, got {v!r}")
    return wire_float(float(v))


def _read_item(d: Any, idx: int, src: str) -> MissionItem:
    where = f"{src}: mission.items[{idx}]"
    kind = _get(d, "type", where, str)
    if kind != "SimpleItem":
        raise FormatError(f"{where}: item type {kind!r} is not supported (only SimpleItem)")
    params = _get(d, "params", where, list)
    if len(params) != 7:
        raise FormatError(f"{where}: 'params' must hold 7 values, got {len(params)}")
    frame = _get(d, "frame", where, int)
    p = [_float(v, f"{where}.params[{i}]") for i, v in enumerate(params[:4])]
    for i in (4, 5):
        if params[i] is not None and (
            isinstance(params[i], bool) or not isinstance(params[i], int | float)
        ):
            raise FormatError(f"{where}.params[{i}]: expected a number, got {params[i]!r}")
    lat = 0.0 if params[4] is None else float(params[4])
    lon = 0.0 if params[5] is None else float(params[5])
    if frame == MavFrame.MISSION:
        x, y = round(lat), round(lon)
    else:
        x, y = int(deg_to_e7(lat)), int(deg_to_e7(lon))
    return MissionItem(
        seq=idx,
        frame=frame,
        command=_get(d, "command", where, int),
        current=int(idx == 0),
        autocontinue=int(_get(d, "autoContinue", where, bool)),
        param1=p[0],
        param2=p[1],
        param3=p[2],
        param4=p[3],
        x=x,
        y=y,
        z=_float(params[6], f"{where}.params[6]"),
    )


def _read_fence(geo: Any, src: str) -> tuple[MissionItem, ...]:
    where = f"{src}: geoFence"
    _version(geo, where, 2)
    out: list[MissionItem] = []
    for i, poly in enumerate(_get(geo, "polygons", where, list)):
        w = f"{where}.polygons[{i}]"
        ring = _get(poly, "polygon", w, list)
        inclusion = poly.get("inclusion", True) if isinstance(poly, dict) else True
        cmd = (
            MavCmd.FENCE_POLYGON_VERTEX_INCLUSION
            if inclusion
            else MavCmd.FENCE_POLYGON_VERTEX_EXCLUSION
        )
        for j, v in enumerate(ring):
            if not (
                isinstance(v, list)
                and len(v) >= 2
                and all(isinstance(c, int | float) for c in v[:2])
            ):
                raise FormatError(f"{w}.polygon[{j}]: expected [lat, lon], got {v!r}")
            out.append(
                MissionItem(
                    seq=len(out),
                    frame=int(MavFrame.GLOBAL),
                    command=int(cmd),
                    autocontinue=0,
                    param1=float(len(ring)),
                    x=int(deg_to_e7(v[0])),
                    y=int(deg_to_e7(v[1])),
                    mission_type=int(MissionType.FENCE),
                )
            )
    for i, circ in enumerate(_get(geo, "circles", where, list)):
        w = f"{where}.circles[{i}]"
        c = _get(circ, "circle", w, dict)
        center = _get(c, "center", w, list)
        radius = _get(c, "radius", w, (int, float))
        inclusion = bool(circ.get("inclusion", True))
        cmd = MavCmd.FENCE_CIRCLE_INCLUSION if inclusion else MavCmd.FENCE_CIRCLE_EXCLUSION
        out.append(
            MissionItem(
                seq=len(out),
                frame=int(MavFrame.GLOBAL),
                command=int(cmd),
                autocontinue=0,
                param1=wire_float(radius),
                x=int(deg_to_e7(center[0])),
                y=int(deg_to_e7(center[1])),
                mission_type=int(MissionType.FENCE),
            )
        )
    return tuple(out)


def _read_rally(rally: Any, src: str) -> tuple[MissionItem, ...]:
    where = f"{src}: rallyPoints"
    _version(rally, where, 2)
    out = []
    for i, pt in enumerate(_get(rally, "points", where, list)):
        if not (isinstance(pt, list) and len(pt) == 3):
            raise FormatError(f"{where}.points[{i}]: expected [lat, lon, alt], got {pt!r}")
        out.append(
            MissionItem(
                seq=i,
                frame=int(MavFrame.GLOBAL_RELATIVE_ALT),
                command=int(MavCmd.NAV_RALLY_POINT),
                autocontinue=0,
                x=int(deg_to_e7(pt[0])),
                y=int(deg_to_e7(pt[1])),
                z=wire_float(pt[2]),
                mission_type=int(MissionType.RALLY),
            )
        )
    return tuple(out)


def read_qgc_plan(path: str | os.PathLike[str]) -> QgcPlan:
    """Read a ``.plan`` file; FormatError (one line naming the file and the item) if malformed."""
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise FormatError(f"{src}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise FormatError(f"{src}: not UTF-8 text") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(
            f"{src}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    if not isinstance(doc, dict):
        raise FormatError(f"{src}: expected a JSON object at the top")
    if doc.get("fileType") != "Plan":
        raise FormatError(f"{src}: fileType is {doc.get('fileType')!r}, expected 'Plan'")
    _version(doc, src, 1)
    for block in ("mission", "geoFence", "rallyPoints"):
        _get(doc, block, src, dict)
    mission = doc["mission"]
    wm = f"{src}: mission"
    _version(mission, wm, 2)
    home = _get(mission, "plannedHomePosition", wm, list)
    if len(home) != 3 or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in home
    ):
        raise FormatError(f"{wm}: plannedHomePosition must be [lat, lon, alt], got {home!r}")
    raw = _get(mission, "items", wm, list)
    items = plan_items(raw)
    if items is None:  # (something unusual: item by item, which says what is wrong where)
        items = tuple(_read_item(d, i, src) for i, d in enumerate(raw))
    return QgcPlan(
        items=items,
        home_e7=(int(deg_to_e7(home[0])), int(deg_to_e7(home[1]))),
        home_alt_amsl=wire_float(home[2]),
        firmware_type=_get(mission, "firmwareType", wm, int),
        vehicle_type=int(mission.get("vehicleType", VEHICLE_QUADROTOR)),
        cruise_speed=float(mission.get("cruiseSpeed", math.nan)),
        hover_speed=float(mission.get("hoverSpeed", math.nan)),
        fence=_read_fence(doc["geoFence"], src),
        rally=_read_rally(doc["rallyPoints"], src),
    )
