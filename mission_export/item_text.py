"""Mission items as file text a column at a time: the ``.plan`` SimpleItems.

A long mission has thousands of items; writing them one by one costs a few microseconds of
Python per item, most of it turning numbers to text. Here each field is pulled out of all items
at once, its numbers are written in bulk (:mod:`mission_export.numtext`) and each row is one
string join. The text is exactly what the per-item writer in :mod:`mission_export.qgc_plan`
gives (the tests compare them on random items); items with field types that writer treats
specially (int or numpy params, IntEnum frames, infinities) are left to it:
:func:`plan_item_texts` returns None for those.
"""

from __future__ import annotations

from collections.abc import Sequence
from operator import attrgetter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .items import POSITION_COMMANDS, MavFrame, MissionItem
from .numtext import float_reprs, join_columns

__all__ = ["plan_item_texts"]

_FIELDS = ("frame", "command", "autocontinue", "param1", "param2", "param3", "param4", "x", "y")
_POSITION = np.array(sorted(int(c) for c in POSITION_COMMANDS), dtype=np.int64)
_TRUE_FALSE = np.array(["false", "true"], dtype=object)


def _columns(items: Sequence[MissionItem]) -> dict[str, list[Any]]:
    return {name: list(map(attrgetter(name), items)) for name in (*_FIELDS, "z")}


def _only(values: list[Any], kind: type) -> bool:
    return set(map(type, values)) <= {kind}


def _json_numbers(a: NDArray[np.float64]) -> list[str]:
    """JSON text of finite floats or NaN (``null``), each distinct value written once."""
    texts = float_reprs(a, dedupe=True)
    isnan = np.isnan(a)
    if not isnan.any():
        return texts
    out = np.array(texts, dtype=object)
    out[isnan] = "null"
    result: list[str] = out.tolist()
    return result


def _split(texts: list[str], parts: int) -> list[list[str]]:
    n = len(texts) // parts
    return [texts[i * n : (i + 1) * n] for i in range(parts)]


def plan_item_texts(
    items: Sequence[MissionItem], lat: Sequence[float], lon: Sequence[float]
) -> list[str] | None:
    """The SimpleItem JSON text of every item (doJumpId from 1), or None to go item by item.

    ``lat``/``lon`` are the items' x/y in degrees (used for items not in MAV_FRAME_MISSION).
    The fast path takes items whose frame, command, autocontinue, x and y are plain ints and
    whose params and z are plain floats, none infinite.
    """
    n = len(items)
    if n == 0:
        return []
    c = _columns(items)
    ints = ("frame", "command", "autocontinue", "x", "y")
    floats = ("param1", "param2", "param3", "param4", "z")
    if not all(_only(c[k], int) for k in ints) or not all(_only(c[k], float) for k in floats):
        return None
    frame, command, autocontinue = (np.array(c[k]) for k in ("frame", "command", "autocontinue"))
    if any(a.dtype != np.int64 for a in (frame, command, autocontinue)):
        return None  # (ints beyond 64 bits)
    mission = frame == int(MavFrame.MISSION)
    positional = np.isin(command, _POSITION) & ~mission
    # All numbers in one array, each distinct one written once (most rows share their
    # params, and a MISSION-frame item's x, y, z are 0).
    values = np.array([c[k] for k in floats], dtype=np.float64)
    if np.isinf(values).any():
        return None  # (the per-item writer raises, as json does)
    x = np.where(mission, np.array(c["x"], dtype=np.float64), np.asarray(lat, dtype=np.float64))
    y = np.where(mission, np.array(c["y"], dtype=np.float64), np.asarray(lon, dtype=np.float64))
    p1, p2, p3, p4, z, xs, ys = _split(_json_numbers(np.concatenate([values.ravel(), x, y])), 7)
    mode = np.where(frame == int(MavFrame.GLOBAL), "2", "1").tolist()
    head = np.array(
        join_columns(
            ['"AMSLAltAboveTerrain": null, "Altitude": ', ', "AltitudeMode": ', ", "], [z, mode]
        ),
        dtype=object,
    )
    head[~positional] = ""
    ac = _TRUE_FALSE[(autocontinue != 0).astype(np.int64)]
    return join_columns(
        [
            "{",
            '"autoContinue": ',
            ', "command": ',
            ', "doJumpId": ',
            ', "frame": ',
            ', "params": [',
            ", ",
            ", ",
            ", ",
            ", ",
            ", ",
            ", ",
            '], "type": "SimpleItem"}',
        ],
        [
            head.tolist(),
            ac.tolist(),
            list(map(str, c["command"])),
            list(map(str, range(1, n + 1))),
            list(map(str, c["frame"])),
            p1,
            p2,
            p3,
            p4,
            xs,
            ys,
            z,
        ],
    )
