"""Route points, speeds and sync points -> the MISSION_ITEM_INT list of one UAV, with times.

PX4 order: NAV_TAKEOFF above the slot, then per leg a DO_CHANGE_SPEED and a NAV_WAYPOINT (hold
in param1, acceptance radius in param2, NaN yaw), NAV_DELAYs at sync points in ``--sync
delays`` mode, NAV_LAND at the slot. ArduPilot: the same after home at seq 0, yaw 0.
"""

from __future__ import annotations

import math

import numpy as np

from gcsplan.geodesy import deg_to_e7
from gcsplan.planning.model import FleetPlan, UavPlan

from .fence import fence_polygons
from .items import MavCmd, MavFrame, MissionItem, SpeedType, wire_float, wire_floats
from .mission import SyncPoint, UavMission, home_item
from .route_points import RoutePoints
from .sampling_params import SamplingParams
from .sync_delays import Sync

__all__ = ["assemble"]

#: Seconds of flight a stop's acceptance radius spans at most (the vehicle may count as
#: arrived that much early where it approaches slowly).
_STOP_LEAD_S = 0.5


def _alt(z: np.ndarray | float, params: SamplingParams, home_z: float, ground: float) -> np.ndarray:
    if params.alt_frame == "relative":
        return np.asarray(z, dtype=float) - home_z
    return ground + np.asarray(z, dtype=float)


class _Builder:
    """Appends items with their times, labels and positions.

    :meth:`add` takes values as they go on the wire (float32-exact params and z, see
    :func:`~mission_export.items.wire_float`); :meth:`add_item` rounds an item's own.
    """

    _NAN3 = (math.nan, math.nan, math.nan)

    def __init__(self) -> None:
        self.items: list[MissionItem] = []
        self.arr: list[float] = []
        self.dep: list[float] = []
        self.labels: list[str] = []
        self.enu: list[tuple[float, float, float]] = []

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
        self.enu.append(self._NAN3 if enu is None else enu)
        return seq

    def add_item(
        self, item: MissionItem, arr: float, dep: float, label: str, enu: np.ndarray | None = None
    ) -> int:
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


def _label(tags: list[tuple[str, str | None, str | None]]) -> str:
    parts = []
    for kind, ident, zone in tags:
        name = ident if ident is not None else zone
        parts.append(kind if name is None else f"{kind} {name}")
    return "+".join(dict.fromkeys(parts))


def assemble(
    plan: FleetPlan,
    uav: UavPlan,
    params: SamplingParams,
    pts: RoutePoints,
    stop: list[bool],
    speed: np.ndarray,
    syncs: list[Sync],
    delay_at: dict[int, Sync],
    accel: float,
    warnings: list[str],
    radius: np.ndarray,
) -> UavMission:
    """The UavMission of one UAV from its route points, leg speeds, acceptance radii (m,
    per point; for pass-through points) and sync points."""
    s = plan.scenario
    frame = s.frame
    home = np.asarray(uav.home, dtype=float)
    n = len(pts.arr)
    lat, lon, _ = frame.to_geodetic(pts.p)
    xs, ys = np.asarray(deg_to_e7(lat)), np.asarray(deg_to_e7(lon))
    hlat, hlon, _ = frame.to_geodetic(home)
    hx, hy = int(deg_to_e7(hlat)), int(deg_to_e7(hlon))
    alt = _alt(pts.p[:, 2], params, float(home[2]), s.ground_alt_amsl)
    ground_alt = float(_alt(float(home[2]), params, float(home[2]), s.ground_alt_amsl))
    nav_frame = int(
        MavFrame.GLOBAL_RELATIVE_ALT if params.alt_frame == "relative" else MavFrame.GLOBAL
    )
    yaw = wire_float(math.nan if params.firmware == "px4" else 0.0)
    home_amsl = float(np.float32(s.ground_alt_amsl + home[2]))
    b = _Builder()
    if params.firmware == "ardupilot":
        b.add_item(home_item((hx, hy), home_amsl), 0.0, 0.0, "home", home)
    # Everything per point as plain Python values, rounded once as the wire carries them.
    x_l, y_l = xs.tolist(), ys.tolist()
    z_l = wire_floats(alt)
    p_l = [tuple(q) for q in pts.p.tolist()]
    arr_l, dep_l = pts.arr.tolist(), pts.dep.tolist()
    speed_l = speed.tolist()
    speed_w = wire_floats(speed)
    radius_l = radius.tolist()
    wp_cmd = int(MavCmd.NAV_WAYPOINT)
    mission_frame = int(MavFrame.MISSION)

    def waypoint(k: int, hold: float, radius: float, arr: float, dep: float, label: str) -> int:
        return b.add(
            nav_frame,
            wp_cmd,
            (wire_float(hold), wire_float(radius), 0.0, yaw),
            (x_l[k], y_l[k], z_l[k]),
            arr,
            dep,
            label,
            p_l[k],
        )

    b.add(
        nav_frame,
        int(MavCmd.NAV_TAKEOFF),
        (0.0, 0.0, 0.0, yaw),
        (hx, hy, z_l[1]),
        arr_l[1],
        arr_l[1],
        "takeoff",
        p_l[1],
    )
    if dep_l[1] - arr_l[1] >= params.min_hold:
        hold1 = dep_l[1] - arr_l[1]
        waypoint(1, hold1, params.accept_radius_stop, arr_l[1], dep_l[1], _label(pts.tags[1]))
    change_cmd = int(MavCmd.DO_CHANGE_SPEED)
    ground_speed = float(SpeedType.GROUND_SPEED)
    seq_at: dict[int, tuple[int, int | None]] = {}
    min_hold = params.min_hold
    # The per-leg items go straight into the builder's lists (this loop makes most items).
    items, b_arr, b_dep, b_labels, b_enu = b.items, b.arr, b.dep, b.labels, b.enu
    make, nan3, tags = MissionItem.of, _Builder._NAN3, pts.tags
    for k in range(2, n - 1):
        seq, t = len(items), dep_l[k - 1]
        items.append(
            make(
                seq,
                mission_frame,
                change_cmd,
                int(seq == 0),
                1,
                ground_speed,
                speed_w[k],
                -1.0,
                0.0,
                0,
                0,
                0.0,
            )
        )
        b_arr.append(t)
        b_dep.append(t)
        b_labels.append("speed")
        b_enu.append(nan3)
        label = _label(tags[k]) if tags[k] else ""
        accept = radius_l[k]
        if stop[k]:
            # A stop's sphere never reaches back past half its leg (a vehicle resting at the
            # previous point would count as arrived without moving), nor more than half a
            # second of flight: a slow vehicle counts as stopped once inside it.
            into = float(np.linalg.norm(pts.p[k] - pts.p[k - 1]))
            slow = max(params.accept_radius_min, _STOP_LEAD_S * speed_l[k])
            accept = min(params.accept_radius_stop, 0.5 * into, slow)
        sy = delay_at.get(k)
        if sy is not None and sy.release is not None and sy.utc is not None:
            seq = waypoint(k, 0.0, accept, arr_l[k], arr_l[k], label)
            dseq = b.add(
                mission_frame,
                int(MavCmd.NAV_DELAY),
                (-1.0, float(sy.utc.hour), float(sy.utc.minute), float(sy.utc.second)),
                (0, 0, 0.0),
                arr_l[k],
                sy.release,
                f"delay {sy.zone}",
            )
            if sy.residual >= params.min_hold:
                waypoint(k, sy.residual, accept, sy.release, sy.release + sy.residual, label)
            seq_at[k] = (seq, dseq)
        else:
            hold = dep_l[k] - arr_l[k]
            hold = hold if hold >= min_hold else 0.0
            seq, t = len(items), arr_l[k]
            items.append(
                make(
                    seq,
                    nav_frame,
                    wp_cmd,
                    int(seq == 0),
                    1,
                    wire_float(hold),
                    wire_float(accept),
                    0.0,
                    yaw,
                    x_l[k],
                    y_l[k],
                    z_l[k],
                )
            )
            b_arr.append(t)
            b_dep.append(t + hold)
            b_labels.append(label)
            b_enu.append(p_l[k])
            seq_at[k] = (seq, None)
    b.add(
        nav_frame,
        int(MavCmd.NAV_LAND),
        (0.0, 0.0, 0.0, yaw),
        (hx, hy, wire_float(ground_alt)),
        arr_l[n - 1],
        arr_l[n - 1],
        "land",
        (float(home[0]), float(home[1]), float(home[2])),
    )
    sync_points = []
    for sy in syncs:
        wp_seq, delay_seq = seq_at.get(sy.k, (0, None))  # every sync point has an item
        sync_points.append(
            SyncPoint(
                zone=sy.zone,
                role=sy.role,
                mode=sy.mode,
                entry=sy.entry,
                exit=sy.exit,
                seq=wp_seq,
                arrival=float(pts.arr[sy.k]),
                delay_seq=delay_seq,
                delay_until_utc=None if sy.utc is None else sy.utc.strftime("%Y-%m-%dT%H:%M:%SZ"),
                release=sy.release,
            )
        )
    return UavMission(
        uav=uav.id,
        firmware=params.firmware,
        alt_frame=params.alt_frame,
        sync=params.sync,
        home_e7=(hx, hy),
        home_alt_amsl=home_amsl,
        home_enu=(float(home[0]), float(home[1]), float(home[2])),
        items=tuple(b.items),
        arrival=tuple(b.arr),
        departure=tuple(b.dep),
        labels=tuple(b.labels),
        enu=np.array(b.enu, dtype=float),
        cruise_speed=s.cruise_speed,
        climb_rate=float(speed[1]),
        descent_rate=float(speed[n - 1]),
        acceleration=float(accel),
        fence=fence_polygons(plan, uav),
        sync_points=tuple(sync_points),
        warnings=tuple(warnings),
        extra={"max_commanded_speed": float(np.max(speed[2 : n - 1], initial=0.0))},
    )
