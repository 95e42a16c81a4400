"""FleetPlan -> timed MAVLink mission items and setpoint arrays, per UAV. Never re-plans.

Mission items (:func:`uav_mission`)
    NAV_TAKEOFF above the UAV's slot; then, for every leg, a DO_CHANGE_SPEED and a NAV_WAYPOINT;
    NAV_LAND at the slot. Waypoints keep every point of the plan that matters (slots, targets,
    father points, zone entries and exits, and every point where the UAV stops or holds) and add
    pass-through points where the straight chord would leave the polynomial by more than the
    tolerance (:func:`mission_export.legs.split_legs`). Each leg's speed is the one with which
    a vehicle that accelerates at ``acceleration`` (:mod:`mission_export.legs`) flies the leg in
    its planned time; holds (param1) at service points and for a side father's hover.

``--sync delays``
    Each UAV of a zone (son, fathers) stops at its sync point (the son's or a top father's
    entry point, a side father's father point) and waits on a NAV_DELAY until the UTC time of
    day of the zone entry (param1 = -1, param2..4 = hour, minute, second). The time is rounded
    *down* to the whole second, so the whole zone team leaves together up to 1 s before the
    planned entry. Because a time-of-day delay that has just passed waits for the next day on
    ArduPilot, the approach to a sync point is flown faster so that the UAV arrives at least
    ``sync_margin`` seconds before the release time.

Setpoints (:func:`setpoints_for_uav`)
    Position, velocity and acceleration in NED metres relative to the UAV's own home (its slot),
    ``enu_to_ned(p - home)``, and yaw from the horizontal velocity (0 = north, +pi/2 = east),
    held while the UAV is slower than ``min_speed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import numpy as np

from gcsplan.errors import ExportError, ParameterError, check_option
from gcsplan.geodesy import deg_to_e7, enu_to_ned
from gcsplan.planning.model import FleetPlan, UavPlan

from .fence import fence_polygons
from .items import MavCmd, MavFrame, MissionItem, SpeedType, wire_float
from .legs import leg_time, speed_for_time, split_legs
from .mission import FIRMWARES, SyncPoint, UavMission, home_item
from .setpoints import Setpoints

__all__ = ["SamplingParams", "fleet_missions", "is_idle", "setpoints_for_uav", "uav_mission"]

#: Waypoint kinds that always become mission waypoints.
KEPT_KINDS = frozenset({"slot", "depot", "target", "father", "entry", "exit"})
_MERGE_M = 1e-3
_CONSISTENT_M = 0.1


@dataclass(frozen=True)
class SamplingParams:
    """How a plan becomes mission items.

    Parameters
    ----------
    tolerance : float
        Largest distance (m) between a straight leg and the planned polynomial (default 1).
    firmware : str
        ``"px4"`` or ``"ardupilot"``: home handling and "no change" parameters (NaN yaw on PX4).
    alt_frame : str
        ``"relative"`` (MAV_FRAME_GLOBAL_RELATIVE_ALT, metres above the UAV's home) or
        ``"amsl"`` (MAV_FRAME_GLOBAL, ground altitude plus height).
    sync : str
        ``"speeds"`` (timing by commanded speeds only) or ``"delays"`` (NAV_DELAY until each
        zone entry; needs ``start_utc``).
    start_utc : datetime or None
        The UTC instant of mission time 0 (timezone-aware).
    acceleration : float or None
        Acceleration of the speed model, m/s^2; None uses the plan's ``max_acceleration``,
        ``inf`` assumes instant speed changes.
    accept_radius_stop, accept_radius_pass : float
        Acceptance radius (param2, m) at points where the UAV stops, and at pass-through
        points (capped at half the shorter neighbouring leg).
    sync_margin : float
        Seconds a UAV is planned to arrive at a sync point before its NAV_DELAY releases it.
    min_hold : float
        Holds shorter than this (s) are flown through; their time goes to the next leg.
    takeoff_alt : float
        Lowest NAV_TAKEOFF altitude above the slot (m; PX4's MIS_TAKEOFF_ALT is 2.5 by
        default). A plan that climbs from its slot on a slope is joined at this height.
    """

    tolerance: float = 1.0
    firmware: str = "px4"
    alt_frame: str = "relative"
    sync: str = "speeds"
    start_utc: datetime | None = None
    acceleration: float | None = None
    accept_radius_stop: float = 1.0
    accept_radius_pass: float = 2.0
    sync_margin: float = 1.0
    min_hold: float = 0.05
    takeoff_alt: float = 2.5

    def __post_init__(self) -> None:
        for name in ("tolerance", "accept_radius_stop", "accept_radius_pass", "takeoff_alt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name}: expected a number > 0 m, got {v!r}")
        check_option("firmware", self.firmware, FIRMWARES)
        check_option("alt_frame", self.alt_frame, ("relative", "amsl"))
        check_option("sync", self.sync, ("speeds", "delays"))
        if self.acceleration is not None and not self.acceleration > 0:
            raise ParameterError(f"acceleration: expected > 0 m/s^2, got {self.acceleration!r}")
        if not (self.sync_margin >= 0 and self.min_hold >= 0):
            raise ParameterError("sync_margin and min_hold must be >= 0 s")
        if self.start_utc is not None and self.start_utc.utcoffset() is None:
            raise ParameterError("start_utc: the time needs a time zone (e.g. ...Z or +00:00)")
        if self.sync == "delays" and self.start_utc is None:
            raise ParameterError("sync 'delays' needs the mission start time (--start-utc)")


@dataclass
class _Points:
    """The points a UAV's items visit: ENU positions, times, tags; index 0 is on the ground."""

    p: np.ndarray
    arr: np.ndarray
    dep: np.ndarray
    tags: list[list[tuple[str, str | None, str | None]]]


def _fail(uav: UavPlan, what: str) -> ExportError:
    return ExportError(f"UAV {uav.id}: {what}")


def _nodes(uav: UavPlan, min_hold: float, tol: float) -> _Points:
    """The plan waypoints that are kept, checked against the trajectory, coincident ones merged."""
    tr = uav.trajectory
    assert tr is not None
    wps = uav.waypoints
    keep = []
    for i, w in enumerate(wps):
        if w.departure < w.arrival - 1e-9:
            raise _fail(uav, f"waypoint {i} ({w.kind}) departs before it arrives")
        if i and w.arrival < wps[i - 1].departure - 1e-6:
            raise _fail(uav, f"waypoint {i} ({w.kind}) is not in time order")
        if w.kind in KEPT_KINDS or w.stop or w.hold >= min_hold:
            keep.append(i)
    if len(keep) < 4:
        raise _fail(uav, "the route needs a slot, a climb, a descent and a landing")
    enu = np.array([wps[i].enu for i in keep], dtype=float)
    arr = np.array([wps[i].arrival for i in keep])
    dep = np.array([wps[i].departure for i in keep])
    err = np.maximum(
        np.linalg.norm(tr.evaluate(arr) - enu, axis=1),
        np.linalg.norm(tr.evaluate(dep) - enu, axis=1),
    )
    bad = int(np.argmax(err))
    if err[bad] > _CONSISTENT_M:
        w = wps[keep[bad]]
        raise _fail(
            uav,
            f"waypoint {keep[bad]} ({w.kind} {w.id or ''}) is {err[bad]:.2f} m from the "
            f"trajectory at {w.arrival:.2f}-{w.departure:.2f} s: waypoints and trajectory disagree",
        )
    out = _Points(enu[:1], arr[:1], dep[:1], [[_tag(wps[keep[0]])]])
    for j in range(1, len(keep)):
        w = wps[keep[j]]
        same = np.linalg.norm(enu[j] - out.p[-1]) < _MERGE_M
        if same and _stationary(tr, out.dep[-1], arr[j], enu[j], tol):
            out.dep[-1] = dep[j]
            out.tags[-1].append(_tag(w))
            continue
        out.p = np.vstack([out.p, enu[j]])
        out.arr = np.append(out.arr, arr[j])
        out.dep = np.append(out.dep, dep[j])
        out.tags.append([_tag(w)])
    # Every hold: the trajectory stays on its point (sampled every 0.1 s, all holds at once).
    held = np.flatnonzero(out.dep - out.arr >= min_hold)
    if len(held):
        counts = np.maximum(2, np.ceil((out.dep[held] - out.arr[held]) / 0.1).astype(int) + 1)
        owner = np.repeat(held, counts)
        frac = np.concatenate([np.linspace(0.0, 1.0, c) for c in counts])
        t = out.arr[owner] + frac * (out.dep[owner] - out.arr[owner])
        off = np.linalg.norm(tr.evaluate(t) - out.p[owner], axis=1)
        if np.any(off > min(tol, _CONSISTENT_M)):
            k = owner[int(np.argmax(off))]
            raise _fail(uav, f"the trajectory moves during the hold at {out.arr[k]:.2f} s")
    return out


def _tag(w: object) -> tuple[str, str | None, str | None]:
    return (w.kind, w.id, w.zone)  # type: ignore[attr-defined]


def _stationary(tr: object, t0: float, t1: float, p: np.ndarray, tol: float) -> bool:
    if t1 <= t0:
        return True
    t = np.linspace(t0, t1, max(2, math.ceil((t1 - t0) / 0.1) + 1))
    return bool(np.all(np.linalg.norm(tr.evaluate(t) - p, axis=1) <= tol))  # type: ignore[attr-defined]


def _vertical(uav: UavPlan, t0: float, t1: float, tol: float) -> bool:
    """Whether the trajectory stays above the slot (within ``tol`` horizontally) on [t0, t1]."""
    tr = uav.trajectory
    assert tr is not None
    t = np.linspace(t0, t1, max(2, math.ceil((t1 - t0) / 0.05) + 1))
    off = np.linalg.norm(tr.evaluate(t)[:, :2] - np.asarray(uav.home[:2]), axis=1)
    return bool(np.max(off) <= tol)


def _crossing(uav: UavPlan, t0: float, t1: float, height: float, rising: bool) -> float | None:
    """First (``rising``) or last time in [t0, t1] at which the UAV is ``height`` m above home."""
    tr = uav.trajectory
    assert tr is not None
    t = np.linspace(t0, t1, max(2, math.ceil((t1 - t0) / 0.02) + 1))
    above = tr.evaluate(t)[:, 2] - uav.home[2] >= height
    if not np.any(above):
        return None
    k = int(np.argmax(above)) if rising else len(t) - 1 - int(np.argmax(above[::-1]))
    if (rising and k == 0) or (not rising and k == len(t) - 1):
        return float(t[k])
    lo, hi = (t[k - 1], t[k]) if rising else (t[k], t[k + 1])
    for _ in range(40):  # bisection on the crossing
        mid = 0.5 * (lo + hi)
        if (tr.evaluate(mid)[2] - uav.home[2] >= height) == rising:
            hi = mid
        else:
            lo = mid
    return float(hi if rising else lo)


def _ends(
    uav: UavPlan, nodes: _Points, params: SamplingParams, accel: float
) -> tuple[_Points, set[int], tuple[float | None, float | None]]:
    """The nodes with a vertical takeoff and landing at the slot, the legs flown straight, and
    the times from and until which the items follow the plan's path (None: all along).

    A plan that climbs vertically above the slot (its second point above the slot, at least
    ``takeoff_alt`` up) takes off to that point. A plan that climbs on a slope from the ground
    gets a vertical climb to ``takeoff_alt`` and one straight leg to where its trajectory
    passes that height; the landing likewise in reverse. Those legs (returned, by the index of
    the node they end at) are not split: they are where the vehicle leaves the plan's path
    (by up to ``takeoff_alt``), which autopilots cannot fly as a sloped climb from the ground.
    """
    tol = params.tolerance
    home = np.asarray(uav.home, dtype=float)
    n = len(nodes.arr)
    for k in (0, n - 1):
        if np.linalg.norm(nodes.p[k] - home) > tol:
            where = "start" if k == 0 else "end"
            raise _fail(uav, f"the route does not {where} at its slot {tuple(home)} on the ground")
    h = params.takeoff_alt
    ok_up = (
        np.linalg.norm(nodes.p[1, :2] - home[:2]) <= tol
        and nodes.p[1, 2] - home[2] >= h
        and _vertical(uav, nodes.dep[0], nodes.arr[1], tol)
    )
    ok_down = (
        np.linalg.norm(nodes.p[-2, :2] - home[:2]) <= tol
        and nodes.p[-2, 2] - home[2] >= h
        and _vertical(uav, nodes.dep[-2], nodes.arr[-1], tol)
    )
    if ok_up and ok_down:
        return nodes, set(), (None, None)
    t_j = t_l = None
    p, arr, dep, tags = list(nodes.p), list(nodes.arr), list(nodes.dep), list(nodes.tags)
    straight: set[str] = set()
    if not ok_up:
        t_j = _crossing(uav, nodes.dep[0], nodes.arr[-1], h, rising=True)
        if t_j is None:
            raise _fail(uav, f"it never climbs {h:g} m above its slot (--takeoff-alt)")
        skipped = [k for k in range(1, n - 1) if arr[k] < t_j]
        _only_passing(uav, [tags[k] for k in skipped], "takeoff")
        join = uav.trajectory.evaluate(t_j)  # type: ignore[union-attr]
        top = np.array([home[0], home[1], home[2] + h])
        t_top = dep[0] + _climb_time(t_j - dep[0], h, float(np.linalg.norm(join - top)), accel)
        keep = [k for k in range(n) if k not in skipped]
        p = [p[0], top, join, *(p[k] for k in keep[1:])]
        arr = [arr[0], t_top, t_j, *(arr[k] for k in keep[1:])]
        dep = [dep[0], t_top, t_j, *(dep[k] for k in keep[1:])]
        tags = [
            tags[0],
            [("slot", None, None)],
            [("climb", None, None)],
            *(tags[k] for k in keep[1:]),
        ]
        straight.add("up")
    if not ok_down:
        m = len(arr)
        t_l = _crossing(uav, dep[2 if "up" in straight else 1], arr[-1], h, rising=False)
        if t_l is None:
            raise _fail(uav, f"it never flies {h:g} m above its slot before landing")
        skipped = [k for k in range(1, m - 1) if dep[k] > t_l]
        _only_passing(uav, [tags[k] for k in skipped], "landing")
        leave = uav.trajectory.evaluate(t_l)  # type: ignore[union-attr]
        top = np.array([home[0], home[1], home[2] + h])
        t_top = arr[-1] - _climb_time(arr[-1] - t_l, h, float(np.linalg.norm(leave - top)), accel)
        keep = [k for k in range(m) if k not in skipped]
        p = [*(p[k] for k in keep[:-1]), leave, top, p[-1]]
        arr = [*(arr[k] for k in keep[:-1]), t_l, t_top, arr[-1]]
        dep = [*(dep[k] for k in keep[:-1]), t_l, t_top, dep[-1]]
        tags = [*(tags[k] for k in keep[:-1]), [("descent", None, None)], [("slot", None, None)],
                tags[-1]]  # fmt: skip
        straight.add("down")
    out = _Points(np.array(p, dtype=float), np.array(arr), np.array(dep), tags)
    legs = set()
    if "up" in straight:
        legs.add(2)  # top of the climb -> where the plan passes takeoff_alt
    if "down" in straight:
        legs.add(len(out.arr) - 2)  # where the plan passes takeoff_alt -> top of the descent
    return out, legs, (t_j, t_l)


def _climb_time(span: float, height: float, leg: float, accel: float) -> float:
    """Time for the vertical climb (or descent) of ``height`` m out of ``span`` s shared with a
    straight ``leg`` m long: in proportion to length, but never less than 1.5 times the
    rest-to-rest minimum at the model's acceleration, nor more than half the span."""
    share = span * height / (height + leg)
    fastest = 2.0 * math.sqrt(height / accel) if math.isfinite(accel) else 0.0
    return min(max(share, 1.5 * fastest), 0.5 * span)


def _only_passing(
    uav: UavPlan, tags: list[list[tuple[str, str | None, str | None]]], what: str
) -> None:
    for tg in tags:
        for kind, ident, zone in tg:
            if kind not in ("slot", "depot", "corner", "vertex"):
                name = ident or zone or ""
                raise _fail(uav, f"its {kind} {name} is below the {what} altitude near its slot")


def _points(
    uav: UavPlan, params: SamplingParams, speed_bound: float, accel: float
) -> tuple[_Points, tuple[float | None, float | None]]:
    """Kept waypoints plus the pass-through points that keep every chord within tolerance.

    Also returns the times from and until which the items follow the plan's path (see
    :func:`_ends`; None when the plan climbs and descends vertically above its slot).
    """
    tr = uav.trajectory
    assert tr is not None
    tol = params.tolerance
    nodes, straight, follow = _ends(uav, _nodes(uav, params.min_hold, tol), params, accel)
    n = len(nodes.arr)
    # Every leg but the takeoff, the landing and the straight ones gets pass-through points.
    split = [k for k in range(1, n - 2) if k + 1 not in straight]
    done = split_legs(tr, [(nodes.dep[k], nodes.arr[k + 1]) for k in split], tol, speed_bound)
    inner = {k: t[1:-1] for k, t in zip(split, done, strict=True)}
    times = [nodes.arr[:2]]
    deps = [nodes.dep[:2]]
    is_node = [np.ones(2, dtype=bool)]
    tags = [nodes.tags[0], nodes.tags[1]]
    for k in range(1, n - 1):  # the leg from node k to node k + 1
        t = inner.get(k, np.empty(0))
        times.append(t)
        deps.append(t)
        is_node.append(np.zeros(len(t), dtype=bool))
        tags.extend([] for _ in t)
        times.append(nodes.arr[k + 1 : k + 2])
        deps.append(nodes.dep[k + 1 : k + 2])
        is_node.append(np.ones(1, dtype=bool))
        tags.append(nodes.tags[k + 1])
    arr, dep, node = np.concatenate(times), np.concatenate(deps), np.concatenate(is_node)
    p = np.empty((len(arr), 3))
    p[node] = nodes.p
    p[~node] = tr.evaluate(arr[~node]).reshape(-1, 3)
    return _merge_close(_Points(p, arr, dep, tags)), follow


def _merge_close(pts: _Points) -> _Points:
    """Fold a point that is (almost) where the previous one is into it, as a hold."""
    keep = [0]
    for k in range(1, len(pts.arr)):
        j = keep[-1]
        if 1 < k < len(pts.arr) - 1 and np.linalg.norm(pts.p[k] - pts.p[j]) < _MERGE_M:
            pts.dep[j] = pts.dep[k]
            pts.tags[j] = pts.tags[j] + pts.tags[k]
        else:
            keep.append(k)
    idx = np.asarray(keep)
    return _Points(pts.p[idx], pts.arr[idx], pts.dep[idx], [pts.tags[k] for k in keep])


def _sync_targets(plan: FleetPlan, uav: UavPlan) -> list[tuple[str, str, str | None, float, float]]:
    """(zone, role, mode, entry, exit) for every zone in which this UAV is son or father."""
    out: list[tuple[str, str, str | None, float, float]] = []
    for z in plan.zones:
        if z.son is None or z.entry is None or z.exit is None:
            continue
        if z.son == uav.id:
            out.append((z.id, "son", None, float(z.entry), float(z.exit)))
        for f in z.fathers:
            if f.uav == uav.id:
                out.append((z.id, "father", f.mode, float(z.entry), float(z.exit)))
    return out


def _find_sync(pts: _Points, zone: str, mode: str | None) -> int | None:
    """Index of the point where this UAV's part in ``zone`` starts."""
    order = ("father", "entry") if mode == "hover" else ("entry", "father")
    for kind in order:
        for k, tg in enumerate(pts.tags):
            if any(t[0] == kind and t[2] == zone for t in tg):
                return k
    return None


@dataclass
class _Sync:
    zone: str
    role: str
    mode: str | None
    entry: float
    exit: float
    k: int
    release: float | None = None
    utc: datetime | None = None
    residual: float = 0.0


def _syncs(plan: FleetPlan, uav: UavPlan, pts: _Points, params: SamplingParams) -> list[_Sync]:
    out = []
    for zone, role, mode, entry, exit_ in _sync_targets(plan, uav):
        k = _find_sync(pts, zone, mode)
        if k is None:
            if params.sync == "delays":
                raise _fail(uav, f"no entry or father waypoint for zone {zone!r} to wait at")
            continue
        out.append(_Sync(zone, role, mode, entry, exit_, k))
    out.sort(key=lambda s: s.k)
    return out


def _is_stop(k: int, pts: _Points, min_hold: float) -> bool:
    n = len(pts.arr)
    return k in (1, n - 2, n - 1) or pts.dep[k] - pts.arr[k] >= min_hold


def _apply_delays(uav: UavPlan, pts: _Points, syncs: list[_Sync], params: SamplingParams) -> None:
    """Re-time ``pts`` for NAV_DELAYs: early arrival at each sync point, release, shift after."""
    start = params.start_utc
    assert start is not None
    delay_at = set()
    for s in syncs:
        k = s.k
        utc = (start + timedelta(seconds=s.entry)).astimezone(UTC)
        utc = utc.replace(microsecond=0)
        release = (utc - start).total_seconds()
        target = release - params.sync_margin
        if pts.arr[k] > target:
            j = max(
                i for i in range(k) if i <= 1 or i in delay_at or _is_stop(i, pts, params.min_hold)
            )
            t_a, window = pts.dep[j], pts.arr[k] - pts.dep[j]
            if target - t_a < 0.5 * window:
                raise _fail(
                    uav,
                    f"cannot reach its sync point of zone {s.zone!r} {params.sync_margin:g} s "
                    f"before the release at {utc:%H:%M:%S} UTC (the {window:.1f} s approach "
                    f"would have to take {target - t_a:.1f} s); use a smaller --sync-margin "
                    "or --sync speeds",
                )
            f = (target - t_a) / window
            sl = slice(j + 1, k + 1)
            dep_k = pts.dep[k]
            pts.arr[sl] = t_a + (pts.arr[sl] - t_a) * f
            pts.dep[sl] = t_a + (pts.dep[sl] - t_a) * f
            pts.dep[k] = dep_k
        residual = max(0.0, pts.dep[k] - max(pts.arr[k], s.entry))
        new_dep = release + residual
        delta = new_dep - pts.dep[k]
        pts.dep[k] = new_dep
        pts.arr[k + 1 :] += delta
        pts.dep[k + 1 :] += delta
        s.release, s.utc, s.residual = release, utc, residual
        delay_at.add(k)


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


def uav_mission(plan: FleetPlan, uav: UavPlan, params: SamplingParams) -> UavMission:
    """The timed mission items of one UAV (see the module docstring).

    Raises
    ------
    ExportError
        The UAV has no trajectory, its waypoints and trajectory disagree, its route does not
        start and end with a vertical leg at its slot, or a sync point cannot be reached in
        time for its NAV_DELAY.
    """
    s = plan.scenario
    tr = uav.trajectory
    if tr is None:
        raise _fail(uav, "the plan has no trajectory for it (plan with trajectories first)")
    if params.tolerance >= s.safety_margin:
        raise ExportError(
            f"--tolerance {params.tolerance:g} m must be below the plan's safety margin "
            f"{s.safety_margin:g} m, or a straight leg could cut into an obstacle"
        )
    accel = s.max_acceleration if params.acceleration is None else params.acceleration
    speed_bound = 1.5 * max(s.cruise_speed, uav.max_speed or 0.0) + 1.0
    pts, follow = _points(uav, params, speed_bound, accel)
    hold = pts.dep - pts.arr
    short = (hold < params.min_hold) & (hold > 0)
    pts.dep[short] = pts.arr[short]
    syncs = _syncs(plan, uav, pts, params)
    if params.sync == "delays":
        _apply_delays(uav, pts, syncs, params)
    delay_at = {sy.k: sy for sy in syncs} if params.sync == "delays" else {}
    n = len(pts.arr)
    stop = [_is_stop(k, pts, params.min_hold) or k in delay_at for k in range(n)]
    length = np.r_[0.0, np.linalg.norm(np.diff(pts.p, axis=0), axis=1)]
    duration = np.r_[0.0, pts.arr[1:] - pts.dep[:-1]]
    bad = np.flatnonzero((duration[1:] <= 0) & (length[1:] > 0))
    if len(bad):
        raise _fail(uav, f"a leg ending at {pts.arr[bad[0] + 1]:.2f} s has no time to be flown")
    speed = np.zeros(n)
    warnings: list[str] = []
    # The schedule the speed model predicts (differs from the plan where a leg is too short
    # for the speed change it needs); NAV_DELAYs re-align it.
    pred = np.zeros(n)
    pred_dep = pts.dep[0]
    u = 0.0
    for k in range(1, n):
        speed[k] = speed_for_time(length[k], duration[k], u, accel, stop[k])
        t, w = leg_time(length[k], u, speed[k], accel, stop[k])
        pred[k] = pred_dep + t
        hold = pts.dep[k] - pts.arr[k]
        sy = delay_at.get(k)
        if sy is not None and sy.release is not None:
            pred_dep = max(pred[k], sy.release) + sy.residual
        else:
            pred_dep = pred[k] + hold
        u = 0.0 if stop[k] else w
    for sy in syncs:
        drift = pred[sy.k] - pts.arr[sy.k]
        if abs(drift) > 0.5:
            warnings.append(
                f"UAV {uav.id}: flown as modelled it reaches its point of zone {sy.zone!r} "
                f"{abs(drift):.1f} s {'late' if drift > 0 else 'early'} (legs too short for "
                "their speed changes)"
            )
    if pred[-1] - pts.arr[-1] > 1.0:
        warnings.append(
            f"UAV {uav.id}: flown as modelled it lands {pred[-1] - pts.arr[-1]:.1f} s after the "
            "plan (the last legs are too short to slow down as planned)"
        )
    fast = float(np.max(speed[2 : n - 1], initial=0.0))
    if fast > s.cruise_speed * 1.001:
        warnings.append(
            f"UAV {uav.id}: commanded speed {fast:.2f} m/s exceeds the cruise speed "
            f"{s.cruise_speed:g} m/s"
        )
    if follow[0] is not None:
        warnings.append(
            f"UAV {uav.id}: the plan climbs from its slot on a slope; the items climb vertically "
            f"to {params.takeoff_alt:g} m and join it at {follow[0]:.1f} s"
        )
    if follow[1] is not None:
        warnings.append(
            f"UAV {uav.id}: the plan descends to its slot on a slope; the items leave it at "
            f"{follow[1]:.1f} s and descend vertically from {params.takeoff_alt:g} m"
        )
    mission = _assemble(plan, uav, params, pts, stop, speed, syncs, delay_at, accel, warnings)
    mission.extra["follows_plan_from_s"] = follow[0]
    mission.extra["follows_plan_until_s"] = follow[1]
    return mission


def _assemble(
    plan: FleetPlan,
    uav: UavPlan,
    params: SamplingParams,
    pts: _Points,
    stop: list[bool],
    speed: np.ndarray,
    syncs: list[_Sync],
    delay_at: dict[int, _Sync],
    accel: float,
    warnings: list[str],
) -> UavMission:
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
    length = np.r_[0.0, np.linalg.norm(np.diff(pts.p, axis=0), axis=1), 0.0]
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
        if stop[k]:
            radius = params.accept_radius_stop
        else:
            radius = min(params.accept_radius_pass, 0.5 * min(length[k], length[k + 1]))
        sy = delay_at.get(k)
        if sy is not None and sy.release is not None and sy.utc is not None:
            seq = b.add(waypoint(k, 0.0, radius), pts.arr[k], pts.arr[k], label, pts.p[k])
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
                    waypoint(k, sy.residual, radius),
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
                b.add(waypoint(k, hold, radius), pts.arr[k], pts.arr[k] + hold, label, pts.p[k]),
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


def is_idle(uav: UavPlan) -> bool:
    """Whether a UAV has nothing to fly: no trajectory and a route that never leaves its slot."""
    if uav.trajectory is not None:
        return False
    home = np.asarray(uav.home, dtype=float)
    return all(np.linalg.norm(np.asarray(w.enu) - home) < 0.5 for w in uav.waypoints)


def fleet_missions(plan: FleetPlan, params: SamplingParams) -> tuple[UavMission, ...]:
    """:func:`uav_mission` for every UAV of the plan that flies (:func:`is_idle`), in plan order."""
    return tuple(uav_mission(plan, u, params) for u in plan.uavs if not is_idle(u))


def setpoints_for_uav(uav: UavPlan, rate: float = 20.0, min_speed: float = 0.3) -> Setpoints:
    """Setpoints every ``1/rate`` s from the trajectory's start to its end (end included).

    Positions, velocities and accelerations are NED about the UAV's home (its slot); yaw
    (rad, 0 = north, +pi/2 = east) follows the horizontal velocity and is held while the
    horizontal speed is below ``min_speed`` m/s (before the first motion, the first yaw of
    the flight is used, so the UAV does not turn on its slot when it starts moving).
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ParameterError(f"rate: expected a number > 0 Hz, got {rate!r}")
    tr = uav.trajectory
    if tr is None:
        raise _fail(uav, "the plan has no trajectory for it")
    span = tr.end_time - tr.start_time
    count = math.floor(span * rate + 1e-9) + 1
    t = tr.start_time + np.arange(count) / rate
    if t[-1] < tr.end_time - 1e-9:
        t = np.append(t, tr.end_time)
    home = np.asarray(uav.home, dtype=float)
    pos = enu_to_ned(tr.evaluate(t) - home)
    vel = enu_to_ned(tr.evaluate(t, 1))
    acc = enu_to_ned(tr.evaluate(t, 2))
    moving = np.hypot(vel[:, 0], vel[:, 1]) >= min_speed
    yaw = np.zeros(len(t))
    if np.any(moving):
        raw = np.arctan2(vel[:, 1], vel[:, 0])
        last = np.maximum.accumulate(np.where(moving, np.arange(len(t)), -1))
        first = int(np.argmax(moving))
        yaw = raw[np.where(last >= 0, last, first)]
    return Setpoints(uav=uav.id, t=t, pos=pos, vel=vel, acc=acc, yaw=yaw)
