"""The speed model applied to a UAV's route: commanded speeds, predicted times, NAV_DELAYs.

:func:`leg_speeds` flies the route points as an autopilot flies a mission (see
:mod:`mission_export.sampling`, "Timing"): legs from switch to switch at each pass-through
waypoint's acceptance radius, corner speeds, stops, each leg aimed at the planned time of its
switch from where the model is. :func:`time_route` re-times the route for ``--sync delays``
first (:mod:`mission_export.sync_delays`) and plans the approaches to NAV_DELAYs earlier where
the model loses time before them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gcsplan.planning.model import FleetPlan, UavPlan

from .leg_chain import LegChain, LegMemo, sequential
from .radii import turn_geometry
from .route_model import RoutePoints, fail, row_norms, stop_points
from .sampling_params import SamplingParams
from .sync_delays import Sync, apply_delays, sync_points

__all__ = ["leg_speeds", "time_route"]


def time_route(
    plan: FleetPlan,
    uav: UavPlan,
    base: RoutePoints,
    radius: np.ndarray,
    lead: np.ndarray,
    caps: np.ndarray,
    accel: float,
    params: SamplingParams,
    memo: LegMemo | None = None,
) -> tuple[RoutePoints, list[Sync], dict[int, Sync], list[bool], np.ndarray, np.ndarray]:
    """The route points re-timed for NAV_DELAYs (``--sync delays``), the sync points, the
    delays by point, and :func:`leg_speeds` of them (``memo``: solved legs of this UAV, kept
    across the re-timings and across calls)."""
    memo = {} if memo is None else memo
    extra: dict[str, float] = {}
    for _ in range(6):
        # (only the times are re-timed: the positions and tags are shared with ``base``)
        pts = replace(base, arr=base.arr.copy(), dep=base.dep.copy())
        syncs = sync_points(plan, uav, pts, params)
        if params.sync == "delays":
            apply_delays(uav, pts, syncs, params, extra)
        delay_at = {sy.k: sy for sy in syncs} if params.sync == "delays" else {}
        stop, speed, pred = leg_speeds(uav, pts, radius, lead, caps, delay_at, accel, params, memo)
        # A UAV reaching its NAV_DELAY after the release second would wait for the next day:
        # where the speed model loses time before a sync point, plan the approach earlier.
        late = {
            sy.zone: pred[sy.k] - (sy.release - params.sync_margin)
            for sy in syncs
            if sy.release is not None and pred[sy.k] > sy.release - params.sync_margin + 1e-6
        }
        if not late:
            return pts, syncs, delay_at, stop, speed, pred
        for zone, dt in late.items():
            extra[zone] = extra.get(zone, 0.0) + dt + 0.05
    zone = next(iter(late))
    raise fail(
        uav,
        f"flown as modelled it cannot reach zone {zone!r}'s NAV_DELAY before its release "
        "(it would wait for the next day): use --sync speeds or a larger --sync-margin",
    )


def leg_speeds(
    uav: UavPlan,
    pts: RoutePoints,
    radius: np.ndarray,
    lead: np.ndarray,
    caps: np.ndarray,
    delay_at: dict[int, Sync],
    accel: float,
    params: SamplingParams,
    memo: LegMemo | None = None,
) -> tuple[list[bool], np.ndarray, np.ndarray]:
    """Per point: at rest or not, the commanded speed of the leg into it (m/s), and the time
    the speed model predicts the vehicle there (s; NAV_DELAYs re-align it).

    Legs run from switch to switch (module docstring): the leg into point ``k`` is
    ``L_k + R_{k-1} cos(theta_{k-1}) - R_k`` long along its line and is aimed at the switch
    at ``k``, ``lead`` seconds before its point's planned time, from where the model is.
    ``memo`` keeps solved legs between calls for the same UAV and acceleration
    (:class:`~mission_export.leg_chain.LegMemo`).
    """
    n = len(pts.arr)
    stop_mask = stop_points(pts, params.min_hold)
    if delay_at:
        stop_mask[[k for k in delay_at if 0 <= k < n]] = True
    r = np.where(stop_mask, 0.0, radius)
    ld = np.where(stop_mask, 0.0, lead)
    length = np.r_[0.0, row_norms(np.diff(pts.p, axis=0))]
    _, _, theta = turn_geometry(pts.p)
    cos = np.cos(theta)
    start = pts.dep - ld
    duration = np.r_[0.0, (pts.arr[1:] - ld[1:]) - start[:-1]]
    dist = np.r_[0.0, length[1:] + r[:-1] * cos[:-1] - r[1:]]
    dist = np.maximum(dist, 0.25 * length)
    bad = np.flatnonzero((duration[1:] <= 0) & (length[1:] > 0))
    if len(bad):
        raise fail(uav, f"a leg ending at {pts.arr[bad[0] + 1]:.2f} s has no time to be flown")
    release = np.full(n, np.nan)
    residual = np.zeros(n)
    for k, sy in delay_at.items():
        if 0 <= k < n and sy.release is not None:
            release[k], residual[k] = sy.release, sy.residual
    chain = LegChain(
        stop_mask,
        pts.arr,
        pts.dep,
        r,
        ld,
        cos,
        theta,
        length,
        dist,
        duration,
        np.asarray(caps, dtype=float),
        release,
        residual,
        float(accel),
    )
    speed, pred = sequential(chain, memo)
    return stop_mask.tolist(), speed, pred
