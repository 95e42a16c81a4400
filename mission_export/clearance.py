"""Obstacle clearance of what a vehicle flies: the straight legs between its mission items.

The plan's trajectory keeps out of every inflated obstacle (and of every challenging zone the
UAV may not enter), often touching the inflated boundary: the safety margin is already in the
inflation. A straight chord between two points of the trajectory does not inherit that (it
cuts the inside of every curve), nor does the path an autopilot flies past a waypoint it
accepts early (it cuts the corner), nor a vehicle's tracking error. :class:`FlightClearance`
answers, for one UAV and many segments at once:

- ``clear``: whether segments stay out of the plan's inflated obstacles, up to
  :data:`CLEARANCE_SLACK` (they are tested against the obstacles shrunk by it); the exporter
  guarantees this for every chord and corner cut where the plan itself is clear;
- ``clear_soft``: whether they also keep half a tracking margin from them, and ``nudge``, which
  moves points the route only passes away from the nearest obstacle until they have the
  margin: where the trajectory leaves room, the items keep off the inflated boundary.

It is built from the plan alone (:meth:`ObstacleField.from_summary` and the plan's zone to son
mapping); the exporter never re-plans.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike

from gcsplan.planning.model import FleetPlan
from gcsplan.planning.obstacles import InflatedPrism, ObstacleField

__all__ = ["CLEARANCE_SLACK", "FlightClearance", "PlanFields", "obstacle_field", "plan_fields"]

CLEARANCE_SLACK = 0.02
"""Metres a chord or a corner cut may reach into an inflated obstacle (numerical room)."""


def obstacle_field(plan: FleetPlan, slack: float = CLEARANCE_SLACK) -> ObstacleField:
    """The plan's inflated obstacles and zones, each shrunk by ``slack`` metres on every side
    (a prism that vanishes is left out)."""
    base = ObstacleField.from_summary(plan.scenario)
    prisms = []
    for p in base.prisms:
        foot = shapely.buffer(p.footprint, -slack, join_style="mitre") if slack > 0 else p.footprint
        parts = list(getattr(foot, "geoms", [foot]))
        floor = p.floor + slack if p.floor > 0 else p.floor
        ceiling = p.ceiling - slack
        if ceiling <= floor:
            continue
        for i, part in enumerate(g for g in parts if not g.is_empty and g.area > 0):
            prisms.append(
                InflatedPrism(
                    id=p.id if len(parts) == 1 else f"{p.id}~{i}",
                    kind=p.kind,
                    footprint=part,
                    floor=floor,
                    ceiling=ceiling,
                    source=p.source,
                    zone=p.zone,
                    has_targets=p.has_targets,
                )
            )
    return ObstacleField(prisms, base.margin)


@dataclass(frozen=True)
class PlanFields:
    """The obstacle fields of one plan the exporter checks against (built once per plan).

    ``base`` is the plan's inflated obstacles as planned (clearances, nudges); ``hard`` the
    same shrunk by :data:`CLEARANCE_SLACK` (what a chord or a corner cut must never enter);
    ``soft`` the same grown by half the tracking margin (what they keep out of where the
    trajectory leaves room).
    """

    base: ObstacleField
    hard: ObstacleField
    soft: ObstacleField
    margin: float


def plan_fields(plan: FleetPlan, track_margin: float = 0.0) -> PlanFields:
    """The :class:`PlanFields` of ``plan`` for a tracking margin (m)."""
    base = ObstacleField.from_summary(plan.scenario)
    hard = obstacle_field(plan, CLEARANCE_SLACK)
    soft = obstacle_field(plan, -0.5 * track_margin) if track_margin > 0 else hard
    return PlanFields(base, hard, soft, float(track_margin))


class FlightClearance:
    """Segment tests and clearances for one UAV against the plan's obstacles.

    Parameters
    ----------
    fields : PlanFields
        The plan's obstacle fields (:func:`plan_fields`).
    uav : int
        The UAV: zones it is the son of do not block it.
    sons : mapping of zone id to UAV id
        The plan's sons.
    """

    def __init__(self, fields: PlanFields, uav: int, sons: Mapping[str, int]) -> None:
        self.fields = fields
        self.uav = uav
        self.sons = dict(sons)
        self.unclear: list[tuple[float, float]] = []
        """Time spans (s) where the plan's trajectory itself enters an obstacle: the items
        follow it there as planned, without margins or corner checks."""

    def near_unclear(self, t: ArrayLike, slack: float = 1.0) -> np.ndarray:
        """True for the times within ``slack`` s of a span where the plan is not clear."""
        tt = np.asarray(t, dtype=float)
        out = np.zeros(tt.shape, dtype=bool)
        for a, b in self.unclear:
            out |= (tt >= a - slack) & (tt <= b + slack)
        return out

    @classmethod
    def for_uav(
        cls, plan: FleetPlan, uav: int, fields: PlanFields | None = None
    ) -> FlightClearance:
        """The clearance of ``uav`` in ``plan`` (``fields`` from :func:`plan_fields`)."""
        sons = {z.id: z.son for z in plan.zones if z.son is not None}
        return cls(fields if fields is not None else plan_fields(plan), uav, sons)

    @property
    def margin(self) -> float:
        """The tracking margin (m) chords keep where they can."""
        return self.fields.margin

    def _segments(self, field: ObstacleField, a: ArrayLike, b: ArrayLike) -> np.ndarray:
        pa = np.asarray(a, dtype=float).reshape(-1, 3)
        pb = np.asarray(b, dtype=float).reshape(-1, 3)
        if len(pa) == 0:
            return np.zeros(0, dtype=bool)
        return field.segments_clear(pa, pb, self.uav, self.sons)

    def clear(self, a: ArrayLike, b: ArrayLike) -> np.ndarray:
        """True where the segment ``a[i] -> b[i]`` (ENU m, (N, 3)) enters no obstacle that
        blocks this UAV by more than :data:`CLEARANCE_SLACK`."""
        return self._segments(self.fields.hard, a, b)

    def clear_soft(self, a: ArrayLike, b: ArrayLike) -> np.ndarray:
        """True where the segment also keeps half the tracking margin from every obstacle."""
        return self._segments(self.fields.soft, a, b)

    def blocking(self, a: ArrayLike, b: ArrayLike) -> list[str | None]:
        """Per segment, the id of an obstacle it enters (beyond the slack), or None."""
        pa = np.asarray(a, dtype=float).reshape(-1, 3)
        pb = np.asarray(b, dtype=float).reshape(-1, 3)
        if len(pa) == 0:
            return []
        found = self.fields.hard.blocking(pa, pb, self.uav, self.sons)
        return [None if f is None else f.split("~")[0] for f in found]

    def clearance(self, points: ArrayLike) -> np.ndarray:
        """Signed distance (m) of each point to the nearest obstacle that blocks this UAV."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return self.fields.base.clearance(p, self.uav, self.sons, max_distance=5.0)

    def nudge(self, points: ArrayLike, rounds: int = 3) -> np.ndarray:
        """The points moved away from the nearest obstacle until each has the tracking margin
        of clearance (or as far as it gets: a point between two obstacles stays where it
        is best; a move that lowers the clearance is not made). Moves are at most the margin."""
        p = np.asarray(points, dtype=float).reshape(-1, 3).copy()
        want = self.margin
        if want <= 0 or len(p) == 0:
            return p
        start = p.copy()
        c = self.clearance(p)
        h = 0.02
        steps = np.vstack([np.eye(3), -np.eye(3)]) * h
        for _ in range(rounds):
            todo = np.flatnonzero(c < want - 1e-3)
            if len(todo) == 0:
                break
            q = (p[todo, None, :] + steps[None, :, :]).reshape(-1, 3)
            cq = self.clearance(q).reshape(len(todo), 6)
            grad = (cq[:, :3] - cq[:, 3:]) / (2 * h)
            norm = np.linalg.norm(grad, axis=1)
            ok = norm > 0.3  # a clear direction away from one obstacle
            todo, grad, norm = todo[ok], grad[ok], norm[ok]
            move = p[todo] + ((want - c[todo]) / norm)[:, None] * (grad / norm[:, None])
            off = np.linalg.norm(move - start[todo], axis=1)
            far = off > want
            move[far] = (
                start[todo][far] + (move[far] - start[todo][far]) * (want / off[far])[:, None]
            )
            c_new = self.clearance(move)
            better = c_new > c[todo]
            p[todo[better]] = move[better]
            c[todo[better]] = c_new[better]
        return p
