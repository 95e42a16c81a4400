"""Mission Planner waypoint files (``QGC WPL 110``): writer and reader.

Line 1 is ``QGC WPL 110``; then one row per item, 12 tab-separated fields::

    seq  current  frame  command  param1  param2  param3  param4  lat  lon  alt  autocontinue

Row 0 is the home position (frame 0, altitude AMSL, current 1), as Mission Planner writes it,
for every firmware; rows 1.. are the mission. Latitude and longitude have 8 decimals (finer than
degE7, so they convert back exactly); params and altitude are written with 9 significant digits,
which give back the exact float32 MAVLink carries; NaN is ``NaN``. Lines end with LF only:
MAVSDK's importer rejects CR LF.

For an ArduPilot vehicle the rows are the upload list as they stand (home is seq 0); for PX4
the upload list is rows 1.. renumbered from 0 (:func:`upload_items`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from gcsplan.errors import FormatError
from gcsplan.geodesy import deg_to_e7, e7_to_deg
from gcsplan.planning.plan_io import atomic_write_text

from .item_read import wpl_items
from .items import MavFrame, MissionItem, wire_float
from .mission import UavMission, upload_list

__all__ = ["HEADER", "read_wpl", "upload_items", "wpl_rows", "wpl_text", "write_wpl"]

HEADER = "QGC WPL 110"
_GLOBAL_FRAMES = frozenset(
    int(f)
    for f in (
        MavFrame.GLOBAL,
        MavFrame.GLOBAL_RELATIVE_ALT,
        MavFrame.GLOBAL_INT,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
        MavFrame.GLOBAL_TERRAIN_ALT,
    )
)


def _g(v: float) -> str:
    return "NaN" if math.isnan(v) else f"{v:.9g}"


def wpl_rows(mission: UavMission) -> tuple[MissionItem, ...]:
    """The file's rows as items: home at seq 0, then the mission from seq 1."""
    rows = [mission.home, *mission.mission_items]
    return tuple(replace(it, seq=i, current=int(i == 0)) for i, it in enumerate(rows))


def wpl_text(rows: Sequence[MissionItem]) -> str:
    """The file text of rows (row 0 must be home); seq and current come from the row position."""
    lat = np.asarray(e7_to_deg(np.array([it.x for it in rows], dtype=np.int64))).tolist()
    lon = np.asarray(e7_to_deg(np.array([it.y for it in rows], dtype=np.int64))).tolist()
    out = [HEADER]
    for n, (it, la, lo) in enumerate(zip(rows, lat, lon, strict=True)):
        if it.frame in _GLOBAL_FRAMES:
            pos = f"{la:.8f}\t{lo:.8f}"
        else:
            pos = f"{it.x}\t{it.y}"
        out.append(
            f"{n}\t{int(n == 0)}\t{it.frame}\t{it.command}\t{_g(it.param1)}\t{_g(it.param2)}"
            f"\t{_g(it.param3)}\t{_g(it.param4)}\t{pos}\t{_g(it.z)}\t{it.autocontinue}"
        )
    return "\n".join(out) + "\n"


def write_wpl(path: str | os.PathLike[str], mission: UavMission) -> Path:
    """Write one UAV's ``.waypoints`` file atomically; returns the path."""
    p = Path(path)
    atomic_write_text(p, wpl_text([mission.home, *mission.mission_slice]))
    return p


def _int(s: str, where: str, name: str) -> int:
    try:
        return int(s)
    except ValueError:
        raise FormatError(f"{where}: {name} {s!r} is not an integer") from None


def _float(s: str, where: str, name: str) -> float:
    try:
        return float(s)
    except ValueError:
        raise FormatError(f"{where}: {name} {s!r} is not a number") from None


def read_wpl(path: str | os.PathLike[str]) -> tuple[MissionItem, ...]:
    """Read a ``.waypoints`` file into its rows (row 0 is home); FormatError if malformed."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"{p}: cannot read ({exc.strerror})") from None
    if b"\r" in raw:
        at = raw[: raw.index(b"\r")].count(b"\n") + 1
        raise FormatError(
            f"{p}: line {at} ends with CR LF; waypoint files must use LF line ends "
            "(MAVSDK rejects CR LF)"
        )
    try:
        lines = raw.decode("utf-8").split("\n")
    except UnicodeDecodeError:
        raise FormatError(f"{p}: not UTF-8 text") from None
    if lines[0].strip() != HEADER:
        raise FormatError(f"{p}: line 1: expected {HEADER!r}, got {lines[0][:40]!r}")
    data = [line for line in lines[1:] if line.strip() and not line.startswith("#")]
    fast = wpl_items(data, _GLOBAL_FRAMES)
    if fast is not None:
        return fast
    rows: list[MissionItem] = []  # (something unusual: line by line, to say what and where)
    degrees: list[tuple[int, float, float]] = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.startswith("#"):
            continue
        where = f"{p}: line {n}"
        f = line.split("\t")
        if len(f) != 12:
            raise FormatError(f"{where}: expected 12 tab-separated fields, got {len(f)}")
        seq = _int(f[0], where, "seq")
        if seq != len(rows):
            raise FormatError(f"{where}: seq {seq} out of order (expected {len(rows)})")
        frame = _int(f[2], where, "frame")
        lat, lon = _float(f[8], where, "latitude"), _float(f[9], where, "longitude")
        if frame in _GLOBAL_FRAMES:
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise FormatError(f"{where}: position {lat}, {lon} is not a latitude, longitude")
            x, y = -1, -1  # converted below, all rows at once
        else:
            x, y = round(lat), round(lon)
        degrees.append((len(rows), lat, lon))
        rows.append(
            MissionItem(
                seq=seq,
                frame=frame,
                command=_int(f[3], where, "command"),
                current=_int(f[1], where, "current"),
                autocontinue=_int(f[11], where, "autocontinue"),
                param1=wire_float(_float(f[4], where, "param1")),
                param2=wire_float(_float(f[5], where, "param2")),
                param3=wire_float(_float(f[6], where, "param3")),
                param4=wire_float(_float(f[7], where, "param4")),
                x=x,
                y=y,
                z=wire_float(_float(f[10], where, "altitude")),
            )
        )
    if not rows:
        raise FormatError(f"{p}: no rows after the header (row 0 must be the home position)")
    glob = [(k, la, lo) for k, la, lo in degrees if rows[k].frame in _GLOBAL_FRAMES]
    if glob:
        idx, la, lo = zip(*glob, strict=True)
        xs, ys = np.asarray(deg_to_e7(la)).tolist(), np.asarray(deg_to_e7(lo)).tolist()
        for k, x, y in zip(idx, xs, ys, strict=True):
            rows[k] = replace(rows[k], x=x, y=y)
    return tuple(rows)


def upload_items(rows: tuple[MissionItem, ...], firmware: str) -> tuple[MissionItem, ...]:
    """The upload list for ``firmware`` from a file's rows (home row kept only for ArduPilot)."""
    return upload_list(rows[1:], firmware, rows[0])
