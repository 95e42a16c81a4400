"""Flyable, synchronised, separated trajectories for a FleetPlan (paper Section 6).

:func:`build_trajectories` takes the routes and schedule of the planning core
(timed waypoints, ``trajectory=None``) and gives every UAV a minimum-snap
piecewise polynomial (degree 7, segment times fixed by the schedule) that

- passes every waypoint at its time, at rest (v = a = j = 0) at the start, the
  end, every launch slot, every ``stop`` waypoint and every hold, and flies
  through the others with continuity up to the sixth derivative;
- respects |v| <= v_cruise, |v| <= v_chall for the son inside its zone and
  |a| <= max_acceleration everywhere: every interval between synchronisation
  points (zone entries and exits and the points of side fathers, whose times
  never move; all of them stops) is timed by an S-curve speed profile within
  its own total time, with knots of prescribed velocity and acceleration (kind
  ``vertex``) at the profile's phase changes; an interval that still breaks a
  limit is re-timed more carefully, and a flown-through corner that keeps
  breaking one becomes a stop. The timing stage gives every interval at least
  1.2 times its fastest feasible flight, so there is always room for this;
- never enters an inflated obstacle or a zone it may not enter (more than
  ``collision_tolerance``): vertices on the straight path with eq. 10 times
  (Figure 9), then pinned tangents, then stops where legs hug an inflated wall;
- keeps every other UAV, parked ones included, at least the scenario's
  ``min_separation`` away at all times (:mod:`.deconflict`: a stretch of one
  UAV's path passed earlier or later between two of its stops, or flown higher).

A plan that cannot meet this raises :class:`~gcsplan.errors.PlanningError`;
nothing else reaches the exporter. The maths is in :mod:`.minsnap`, the knots in
:mod:`.knots`, the repairs in :mod:`.repair`, :mod:`.limits`, :mod:`.retime` and
:mod:`.speed_profile`, the separation in :mod:`.deconflict`, :mod:`.shift`,
:mod:`.lift` and :mod:`.separation`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError, PlanningError
from .deconflict import SeparationParams, deconflict
from .knots import Knot
from .lift import Lifter
from .model import FleetPlan, Trajectory, UavPlan, ZonePlan
from .repair import RepairParams, fit_route
from .separation import pair_separations
from .shift import Flight, TimeBounds, time_bounds

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import Scenario
    from .obstacles import ObstacleField

__all__ = ["SYNC_KINDS", "TrajectoryParams", "build_trajectories", "route_knots"]

SYNC_KINDS = frozenset({"entry", "exit", "father"})
"""Waypoint kinds whose arrival and departure times are synchronisation times."""


@dataclass(frozen=True)
class TrajectoryParams:
    """Settings of the trajectory stage.

    Parameters
    ----------
    sample_spacing : float
        Largest distance (m) between collision-check samples along a trajectory, in (0, 0.5].
    collision_tolerance : float
        Depth (m) of intrusion into an inflated obstacle that still counts as clear
        (the trajectory then keeps at least ``safety_margin - collision_tolerance``
        from the obstacle itself); samples deeper than half of it are repaired, so
        that between samples it holds too; >= 0.
    separation_step : float
        Sampling step (s) of the UAV-to-UAV separation check, in (0, 0.1].
    max_collision_passes, max_retimes : int
        Bounds on the repair passes for collisions, and on the re-timings of one
        interval between synchronisation points, >= 1.
    speed_design, accel_design : float
        Fractions of the speed and acceleration limits a re-timed interval plans
        with (the polynomial's own overshoot takes the rest), in (0, 1].
    min_cruise : float
        Shortest cruise phase (m) that gets its own cruise knots when re-timing.
    """

    sample_spacing: float = 0.5
    collision_tolerance: float = 0.05
    separation_step: float = 0.1
    max_collision_passes: int = 12
    max_retimes: int = 6
    speed_design: float = 0.95
    accel_design: float = 0.9
    min_cruise: float = 1.0

    def __post_init__(self) -> None:
        def bad(name: str, rule: str) -> ParameterError:
            return ParameterError(f"{name}: expected {rule}, got {getattr(self, name)!r}")

        if not 0 < self.sample_spacing <= 0.5:
            raise bad("sample_spacing", "a value in (0, 0.5] m")
        if not self.collision_tolerance >= 0:
            raise bad("collision_tolerance", "a value >= 0 m")
        if not 0 < self.separation_step <= 0.1:
            raise bad("separation_step", "a value in (0, 0.1] s")
        for name in ("max_collision_passes", "max_retimes"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise bad(name, "an integer >= 1")
        for name in ("speed_design", "accel_design"):
            if not 0 < getattr(self, name) <= 1:
                raise bad(name, "a fraction in (0, 1]")
        if not self.min_cruise > 0:
            raise bad("min_cruise", "a value > 0 m")

    def separation(self) -> SeparationParams:
        """The matching :class:`SeparationParams`."""
        return SeparationParams(step=self.separation_step)

    def repair(self) -> RepairParams:
        """The matching :class:`RepairParams`."""
        return RepairParams(
            spacing=self.sample_spacing,
            collision_tolerance=self.collision_tolerance,
            max_collision_passes=self.max_collision_passes,
            max_retimes=self.max_retimes,
            speed_design=self.speed_design,
            accel_design=self.accel_design,
            min_cruise=self.min_cruise,
        )


def route_knots(
    uav: UavPlan, zones: Sequence[ZonePlan], cruise_speed: float, challenging_speed: float
) -> list[Knot]:
    """The knots of one UAV's route: rest, synchronisation and the speed limit of each leg.

    The synchronisation knots are the zone entries and exits and the points of
    hovering fathers (a flyover father's point is only a point of its crossing).
    A leg is the son's leg inside its zone (limit ``challenging_speed``) from the
    zone's ``entry`` waypoint to its ``exit`` waypoint, or, for a route without
    them, between two consecutive waypoints of that zone; every other leg has the
    limit ``cruise_speed``.
    """
    son_of = {z.id for z in zones if z.son == uav.id}
    hovers = {z.id for z in zones for f in z.fathers if f.uav == uav.id and f.mode == "hover"}
    wps = uav.waypoints
    last = len(wps) - 1
    inside: str | None = None
    knots = []
    for i, w in enumerate(wps):
        if w.kind == "entry" and w.zone in son_of:
            inside = w.zone
        elif w.kind == "exit" and w.zone == inside:
            inside = None
        leg_zone = inside
        if leg_zone is None and i < last and w.zone in son_of and wps[i + 1].zone == w.zone:
            leg_zone = w.zone
        rest = w.stop or w.hold > 0 or w.kind == "slot" or i in (0, last)
        knots.append(
            Knot(
                waypoint=w,
                rest=rest,
                sync=w.kind in ("entry", "exit") or (w.kind == "father" and w.zone in hovers),
                leg_limit=challenging_speed if leg_zone is not None else cruise_speed,
                leg_zone=leg_zone,
            )
        )
    return knots


def _where(u: UavPlan) -> tuple[float, float, float]:
    """Where a UAV that does not fly stays: its only waypoint, or its slot."""
    return u.waypoints[0].enu if u.waypoints else u.home


class _Blocker:
    """Penetration depth into what blocks one UAV: its obstacle field, and the ground."""

    def __init__(self, field: ObstacleField, uav: int, sons: Mapping[str, int]) -> None:
        self.field, self.uav, self.sons = field, uav, sons

    def depth(self, points: np.ndarray) -> np.ndarray:
        d = np.maximum(0.0, -points[:, 2])
        inside = self.field.inside(points, self.uav, self.sons)
        if np.any(inside):
            clear = self.field.clearance(points[inside], self.uav, self.sons)
            d[inside] = np.maximum(d[inside], -clear)
        return d

    def name(self, point: np.ndarray) -> str:
        which = self.field.which(point[None, :], self.uav, self.sons)[0]
        if which is None:
            return "the ground" if point[2] < 0 else "an obstacle"
        kind = next(p.kind for p in self.field.prisms if p.id == which)
        return f"{'zone' if kind == 'zone' else kind.replace('_', '-')} {which}"


def _parked(point: Sequence[float], until: float) -> Trajectory:
    """A UAV that never leaves its slot, as a constant trajectory (for the separation check)."""
    coef = np.zeros((3, 1, 8))
    coef[:, 0, 0] = point
    return Trajectory(start_time=0.0, segment_times=np.array([max(until, 1e-3)]), coefficients=coef)


def build_trajectories(
    scenario: Scenario,
    plan: FleetPlan,
    params: TrajectoryParams | None = None,
    field: ObstacleField | None = None,
) -> FleetPlan:
    """A new plan with a repaired, limit-checked, separated trajectory for every UAV.

    Per UAV: ``trajectory``, ``max_speed``, ``max_acceleration``, the waypoints
    with the repair vertices (kind ``vertex``) inserted and re-timed waypoints
    where an interval was re-timed or shifted for separation, and ``flight_time``
    (landing time). Top level: ``mission_time``, ``min_separation`` (m, all pairs,
    sampled at ``separation_step`` and refined; at least the scenario's
    ``min_separation``), ``timings["trajectory"]`` (s) and, in ``metrics``,
    ``separation`` (required distance, closest pair, time and the moves made) and
    ``trajectory_repairs`` (per UAV).

    A UAV whose route never leaves its slot (fewer than two waypoints) keeps
    ``trajectory=None`` and zero maxima; it still counts, parked, in the separation.

    Parameters
    ----------
    scenario : Scenario
        The scenario the plan was made for (limits, obstacles, margins).
    plan : FleetPlan
        Routes and schedule from the planning core.
    params : TrajectoryParams, optional
        Sampling, tolerances and repair bounds.
    field : ObstacleField, optional
        The scenario's inflated obstacles if the caller has them already (built
        from ``scenario`` otherwise).

    Raises
    ------
    PlanningError
        A UAV's trajectory cannot be made collision-free within its limits without
        moving a synchronisation time (the message names UAV, place or time, limit
        and value), or two UAVs cannot be kept ``min_separation`` apart (the message
        names both, the time and the place).
    """
    prm = params or TrajectoryParams()
    start = time.perf_counter()
    if field is None:
        from .obstacles import ObstacleField  # the planning core's geometry

        field = ObstacleField.from_scenario(scenario)
    sons = {z.id: z.son for z in plan.zones if z.son is not None}
    fleet = scenario.fleet
    repair_params = prm.repair()
    service = {t.id: t.service_time for t in scenario.targets}
    zone_times = {
        z.id: (float(z.entry), float(z.exit))
        for z in plan.zones
        if z.entry is not None and z.exit is not None
    }
    flights: list[Flight | None] = []
    lifters: list[Lifter | None] = []
    repairs: list[dict[str, Any]] = []
    for u in plan.uavs:
        if len(u.waypoints) < 2:
            flights.append(None)
            lifters.append(None)
            continue
        knots = route_knots(u, plan.zones, fleet.cruise_speed, fleet.challenging_speed)
        blocker = _Blocker(field, u.id, sons)
        fit = fit_route(
            knots, u.id, fleet.max_acceleration, blocker.depth, blocker.name, repair_params
        )
        hovers = frozenset(
            z.id for z in plan.zones for f in z.fathers if f.uav == u.id and f.mode == "hover"
        )

        def bounds(ks: tuple[Knot, ...], hovers: frozenset[str] = hovers) -> TimeBounds:
            return time_bounds(ks, service, zone_times, hovers)

        sol = fit.solved
        if sol.points is None or sol.arrival is None or sol.departure is None:
            flight = Flight(
                u.id, fit.knots, sol.coef, sol.tau, sol.speed, sol.accel, bounds(fit.knots)
            )
        else:  # the solve has the knots' arrays and the trajectory already
            times = (sol.arrival, sol.departure)
            flight = Flight(
                u.id, fit.knots, sol.coef, sol.tau, sol.speed, sol.accel,
                time_bounds(fit.knots, service, zone_times, hovers, times),
            ).known(sol.trajectory, sol.points, *times)
        flights.append(flight)
        lifters.append(
            Lifter(
                u.id,
                partial(field.segments_clear, uav=u.id, sons=sons),
                blocker.depth,
                blocker.name,
                fleet.max_acceleration,
                repair_params,
                bounds,
                frozenset(z for z, son in sons.items() if son == u.id),
                hovers,
            )
        )
        repairs.append(
            {
                "uav": u.id,
                "collision_vertices": fit.collision_vertices,
                "stops_added": fit.stops_added,
                "cruise_vertices": sum(1 for k in fit.knots if k.origin == "ramp"),
                "retimed_intervals": fit.retimed_intervals,
                "passes": fit.passes,
            }
        )
    required = scenario.planning.separation
    ids = [u.id for u in plan.uavs]

    def lift(k: int, f: Flight, t1: float, t2: float, dz: float) -> Flight | None:
        lifter = lifters[k]
        return None if lifter is None else lifter.lift(f, t1, t2, dz)

    flights, shifts, lifts, sampled = deconflict(
        ids, flights, [_where(u) for u in plan.uavs], required, fleet.max_acceleration,
        prm.separation(), lift,
    )
    uavs = []
    for u, f in zip(plan.uavs, flights, strict=True):
        if f is None:
            uavs.append(replace(u, trajectory=None, max_speed=0.0, max_acceleration=0.0))
            continue
        tr = f.trajectory
        uavs.append(
            replace(
                u,
                waypoints=tuple(k.waypoint for k in f.knots),
                trajectory=tr,
                max_speed=float(np.max(f.speed)),
                max_acceleration=float(np.max(f.accel)),
                flight_time=tr.end_time,
            )
        )
    end = max((u.trajectory.end_time for u in uavs if u.trajectory is not None), default=0.0)
    flown = [u.trajectory if u.trajectory is not None else _parked(_where(u), end) for u in uavs]
    pairs = pair_separations(ids, flown, prm.separation_step, required, sampled)
    metrics = dict(plan.metrics)
    metrics["warnings"] = list(metrics.get("warnings", []))
    if pairs and pairs[0].distance < required:
        s = pairs[0]
        x, y, z = flown[ids.index(s.uav_a)].evaluate(s.time)
        raise PlanningError(
            f"UAV {s.uav_a} and UAV {s.uav_b} come within {s.distance:.2f} m of each other at "
            f"t = {s.time:.1f} s near ({x:.1f}, {y:.1f}, {z:.1f}) m (min_separation "
            f"{required:g} m) between the samples of the separation search"
        )
    if pairs:
        closest = pairs[0]
        metrics["separation"] = {
            "required": required,
            "uavs": [closest.uav_a, closest.uav_b],
            "distance": closest.distance,
            "time": closest.time,
            "moves": shifts + lifts,
            "shifts": shifts,
            "lifts": lifts,
        }
    metrics["trajectory_repairs"] = repairs
    timings = dict(plan.timings)
    timings["trajectory"] = time.perf_counter() - start
    return replace(
        plan,
        uavs=tuple(uavs),
        mission_time=max((u.flight_time for u in uavs), default=0.0),
        min_separation=pairs[0].distance if pairs else None,
        timings=timings,
        metrics=metrics,
    )
