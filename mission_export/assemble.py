"""Route points, speeds and sync points -> the MISSION_ITEM_INT list of one UAV, with times.

PX4 order: NAV_TAKEOFF above the slot, then per leg a DO_CHANGE_SPEED and a NAV_WAYPOINT (hold
in param1, acceptance radius in param2, NaN yaw), NAV_DELAYs at sync points in ``--sync
delays`` mode, NAV_LAND at the slot. ArduPilot: the same after home at seq 0, yaw 0.
"""

from __future__ import annotations

import math

import numpy as np

from gcsplan.geodesy import LocalFrame, deg_to_e7
from gcsplan.planning.model import FleetPlan, UavPlan

from .fence import fence_polygons
from .items import MavCmd, MavFrame, wire_float, wire_floats
from .leg_items import ItemBuilder, LegValues, accept_radii, add_delay_leg, add_legs, label
from .mission import SyncPoint, UavMission, home_item
from .route_points import RoutePoints
from .sampling_params import SamplingParams
from .sync_delays import Sync

__all__ = ["assemble"]


def _alt(z: np.ndarray | float, params: SamplingParams, home_z: float, ground: float) -> np.ndarray:
    if params.alt_frame == "relative":
        return np.asarray(z, dtype=float) - home_z
    return ground + np.asarray(z, dtype=float)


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
    frame: LocalFrame | None = None,
) -> UavMission:
    """The UavMission of one UAV from its route points, leg speeds, acceptance radii (m,
    per point; for pass-through points) and sync points; ``frame`` is the plan's ENU frame
    (``plan.scenario.frame``, made if not given)."""
    s = plan.scenario
    frame = s.frame if frame is None else frame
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
    b = ItemBuilder()
    if params.firmware == "ardupilot":
        b.add_item(home_item((hx, hy), home_amsl), 0.0, 0.0, "home", home)
    # Everything per point as plain Python values, rounded once as the wire carries them.
    z_l = wire_floats(alt)
    v = LegValues(
        xs.tolist(),
        ys.tolist(),
        z_l,
        wire_floats(speed),
        accept_radii(pts, stop, speed, radius, params),
        pts.p,
        pts,
        nav_frame,
        yaw,
    )
    arr_1, dep_1 = float(pts.arr[1]), float(pts.dep[1])
    b.add(
        nav_frame,
        int(MavCmd.NAV_TAKEOFF),
        (0.0, 0.0, 0.0, yaw),
        (hx, hy, z_l[1]),
        arr_1,
        arr_1,
        "takeoff",
        (float(pts.p[1, 0]), float(pts.p[1, 1]), float(pts.p[1, 2])),
    )
    if dep_1 - arr_1 >= params.min_hold:
        hold1 = dep_1 - arr_1
        v.waypoint(b, 1, hold1, params.accept_radius_stop, arr_1, dep_1, label(pts.tags[1]))
    # Per leg a DO_CHANGE_SPEED and a NAV_WAYPOINT, a run of legs at a time; the leg into a
    # NAV_DELAY point has its own items.
    waits = sorted(
        k
        for k, sy in delay_at.items()
        if 2 <= k < n - 1 and sy.release is not None and sy.utc is not None
    )
    seq_at: dict[int, tuple[int, int | None]] = {}
    wanted = {sy.k for sy in syncs}
    lo = 2
    for k in [*waits, n - 1]:
        add_legs(b, v, lo, k, params.min_hold, seq_at, wanted)
        if k < n - 1:
            seq_at[k] = add_delay_leg(b, v, k, delay_at[k], params)
        lo = k + 1
    b.add(
        nav_frame,
        int(MavCmd.NAV_LAND),
        (0.0, 0.0, 0.0, yaw),
        (hx, hy, wire_float(ground_alt)),
        float(pts.arr[n - 1]),
        float(pts.arr[n - 1]),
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
        enu=b.enu(),
        cruise_speed=s.cruise_speed,
        climb_rate=float(speed[1]),
        descent_rate=float(speed[n - 1]),
        acceleration=float(accel),
        fence=fence_polygons(plan, uav),
        sync_points=tuple(sync_points),
        warnings=tuple(warnings),
        extra={"max_commanded_speed": float(np.max(speed[2 : n - 1], initial=0.0))},
    )
