"""Per-UAV geofence: the no-fly zones and the challenging zones a UAV may not enter.

An autopilot's polygon fence is two-dimensional: an exclusion polygon forbids its whole footprint
at every altitude. The planner, though, lets a UAV fly over a prism (above its ceiling plus the
safety margin), and a top father flies over its zone. So a polygon goes into a UAV's fence only
if that UAV's planned trajectory never crosses its footprint; the others are listed as skipped
(with the reason) so that an operator knows which areas the fence does not guard for that UAV.

Fences hold the exterior ring only (a fence cannot carry holes; a UAV flying in a hole of a
polygon crosses its exterior ring and the polygon is skipped for it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from gcsplan.geodesy import deg_to_e7
from gcsplan.planning.model import FleetPlan, UavPlan

from .items import MavCmd, MavFrame, MissionItem, MissionType

__all__ = ["FencePolygon", "fence_items", "fence_polygons"]

#: Trajectory sample step (s) for the "does this UAV cross the footprint" test.
_SAMPLE_DT = 0.1


@dataclass(frozen=True)
class FencePolygon:
    """One exclusion polygon: where it comes from and its vertices.

    ``ring_e7`` holds ``(lat, lon)`` in degE7, not closed (the first vertex is not repeated);
    ``skipped`` is empty for a polygon in the fence, else why it is left out for this UAV.
    """

    id: str
    kind: str
    """``"no_fly"`` or ``"zone"``."""
    ring_e7: tuple[tuple[int, int], ...]
    skipped: str = ""


def _open_ring(coords: tuple[tuple[float, float], ...]) -> np.ndarray:
    ring = np.asarray(coords, dtype=float)
    if len(ring) > 1 and np.allclose(ring[0], ring[-1]):
        ring = ring[:-1]
    return ring


def fence_polygons(plan: FleetPlan, uav: UavPlan) -> tuple[FencePolygon, ...]:
    """The exclusion polygons for one UAV, kept and skipped, in a stable order.

    No-fly obstacles come first (buildings are not fenced: there are many, and the planner
    already keeps every path clear of them), then challenging zones in which this UAV is not
    the son.
    """
    s = plan.scenario
    frame = s.frame
    sons = {z.id: z.son for z in plan.zones}
    candidates: list[tuple[str, str, tuple[tuple[float, float], ...]]] = [
        (o.id, "no_fly", o.footprint) for o in s.obstacles if o.kind == "no_fly"
    ]
    candidates += [(z.id, "zone", z.footprint) for z in s.zones if sons.get(z.id) != uav.id]
    xy = None
    if uav.trajectory is not None and candidates:  # (no polygon: no samples needed)
        tr = uav.trajectory
        n = max(2, int(np.ceil((tr.end_time - tr.start_time) / _SAMPLE_DT)) + 1)
        xy = tr.evaluate(np.linspace(tr.start_time, tr.end_time, n))[:, :2]
    out = []
    for pid, kind, coords in candidates:
        ring = _open_ring(coords)
        if len(ring) < 3:
            continue
        skipped = ""
        if xy is not None:
            inside = shapely.contains_xy(Polygon(ring), xy[:, 0], xy[:, 1])
            if np.any(inside):
                skipped = "the planned path flies over it"
        lat, lon, _ = frame.to_geodetic(np.column_stack([ring, np.zeros(len(ring))]))
        la, lo = np.atleast_1d(deg_to_e7(lat)), np.atleast_1d(deg_to_e7(lon))
        ring_e7 = tuple((int(a), int(b)) for a, b in zip(la, lo, strict=True))
        out.append(FencePolygon(id=pid, kind=kind, ring_e7=ring_e7, skipped=skipped))
    return tuple(out)


def fence_items(polygons: tuple[FencePolygon, ...]) -> tuple[MissionItem, ...]:
    """FENCE_POLYGON_VERTEX_EXCLUSION items (mission_type 1) of the kept polygons.

    One item per vertex, frame MAV_FRAME_GLOBAL, param1 = the polygon's vertex count, z = 0,
    autocontinue 0: what QGroundControl and MAVSDK produce from a ``.plan`` geoFence.
    """
    items: list[MissionItem] = []
    for poly in polygons:
        if poly.skipped:
            continue
        for lat, lon in poly.ring_e7:
            items.append(
                MissionItem(
                    seq=len(items),
                    frame=int(MavFrame.GLOBAL),
                    command=int(MavCmd.FENCE_POLYGON_VERTEX_EXCLUSION),
                    autocontinue=0,
                    param1=float(len(poly.ring_e7)),
                    x=lat,
                    y=lon,
                    z=0.0,
                    mission_type=int(MissionType.FENCE),
                )
            )
    return tuple(items)
