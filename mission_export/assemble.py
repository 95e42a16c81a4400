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
from .items import MavCmd, MavFrame, MissionItem, SpeedType, wire_float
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
    """Appends items with their times, labels and positions."""

    def __init__(self) -> None:
        self.items: list[MissionItem] = []
        self.arr: list[float] = []
        self.dep: list[float] = []
        self.labels: list[str] = []
        self.enu: list[tuple[float, float, float]] = []

    def add(
        self, item: MissionItem, arr: float, dep: float, label: str, enu: np.ndarray | None = None
    ) -> int:
        seq = len(self.items)
        self.items.append(
            MissionItem(
                seq=seq,
                frame=item.frame,
                command=item.command,
                current=int(seq == 0),
                autocontinue=item.autocontinue,
                param1=wire_float(item.param1),
                param2=wire_float(item.param2),
                param3=wire_float(item.param3),
                param4=wire_float(item.param4),
                x=item.x,
                y=item.y,
                z=wire_float(item.z),
            )
        )
        self.arr.append(float(arr))
        self.dep.append(float(dep))
        self.labels.append(label)
        nan = (math.nan, math.nan, math.nan)
        self.enu.append(nan if enu is None else (float(enu[0]), float(enu[1]), float(enu[2])))
        return seq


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
    yaw = math.nan if params.firmware == "px4" else 0.0
    home_amsl = float(np.float32(s.ground_alt_amsl + home[2]))
    b = _Builder()
    if params.firmware == "ardupilot":
        b.add(home_item((hx, hy), home_amsl), 0.0, 0.0, "home", home)

    def waypoint(k: int, hold: float, radius: float) -> MissionItem:
        return MissionItem(
            seq=0,
            frame=nav_frame,
            command=int(MavCmd.NAV_WAYPOINT),
            param1=hold,
            param2=radius,
            param4=yaw,
            x=int(xs[k]),
            y=int(ys[k]),
            z=float(alt[k]),
        )

    takeoff = MissionItem(
        seq=0,
        frame=nav_frame,
        command=int(MavCmd.NAV_TAKEOFF),
        param4=yaw,
        x=hx,
        y=hy,
        z=float(alt[1]),
    )
    b.add(takeoff, pts.arr[1], pts.arr[1], "takeoff", pts.p[1])
    if pts.dep[1] - pts.arr[1] >= params.min_hold:
        hold1 = pts.dep[1] - pts.arr[1]
        b.add(
            waypoint(1, hold1, params.accept_radius_stop),
            pts.arr[1],
            pts.dep[1],
            _label(pts.tags[1]),
            pts.p[1],
        )
    seq_at: dict[int, tuple[int, int | None]] = {}
    for k in range(2, n - 1):
        change = MissionItem(
            seq=0,
            frame=int(MavFrame.MISSION),
            command=int(MavCmd.DO_CHANGE_SPEED),
            param1=float(SpeedType.GROUND_SPEED),
            param2=float(speed[k]),
            param3=-1.0,
        )
        b.add(change, pts.dep[k - 1], pts.dep[k - 1], "speed")
        label = _label(pts.tags[k])
        accept = float(radius[k])
        if stop[k]:
            # A stop's sphere never reaches back past half its leg (a vehicle resting at the
            # previous point would count as arrived without moving), nor more than half a
            # second of flight: a slow vehicle counts as stopped once inside it.
            into = float(np.linalg.norm(pts.p[k] - pts.p[k - 1]))
            slow = max(params.accept_radius_min, _STOP_LEAD_S * float(speed[k]))
            accept = min(params.accept_radius_stop, 0.5 * into, slow)
        sy = delay_at.get(k)
        if sy is not None and sy.release is not None and sy.utc is not None:
            seq = b.add(waypoint(k, 0.0, accept), pts.arr[k], pts.arr[k], label, pts.p[k])
            delay = MissionItem(
                seq=0,
                frame=int(MavFrame.MISSION),
                command=int(MavCmd.NAV_DELAY),
                param1=-1.0,
                param2=float(sy.utc.hour),
                param3=float(sy.utc.minute),
                param4=float(sy.utc.second),
            )
            dseq = b.add(delay, pts.arr[k], sy.release, f"delay {sy.zone}")
            if sy.residual >= params.min_hold:
                b.add(
                    waypoint(k, sy.residual, accept),
                    sy.release,
                    sy.release + sy.residual,
                    label,
                    pts.p[k],
                )
            seq_at[k] = (seq, dseq)
        else:
            hold = pts.dep[k] - pts.arr[k]
            hold = hold if hold >= params.min_hold else 0.0
            seq_at[k] = (
                b.add(waypoint(k, hold, accept), pts.arr[k], pts.arr[k] + hold, label, pts.p[k]),
                None,
            )
    land = MissionItem(
        seq=0, frame=nav_frame, command=int(MavCmd.NAV_LAND), param4=yaw, x=hx, y=hy, z=ground_alt
    )
    b.add(land, pts.arr[n - 1], pts.arr[n - 1], "land", home)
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
