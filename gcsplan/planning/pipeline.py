"""The planning pipeline: scenario in, FleetPlan out.

:func:`plan_mission` is the whole pipeline (routes, schedule, trajectories);
:func:`plan_routes` stops after timing. Each runs one small function per stage
and records the compute time of each in ``FleetPlan.timings`` (seconds):

``edges``       obstacle field, father candidates, edge table (Section 3);
``assignment``  insertion with sons and fathers (Sections 4, 4.1, 4.2);
``improve``     local search (skipped with ``improve=False``);
``fathers``     father points slid off their son's way in and out;
``slots``       launch/landing slots and waypoint sequences;
``timing``      synchronised schedule (Section 5);
``trajectory``  minimum-snap trajectories with collision and limit repair (Section 6),
                and the separation of the UAVs (:func:`plan_mission` only).

:func:`run_stages` exposes the intermediate objects for tools that want them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from shapely.geometry import Polygon

from ..errors import PlanningError
from ..scenario.model import Scenario
from .assignment import ZoneSpec, assign
from .edges import EdgeTable
from .fathers import ZoneGeometry, all_face_candidates
from .improve import improve_routes
from .legs import RawWaypoint, expand_route, fleet_depot_legs
from .model import FatherRole, FleetPlan, UavPlan, ZonePlan
from .obstacles import ObstacleField
from .routes import PointInfo, Routes
from .settle import settle_fathers, swap_crowding_fathers
from .slots import assign_slots, slot_positions
from .summary import summarise
from .timing import Schedule, time_routes

__all__ = ["Stages", "plan_mission", "plan_routes", "run_stages"]

T = TypeVar("T")


@contextmanager
def _stage(timings: dict[str, float], name: str) -> Iterator[None]:
    t0 = time.perf_counter()
    try:
        yield
    finally:
        timings[name] = timings.get(name, 0.0) + time.perf_counter() - t0


@dataclass
class Stages:
    """Everything the stages produced, for reports, benchmarks and the trajectory stage."""

    scenario: Scenario
    obstacles: ObstacleField
    table: EdgeTable
    routes: Routes
    zones: dict[str, ZoneSpec]
    slots: np.ndarray | None = None
    legs: list[list[RawWaypoint]] = field(default_factory=list)
    schedule: Schedule | None = None
    timings: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)


def _spacing(scenario: Scenario) -> float:
    """Metres between neighbouring slots and between fathers sharing a face: the slot
    spacing, or more where the required separation (and half a metre) needs it."""
    return max(scenario.planning.slot_spacing, scenario.planning.separation + 0.5)


# ---------------------------------------------------------------------- stage: edges
def _zone_members(scenario: Scenario) -> dict[str, list[str]]:
    members: dict[str, list[str]] = {}
    for z in scenario.zones:
        ids = list(z.target_ids)
        ids += [t.id for t in scenario.targets if t.zone == z.id and t.id not in ids]
        if ids:
            members[z.id] = ids
    return members


def _check_points(scenario: Scenario, field: ObstacleField, members: dict[str, list[str]]) -> None:
    """The depot and every target outside every inflated obstacle (a target may be in its own
    zone), in one vectorised query."""
    where = {t: z for z, ids in members.items() for t in ids}
    pts = np.array([scenario.depot.position] + [t.position for t in scenario.targets], float)
    pi, ki = field._point_hits(pts)
    own = [None] + [where.get(t.id) for t in scenario.targets]
    for p, k in sorted(zip(pi.tolist(), ki.tolist(), strict=True)):
        if field.zone_ids[k] is not None and field.zone_ids[k] == own[p]:
            continue
        what = "depot" if p == 0 else f"target {scenario.targets[p - 1].id}"
        raise PlanningError(
            f"{what} at {tuple(round(float(c), 1) for c in pts[p])} m lies inside "
            f"{field.ids[k]} (obstacles inflated by {field.margin:g} m)"
        )


def stage_edges(scenario: Scenario) -> tuple[ObstacleField, EdgeTable, list[PointInfo],
                                             dict[str, ZoneSpec]]:
    """Obstacle field, father candidates and the edge table of depot, targets and candidates."""
    field_ = ObstacleField.from_scenario(scenario)
    members = _zone_members(scenario)
    m = scenario.fleet.uavs
    for z in scenario.zones:
        if z.id in members and z.fathers + 1 > m:
            raise PlanningError(
                f"zone {z.id}: needs {z.fathers} father(s) and a son, but the fleet has only "
                f"{m} UAV(s)"
            )
    _check_points(scenario, field_, members)
    where = {t: z for z, ids in members.items() for t in ids}
    pts: list[tuple[float, float, float]] = [scenario.depot.position]
    pts += [t.position for t in scenario.targets]
    info = [PointInfo("depot")] + [
        PointInfo("target", where.get(t.id), t.id) for t in scenario.targets
    ]
    zone_of: list[str | None] = [None]
    zone_of += [where.get(t.id) for t in scenario.targets]
    geo = []
    for z in scenario.zones:
        if z.id in members:
            bary = np.mean([scenario.target(t).position for t in members[z.id]], axis=0)
            geo.append(ZoneGeometry(z.id, z.footprint, z.floor, z.ceiling,
                                    (float(bary[0]), float(bary[1]), float(bary[2])),
                                    int(z.fathers)))
    faces = all_face_candidates(geo, field_, spacing=_spacing(scenario))
    face_points: dict[str, list[list[list[int]]]] = {}
    for zid, fl in faces.items():
        face_points[zid] = []
        for fc in fl:
            groups = []
            for group in fc.points:
                idx = []
                for p in group:
                    idx.append(len(pts))
                    pts.append(p)
                    info.append(PointInfo("father", zid, f"{zid}:{fc.face}"))
                    zone_of.append(None)
                groups.append(idx)
            face_points[zid].append(groups)
    # nobody's path passes through a father point: a father may hover there meanwhile
    via = [p.kind != "father" for p in info]
    table = EdgeTable(field_, np.asarray(pts, dtype=float), zone_of, via)
    n_t = len(scenario.targets)
    reach = table.lengths[0, 1 : n_t + 1]
    for t, d in zip(scenario.targets, reach, strict=True):
        if not np.isfinite(d):
            raise PlanningError(f"target {t.id}: no obstacle-free path reaches it from the depot")
    specs: dict[str, ZoneSpec] = {}
    for z in scenario.zones:
        if z.id not in members:
            continue
        ok = [
            k for k, fc in enumerate(faces[z.id])
            if np.isfinite(table.lengths[0, face_points[z.id][k][0][0]])
        ]
        specs[z.id] = ZoneSpec(
            id=z.id,
            targets=tuple(1 + [t.id for t in scenario.targets].index(t) for t in members[z.id]),
            fathers=int(z.fathers),
            faces=tuple(faces[z.id][k] for k in ok),
            face_points=tuple(tuple(tuple(g) for g in face_points[z.id][k]) for k in ok),
        )
    return field_, table, info, specs


# ---------------------------------------------------------------------- stage: assignment
def stage_assignment(scenario: Scenario, table: EdgeTable, info: list[PointInfo],
                     zones: dict[str, ZoneSpec]) -> Routes:
    """Sections 4, 4.1, 4.2: routes with sons and fathers."""
    routes = Routes(table, info, scenario.fleet.uavs, max(scenario.planning.safety_margin, 1.0))
    targets = list(range(1, len(scenario.targets) + 1))
    assign(routes, targets, zones, scenario.planning.alpha_min, scenario.planning.alpha_max)
    return routes


# ---------------------------------------------------------------------- stage: fathers
def stage_settle(scenario: Scenario, field_: ObstacleField, routes: Routes,
                 zones: dict[str, ZoneSpec]) -> int:
    """Slide father points that crowd their son's way in or out (see :mod:`.settle`)."""
    zgeo = {z.id: (z.footprint, z.floor, z.ceiling) for z in scenario.zones}
    faces = {
        zid: [(f.face, f.mode, f.points[0][0]) for f in spec.faces]
        for zid, spec in zones.items()
    }
    margin = scenario.planning.safety_margin
    clearance = 2.0 * max(margin, scenario.planning.separation, 1.0)
    moved = settle_fathers(routes, zgeo, field_, clearance, _spacing(scenario), faces)
    return moved + swap_crowding_fathers(routes, clearance)


# ---------------------------------------------------------------------- stage: slots + legs
def stage_slots(scenario: Scenario, field_: ObstacleField, routes: Routes
                ) -> tuple[np.ndarray, list[list[RawWaypoint]]]:
    """Launch slots for every UAV and the untimed waypoint sequences."""
    m = routes.m
    depot = np.asarray(scenario.depot.position, dtype=float)
    extra = max(3, min(8, 64 // m))  # spare slots give the assignment room to avoid crossings
    slots = slot_positions(depot, m, _spacing(scenario), field_, extra=extra)
    which = assign_slots(slots, [routes.polyline(h) for h in range(m)], depot, routes.vertical)
    zgeo: dict[str, tuple[Polygon, float, float]] = {
        z.id: (z.footprint, z.floor, z.ceiling) for z in scenario.zones
    }
    service = {1 + k: t.service_time for k, t in enumerate(scenario.targets)}
    modes = {slot.point: slot.mode for v in routes.fathers.values() for _, slot in v}
    mine = [slots[which[h]] for h in range(m)]
    depot_legs = fleet_depot_legs(routes, mine, depot, field_)
    legs = [
        expand_route(routes, h, mine[h], depot, field_, zgeo, service, modes, depot_legs[h])
        for h in range(m)
    ]
    return slots[which], legs


# ---------------------------------------------------------------------- stage: timing
def stage_timing(scenario: Scenario, routes: Routes, legs: list[list[RawWaypoint]]) -> Schedule:
    """Section 5: synchronised times for every waypoint."""
    fathers = {z: [(h, s.mode) for h, s in v] for z, v in routes.fathers.items()}
    return time_routes(legs, routes.sons, fathers, scenario.fleet.cruise_speed,
                       scenario.fleet.challenging_speed, scenario.fleet.max_acceleration)


# ---------------------------------------------------------------------- assembly
def _timed(timings: dict[str, float], name: str, fn: Callable[[], T]) -> T:
    with _stage(timings, name):
        return fn()


def run_stages(scenario: Scenario, *, improve: bool | None = None) -> Stages:
    """Run every stage up to timing and keep the intermediate results."""
    timings: dict[str, float] = {}
    field_, table, info, zones = _timed(timings, "edges", lambda: stage_edges(scenario))
    routes = _timed(timings, "assignment", lambda: stage_assignment(scenario, table, info, zones))
    st = Stages(scenario, field_, table, routes, zones, timings=timings)
    st.metrics["insertion_longest"] = float(routes.lengths.max())
    st.metrics["insertion_total"] = float(routes.lengths.sum())
    use = scenario.planning.improve if improve is None else improve
    if use:
        st.metrics.update(_timed(timings, "improve", lambda: improve_routes(routes)))
    st.metrics["fathers_moved"] = _timed(
        timings, "fathers", lambda: stage_settle(scenario, field_, routes, zones)
    )
    st.slots, st.legs = _timed(timings, "slots", lambda: stage_slots(scenario, field_, routes))
    st.schedule = _timed(timings, "timing", lambda: stage_timing(scenario, routes, st.legs))
    return st


def build_plan(st: Stages) -> FleetPlan:
    """The FleetPlan of finished stages (trajectories not yet built)."""
    assert st.schedule is not None and st.slots is not None
    routes = st.routes
    uavs = []
    for h in range(routes.m):
        wps = st.schedule.waypoints[h]
        p = np.array([w.enu for w in wps])
        length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(wps) > 1 else 0.0
        uavs.append(
            UavPlan(
                id=h + 1,
                waypoints=wps,
                path_length=length,
                flight_time=float(wps[-1].arrival),
                home=(float(st.slots[h][0]), float(st.slots[h][1]), 0.0),
            )
        )
    timing = {z.id: z for z in st.schedule.zones}
    zplans = []
    for z in st.scenario.zones:
        if z.id not in routes.sons:
            zplans.append(ZonePlan(z.id, None, (), None, None))
            continue
        roles = tuple(
            FatherRole(
                uav=h + 1,
                point=tuple(float(c) for c in routes.table.points[s.point]),  # type: ignore[arg-type]
                face=s.face,
                mode=s.mode,  # type: ignore[arg-type]
            )
            for h, s in routes.fathers.get(z.id, [])
        )
        zt = timing[z.id]
        zplans.append(ZonePlan(z.id, routes.sons[z.id] + 1, roles, zt.entry, zt.exit))
    metrics = dict(st.metrics)
    metrics["route_lengths"] = [float(x) for x in routes.lengths]
    metrics["zone_order"] = [z.id for z in st.schedule.zones]
    return FleetPlan(
        scenario=summarise(st.scenario),
        uavs=tuple(uavs),
        zones=tuple(zplans),
        mission_time=max((u.flight_time for u in uavs), default=0.0),
        timings=dict(st.timings),
        metrics=metrics,
    )


def plan_routes(scenario: Scenario, *, improve: bool | None = None) -> FleetPlan:
    """Routes, roles and schedule for every UAV; ``trajectory`` left None.

    Parameters
    ----------
    scenario : Scenario
        A loaded scenario (ENU metres).
    improve : bool, optional
        Run the improvement phase; default ``scenario.planning.improve``. False
        reproduces the paper's insertion alone.

    Raises
    ------
    PlanningError
        A zone needs more fathers than the fleet can give, a target or the depot
        lies inside an obstacle, no path reaches a target, or the zone visits
        cannot be synchronised. The message names the zone or target.
    """
    return build_plan(run_stages(scenario, improve=improve))


def plan_mission(scenario: Scenario, *, improve: bool | None = None) -> FleetPlan:
    """The whole plan: routes, roles, schedule and a flyable trajectory per UAV.

    :func:`plan_routes`, then :func:`~gcsplan.planning.trajectory.build_trajectories`
    on the same inflated obstacles. The result respects every speed and acceleration
    limit, enters no obstacle and keeps every two UAVs at least the scenario's
    ``min_separation`` apart (``FleetPlan.min_separation`` is the closest approach);
    it is what the exporter takes.

    Raises
    ------
    PlanningError
        As :func:`plan_routes`, or when no trajectory repair meets the limits or
        clears the obstacles (the message names UAV, time or place, limit and value),
        or when two UAVs cannot be kept apart (it names both, the time and the place).
    """
    from .trajectory import build_trajectories

    st = run_stages(scenario, improve=improve)
    return build_trajectories(scenario, build_plan(st), field=st.obstacles)
