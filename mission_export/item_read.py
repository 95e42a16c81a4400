"""Mission items read from file fields a column at a time (``.plan`` and ``.waypoints``).

The readers in :mod:`mission_export.qgc_plan` and :mod:`mission_export.wpl` check every field
of every item and say exactly what is wrong where. For a well-formed file those checks can be
made on whole columns (one ``set(map(type, ...))`` instead of a call per value) and the
numbers converted with numpy. The functions here do that and return None as soon as anything
is unusual; the per-item reader then reads the file (and finds the error) as before. They give
the items the per-item readers give (the tests compare them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import itemgetter
from typing import Any

import numpy as np

from gcsplan.geodesy import deg_to_e7

from .items import MavFrame, MissionItem, wire_floats

__all__ = ["plan_items", "wpl_items"]

_PLAN_FIELDS = itemgetter("type", "params", "frame", "command", "autoContinue")
_NUMBER = {float, int}
_MISSION = int(MavFrame.MISSION)


def _build(
    frame: Sequence[int],
    command: Sequence[int],
    current: Sequence[int],
    autocontinue: Sequence[int],
    params: list[list[float]],
    lat: list[float],
    lon: list[float],
    z: list[float],
    global_rows: Sequence[bool],
) -> tuple[MissionItem, ...]:
    """Items from columns; x, y from degrees (degE7 where ``global_rows``, else rounded)."""
    is_global = np.asarray(global_rows, dtype=bool)
    glob = np.flatnonzero(is_global)
    x = [0] * len(lat)
    y = [0] * len(lon)
    for i in np.flatnonzero(~is_global).tolist():
        x[i], y[i] = round(lat[i]), round(lon[i])
    if len(glob):
        pick = glob.tolist()
        xs = np.atleast_1d(deg_to_e7([lat[i] for i in pick])).tolist()
        ys = np.atleast_1d(deg_to_e7([lon[i] for i in pick])).tolist()
        for i, a, b in zip(pick, xs, ys, strict=True):
            x[i], y[i] = a, b
    p1, p2, p3, p4 = params
    of = MissionItem.of
    return tuple(
        of(i, *row)
        for i, row in enumerate(
            zip(frame, command, current, autocontinue, p1, p2, p3, p4, x, y, z, strict=True)
        )
    )


def plan_items(raw: list[Any]) -> tuple[MissionItem, ...] | None:
    """The items of a ``.plan`` ``mission.items`` list, or None to read them one by one."""
    n = len(raw)
    if n == 0 or set(map(type, raw)) != {dict}:
        return None
    try:
        kind, params, frame, command, auto = zip(*map(_PLAN_FIELDS, raw), strict=True)
    except KeyError:
        return None
    if set(kind) != {"SimpleItem"} or set(map(type, params)) != {list}:
        return None
    if set(map(len, params)) != {7}:
        return None
    if set(map(type, frame)) != {int} or set(map(type, command)) != {int}:
        return None
    if set(map(type, auto)) != {bool}:
        return None
    columns = list(zip(*params, strict=True))
    for j, col in enumerate(columns):
        allowed = _NUMBER | {type(None)}
        if not set(map(type, col)) <= allowed:
            return None
        if j in (4, 5) and None in col:
            return None  # (None lat/lon is read as 0.0 item by item: rare, left to that)
    try:
        values = np.array(
            [[math.nan if v is None else v for v in columns[j]] for j in (0, 1, 2, 3, 6)],
            dtype=np.float64,
        )
        lat = np.array(columns[4], dtype=np.float64).tolist()
        lon = np.array(columns[5], dtype=np.float64).tolist()
    except (OverflowError, TypeError, ValueError):
        return None
    wired = wire_floats(values.ravel())
    p = [wired[j * n : (j + 1) * n] for j in range(5)]
    current = [0] * n
    current[0] = 1
    return _build(
        frame,
        command,
        current,
        [int(a) for a in auto],
        p[:4],
        lat,
        lon,
        p[4],
        [f != _MISSION for f in frame],
    )


def wpl_items(
    lines: Sequence[str], global_frames: frozenset[int]
) -> tuple[MissionItem, ...] | None:
    """The rows of a ``.waypoints`` file's lines after the header, or None to read them one by one.

    ``lines`` must be the data lines only (no blank or comment lines).
    """
    n = len(lines)
    if n == 0:
        return None
    fields = [line.split("\t") for line in lines]
    if set(map(len, fields)) != {12}:
        return None
    cols = list(zip(*fields, strict=True))
    try:
        seq, current, frame, command, autocontinue = (
            list(map(int, cols[j])) for j in (0, 1, 2, 3, 11)
        )
        numbers = [list(map(float, cols[j])) for j in (4, 5, 6, 7, 8, 9, 10)]
    except ValueError:
        return None
    if seq != list(range(n)):
        return None
    lat, lon = numbers[4], numbers[5]
    glob = [f in global_frames for f in frame]
    la, lo = np.array(lat), np.array(lon)
    g = np.array(glob, dtype=bool)
    if not (np.all((la[g] >= -90.0) & (la[g] <= 90.0) & (lo[g] >= -180.0) & (lo[g] <= 180.0))):
        return None
    wired = wire_floats(np.array([*numbers[:4], numbers[6]], dtype=np.float64).ravel())
    p = [wired[j * n : (j + 1) * n] for j in range(5)]
    return _build(frame, command, current, autocontinue, p[:4], lat, lon, p[4], glob)
