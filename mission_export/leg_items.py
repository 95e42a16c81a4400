"""The mission items of a UAV's legs, made a column at a time, and the list they go into.

:class:`ItemBuilder` collects items with their planned times, labels and ENU positions.
:func:`add_legs` appends, for a run of legs, the DO_CHANGE_SPEED and NAV_WAYPOINT of each leg
(see :mod:`mission_export.assemble`) from whole arrays: values are rounded to float32 for all
points at once (:func:`~mission_export.items.wire_floats`) and the items are made by one
``map`` over the columns. :func:`add_delay_leg` makes the items of a leg into a NAV_DELAY point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import repeat

import numpy as np

from .items import MavCmd, MavFrame, MissionItem, SpeedType, wire_float, wire_floats
from .route_model import RoutePoints, Tag
from .sampling_params import SamplingParams
from .sync_delays import Sync

__all__ = ["ItemBuilder", "LegValues", "accept_radii", "add_delay_leg", "add_legs", "label"]

#: Seconds of flight a stop's acceptance radius spans at most (the vehicle may count as
#: arrived that much early where it approaches slowly).
STOP_LEAD_S = 0.5

_NAN3 = (math.nan, math.nan, math.nan)
_new = object.__new__
_set = object.__setattr__
_WAYPOINT = int(MavCmd.NAV_WAYPOINT)
_CHANGE_SPEED = int(MavCmd.DO_CHANGE_SPEED)
_MISSION_FRAME = int(MavFrame.MISSION)
_GROUND_SPEED = float(SpeedType.GROUND_SPEED)


class ItemBuilder:
    """Appends items with their times (s), labels and ENU positions (m; NaN without one).

    :meth:`add` takes values as they go on the wire (float32-exact params and z, see
    :func:`~mission_export.items.wire_float`); :meth:`add_item` rounds an item's own.
    """

    def __init__(self) -> None:
        self.items: list[MissionItem] = []
        self.arr: list[float] = []
        self.dep: list[float] = []
        self.labels: list[str] = []
        self.enu_blocks: list[np.ndarray] = []

    def add(
        self,
        frame: int,
        command: int,
        params: tuple[float, float, float, float],
        xyz: tuple[int, int, float],
        arr: float,
        dep: float,
        label: str,
        enu: tuple[float, float, float] | None = None,
        autocontinue: int = 1,
    ) -> int:
        """Append one item; returns its seq."""
        seq = len(self.items)
        self.items.append(
            MissionItem.of(
                seq,
                frame,
                command,
                int(seq == 0),
                autocontinue,
                params[0],
                params[1],
                params[2],
                params[3],
                xyz[0],
                xyz[1],
                xyz[2],
            )
        )
        self.arr.append(float(arr))
        self.dep.append(float(dep))
        self.labels.append(label)
        self.enu_blocks.append(np.array([_NAN3 if enu is None else enu], dtype=float))
        return seq

    def enu(self) -> np.ndarray:
        """The ENU position of every item so far, (N, 3) metres (NaN rows without one)."""
        return np.concatenate(self.enu_blocks) if self.enu_blocks else np.zeros((0, 3))

    def add_item(
        self, item: MissionItem, arr: float, dep: float, label: str, enu: np.ndarray | None = None
    ) -> int:
        """Append ``item`` (seq renumbered, params and z rounded to float32); returns its seq."""
        return self.add(
            item.frame,
            item.command,
            (
                wire_float(item.param1),
                wire_float(item.param2),
                wire_float(item.param3),
                wire_float(item.param4),
            ),
            (item.x, item.y, wire_float(item.z)),
            arr,
            dep,
            label,
            None if enu is None else (float(enu[0]), float(enu[1]), float(enu[2])),
            item.autocontinue,
        )


def label(tags: list[Tag]) -> str:
    """A route point's label: its tags as ``kind id`` (or ``kind zone``), joined by ``+``."""
    parts = []
    for kind, ident, zone in tags:
        name = ident if ident is not None else zone
        parts.append(kind if name is None else f"{kind} {name}")
    return "+".join(dict.fromkeys(parts))


def accept_radii(
    pts: RoutePoints,
    stop: list[bool],
    speed: np.ndarray,
    radius: np.ndarray,
    params: SamplingParams,
) -> np.ndarray:
    """param2 of every point's NAV_WAYPOINT (m): ``radius`` where the vehicle passes through;
    at a stop, ``accept_radius_stop`` but never past half the leg into it (a vehicle resting at
    the previous point would count as arrived without moving), nor more than
    :data:`STOP_LEAD_S` of flight (a slow vehicle counts as stopped once inside it)."""
    out = np.array(radius, dtype=float)
    n = len(out)
    k = np.flatnonzero(np.asarray(stop, dtype=bool)[: n - 1])
    k = k[k >= 2]
    if len(k) == 0:
        return out
    step = pts.p[k] - pts.p[k - 1]
    # Each leg's length as np.linalg.norm gives it for one vector (sqrt of its dot product).
    into = np.array([math.sqrt(row.dot(row)) for row in step])
    slow = STOP_LEAD_S * speed[k]
    slow = np.where(slow > params.accept_radius_min, slow, params.accept_radius_min)
    acc = np.full(len(k), params.accept_radius_stop)  # min(stop radius, half the leg, slow)
    acc = np.where(0.5 * into < acc, 0.5 * into, acc)
    out[k] = np.where(slow < acc, slow, acc)
    return out


@dataclass(frozen=True)
class LegValues:
    """Per point, the values its items carry: x, y (degE7), z (m, float32-exact), the
    commanded speed and acceptance radius (float32-exact), ENU rows, times and labels."""

    x: list[int]
    y: list[int]
    z: list[float]
    speed: list[float]
    accept: np.ndarray
    enu: np.ndarray
    pts: RoutePoints
    nav_frame: int
    yaw: float

    def waypoint(
        self, b: ItemBuilder, k: int, hold: float, radius: float, arr: float, dep: float, lbl: str
    ) -> int:
        """Append the NAV_WAYPOINT of point ``k`` with a hold (s) and radius (m)."""
        return b.add(
            self.nav_frame,
            _WAYPOINT,
            (wire_float(hold), wire_float(radius), 0.0, self.yaw),
            (self.x[k], self.y[k], self.z[k]),
            arr,
            dep,
            lbl,
            (float(self.enu[k, 0]), float(self.enu[k, 1]), float(self.enu[k, 2])),
        )


def _template(
    frame: int, command: int, p1: float, p2: float, p3: float, p4: float
) -> dict[str, object]:
    """The fields of an item as :meth:`MissionItem.of` stores them (seq 0, x = y = 0, z = 0)."""
    return dict(vars(MissionItem.of(0, frame, command, 0, 1, p1, p2, p3, p4, 0, 0, 0.0)))


def _items(fields: list[dict[str, object]]) -> list[MissionItem]:
    """The items with these fields (each dict as :func:`_template` makes it, values changed),
    made as :meth:`MissionItem.of` makes them: stored as given."""
    items = list(map(_new, repeat(MissionItem, len(fields))))
    for _ in map(_set, items, repeat("__dict__"), fields):
        pass
    return items


def add_legs(
    b: ItemBuilder,
    v: LegValues,
    lo: int,
    hi: int,
    min_hold: float,
    seq_at: dict[int, tuple[int, int | None]],
    wanted: set[int],
) -> None:
    """Append the DO_CHANGE_SPEED and NAV_WAYPOINT of every leg into points ``lo..hi-1``
    (holds under ``min_hold`` s are dropped); ``seq_at[k]`` gets the waypoint's seq for every
    point ``k`` in ``wanted``."""
    if hi <= lo:
        return
    pts = v.pts
    m = hi - lo
    first = len(b.items)
    assert first > 0  # seq 0 is home or the takeoff: no leg item is the current one
    hold = pts.dep[lo:hi] - pts.arr[lo:hi]
    hold = np.where(hold >= min_hold, hold, 0.0)
    arr = pts.arr[lo:hi].tolist()
    start = pts.dep[lo - 1 : hi - 1].tolist()
    seq_speed = range(first, first + 2 * m, 2)
    seq_wp = range(first + 1, first + 2 * m, 2)
    speed_of = _template(_MISSION_FRAME, _CHANGE_SPEED, _GROUND_SPEED, 0.0, -1.0, 0.0)
    speeds = [
        {**speed_of, "seq": q, "param2": p2}
        for q, p2 in zip(seq_speed, v.speed[lo:hi], strict=True)
    ]
    wp_of = _template(v.nav_frame, _WAYPOINT, 0.0, 0.0, 0.0, v.yaw)
    waypoints = [
        {**wp_of, "seq": q, "param1": p1, "param2": p2, "x": x, "y": y, "z": z}
        for q, p1, p2, x, y, z in zip(
            seq_wp,
            wire_floats(hold),
            wire_floats(v.accept[lo:hi]),
            v.x[lo:hi],
            v.y[lo:hi],
            v.z[lo:hi],
            strict=True,
        )
    ]
    items: list[MissionItem] = [None] * (2 * m)  # type: ignore[list-item]
    items[0::2] = _items(speeds)
    items[1::2] = _items(waypoints)
    b.items.extend(items)
    times: list[float] = [0.0] * (2 * m)
    times[0::2] = start
    times[1::2] = arr
    b.arr.extend(times)
    times[1::2] = (pts.arr[lo:hi] + hold).tolist()
    b.dep.extend(times)
    labels = ["speed"] * (2 * m)
    labels[1::2] = [label(t) if t else "" for t in pts.tags[lo:hi]]
    b.labels.extend(labels)
    enu = np.full((2 * m, 3), np.nan)
    enu[1::2] = v.enu[lo:hi]
    b.enu_blocks.append(enu)
    for k in wanted:
        if lo <= k < hi:
            seq_at[k] = (first + 2 * (k - lo) + 1, None)


def add_delay_leg(
    b: ItemBuilder, v: LegValues, k: int, sy: Sync, params: SamplingParams
) -> tuple[int, int]:
    """Append the items of the leg into NAV_DELAY point ``k``: DO_CHANGE_SPEED, NAV_WAYPOINT
    (no hold), NAV_DELAY until the release, and a NAV_WAYPOINT with the hold left after it;
    returns the seq of the first NAV_WAYPOINT and of the NAV_DELAY."""
    assert sy.release is not None and sy.utc is not None
    pts = v.pts
    t = float(pts.dep[k - 1])
    b.add(
        _MISSION_FRAME,
        _CHANGE_SPEED,
        (_GROUND_SPEED, v.speed[k], -1.0, 0.0),
        (0, 0, 0.0),
        t,
        t,
        "speed",
    )
    lbl = label(pts.tags[k]) if pts.tags[k] else ""
    accept = float(v.accept[k])
    arr = float(pts.arr[k])
    seq = v.waypoint(b, k, 0.0, accept, arr, arr, lbl)
    dseq = b.add(
        _MISSION_FRAME,
        int(MavCmd.NAV_DELAY),
        (-1.0, float(sy.utc.hour), float(sy.utc.minute), float(sy.utc.second)),
        (0, 0, 0.0),
        arr,
        sy.release,
        f"delay {sy.zone}",
    )
    if sy.residual >= params.min_hold:
        v.waypoint(b, k, sy.residual, accept, sy.release, sy.release + sy.residual, lbl)
    return seq, dseq
