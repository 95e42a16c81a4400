"""Sync points of a UAV at its zones, and the NAV_DELAY re-timing of ``--sync delays``.

Each UAV of a zone (son, fathers) has a sync point: the son's or a top father's entry point, a
side father's father point. With ``--sync delays`` it stops there and waits on a NAV_DELAY
until the UTC time of day of the zone entry, rounded *down* to the whole second (the whole zone
team leaves together up to 1 s before the planned entry). A time-of-day delay that has just
passed waits for the next day on ArduPilot, so the approach to a sync point is re-timed to
arrive at least ``sync_margin`` seconds before the release.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import numpy as np

from gcsplan.planning.model import FleetPlan, UavPlan

from .route_model import RoutePoints, fail
from .sampling_params import SamplingParams

__all__ = ["Sync", "apply_delays", "sync_points"]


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


def _find_sync(pts: RoutePoints, zone: str, mode: str | None) -> int | None:
    """Index of the point where this UAV's part in ``zone`` starts."""
    order = ("father", "entry") if mode == "hover" else ("entry", "father")
    for kind in order:
        for k, tg in enumerate(pts.tags):
            if any(t[0] == kind and t[2] == zone for t in tg):
                return k
    return None


@dataclass
class Sync:
    """A sync point of one UAV: zone, role, the index ``k`` of its route point, and (delays
    mode) the release time, its UTC second and the hold left after the release."""

    zone: str
    role: str
    mode: str | None
    entry: float
    exit: float
    k: int
    release: float | None = None
    utc: datetime | None = None
    residual: float = 0.0
    utc_text: str = ""


def sync_points(
    plan: FleetPlan, uav: UavPlan, pts: RoutePoints, params: SamplingParams
) -> list[Sync]:
    """The sync points of one UAV, in route order (every zone it is son or father of)."""
    out = []
    for zone, role, mode, entry, exit_ in _sync_targets(plan, uav):
        k = _find_sync(pts, zone, mode)
        if k is None:
            if params.sync == "delays":
                raise fail(uav, f"no entry or father waypoint for zone {zone!r} to wait at")
            continue
        out.append(Sync(zone, role, mode, entry, exit_, k))
    out.sort(key=lambda s: s.k)
    return out


def _window_start(pts: RoutePoints, k: int, delays: set[int], zones: set[int]) -> int:
    """The first point of the stretch before sync point ``k`` that may be re-timed: after the
    takeoff, the previous NAV_DELAY and the previous point of a zone."""
    fixed = [i for i in range(k) if i <= 1 or i in delays or i in zones]
    return max(fixed)


def _compress(
    uav: UavPlan,
    pts: RoutePoints,
    k: int,
    target: float,
    j: int,
    s: Sync,
    params: SamplingParams,
) -> None:
    """Fly the legs from point ``j`` to sync point ``k`` faster (holds kept) so as to arrive at
    ``target``; ExportError if they would have to take less than half their time."""
    legs = np.r_[0.0, pts.arr[j + 1 : k + 1] - pts.dep[j:k]]
    holds = np.r_[0.0, pts.dep[j + 1 : k] - pts.arr[j + 1 : k], 0.0]
    moving = float(legs.sum())
    need = pts.arr[k] - target
    if moving <= 0 or moving - need < 0.5 * moving:
        raise fail(
            uav,
            f"cannot reach its sync point of zone {s.zone!r} {params.sync_margin:g} s before "
            f"the release at {s.utc_text} UTC (its {moving:.1f} s of flight since "
            f"{pts.dep[j]:.1f} s would have to take {moving - need:.1f} s); use a smaller "
            "--sync-margin or --sync speeds",
        )
    f = (moving - need) / moving
    dep_k = pts.dep[k]
    t = pts.dep[j]
    for i in range(j + 1, k + 1):
        t += legs[i - j] * f
        pts.arr[i] = t
        t += holds[i - j]
        pts.dep[i] = t
    pts.dep[k] = dep_k


def apply_delays(
    uav: UavPlan,
    pts: RoutePoints,
    syncs: list[Sync],
    params: SamplingParams,
    extra: dict[str, float] | None = None,
) -> None:
    """Re-time ``pts`` for NAV_DELAYs: early arrival at each sync point, then its release.

    The approach to a sync point is compressed (its legs flown faster, holds kept, back to the
    previous NAV_DELAY or point of a zone of this UAV) so that the UAV is planned there
    ``sync_margin`` seconds, plus ``extra[zone]``, before the release: the caller adds
    ``extra`` where a speed model says the legs lose time.
    """
    start = params.start_utc
    assert start is not None
    delay_at: set[int] = set()
    # Points that belong to a zone of this UAV (its entries, exits, father points): the
    # approach to a later sync point is never compressed past them.
    zones = {
        k for k, tg in enumerate(pts.tags) if any(t[2] is not None and t[0] != "target" for t in tg)
    }
    for s in syncs:
        k = s.k
        utc = (start + timedelta(seconds=s.entry)).astimezone(UTC)
        utc = utc.replace(microsecond=0)
        release = (utc - start).total_seconds()
        s.utc_text = f"{utc:%H:%M:%S}"
        target = release - params.sync_margin - (extra or {}).get(s.zone, 0.0)
        if pts.arr[k] > target:
            _compress(uav, pts, k, target, _window_start(pts, k, delay_at, zones), s, params)
        residual = max(0.0, pts.dep[k] - max(pts.arr[k], s.entry))
        new_dep = release + residual
        delta = new_dep - pts.dep[k]
        pts.dep[k] = new_dep
        if delta > 0:  # (not with a release rounded down) everything after moves later
            pts.arr[k + 1 :] += delta
            pts.dep[k + 1 :] += delta
        # Released early (the whole second before the entry): the next leg takes the extra
        # time, so the zone exit and everything after stay on the plan's times.
        s.release, s.utc, s.residual = release, utc, residual
        delay_at.add(k)
