"""Hand-made FleetPlans for the export tests: three UAVs meeting at one challenging zone.

UAV 1 is the son of zone Z1 (it serves T1 inside it), UAV 2 serves T2 and then hovers at its
father point beside the zone, UAV 3 flies over the zone as a top father. Every UAV climbs
vertically from its own slot, flies quintic Hermite legs (curved where a pass-through velocity
is not along the chord), and descends back to its slot. Zone entry is one common time for the
three; the son's exit is the common exit time. ``make_hand_plan(seed)`` perturbs corner
positions, service times and speeds with a seeded generator; seed 0 is the unperturbed plan.
Limits (cruise speed, acceleration, the son's zone speed) are checked while building.
"""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from gcsplan.planning.model import (
    FatherRole,
    FleetPlan,
    ObstacleSummary,
    ScenarioSummary,
    Trajectory,
    UavPlan,
    Waypoint,
    ZonePlan,
    ZoneSummary,
)
from mission_export.manifest import read_manifest
from mission_export.wpl import read_wpl, upload_items

CRUISE = 5.0
CHALL = 2.0
ACCEL = 2.5
ZONE = ((50.0, 50.0), (70.0, 50.0), (70.0, 70.0), (50.0, 70.0))


def _quintic(p0, v0, p1, v1, T):
    """Coefficients (3, 6), powers ascending, from position and velocity at both ends (a = 0)."""
    m = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    out = np.zeros((3, 6))
    for ax in range(3):
        rhs = np.array([p1[ax] - p0[ax] - v0[ax] * T, v1[ax] - v0[ax], 0.0])
        c3, c4, c5 = np.linalg.solve(m, rhs)
        out[ax] = [p0[ax], v0[ax], 0.0, c3, c4, c5]
    return out


def _natural_time(d, mean):
    return max(d / mean, float(np.sqrt(5.8 * d / (0.8 * ACCEL))), 0.5)


class _Route:
    """A UAV's route: points with kind, hold, pass-through flag and the mean speed into it."""

    def __init__(self, uav, home):
        self.uav = uav
        self.home = np.array(home, float)
        self.pts = []

    def add(self, kind, enu, hold=0.0, through=False, mean=CRUISE / 2, ident=None, zone=None):
        self.pts.append(
            dict(
                kind=kind,
                enu=np.array(enu, float),
                hold=hold,
                through=through,
                mean=mean,
                id=ident,
                zone=zone,
                T=None,
            )
        )
        return len(self.pts) - 1

    def times(self):
        for i in range(1, len(self.pts)):
            p = self.pts[i]
            d = float(np.linalg.norm(p["enu"] - self.pts[i - 1]["enu"]))
            p["T"] = _natural_time(d, p["mean"])

    def arrival(self, k):
        t = 0.0
        for i in range(1, k + 1):
            t += self.pts[i - 1]["hold"] + self.pts[i]["T"]
        return t

    def stretch_to(self, k, t_target, legs):
        """Scale the ``legs`` segment times ending at point ``k`` so that it is reached at t."""
        now = self.arrival(k)
        span = sum(self.pts[i]["T"] for i in range(k - legs + 1, k + 1))
        f = (span + t_target - now) / span
        assert f > 0.3, "fixture: cannot stretch"
        for i in range(k - legs + 1, k + 1):
            self.pts[i]["T"] *= f

    def build(self, in_zone_limit=None):
        pts = self.pts
        n = len(pts)
        vel = [np.zeros(3) for _ in range(n)]
        for i in range(1, n - 1):
            if pts[i]["through"]:
                a, b = pts[i - 1]["enu"], pts[i + 1]["enu"]
                tangent = (b - a) / np.linalg.norm(b - a)
                d0 = np.linalg.norm(pts[i]["enu"] - a) / pts[i]["T"]
                d1 = np.linalg.norm(b - pts[i]["enu"]) / pts[i + 1]["T"]
                vel[i] = tangent * min(d0, d1)
        seg_t, coefs = [], []
        waypoints = []
        t = 0.0
        for i in range(n):
            p = pts[i]
            if i:
                T = p["T"]
                seg_t.append(T)
                coefs.append(_quintic(pts[i - 1]["enu"], vel[i - 1], p["enu"], vel[i], T))
                t += T
            arr = t
            if p["hold"] > 0:
                seg_t.append(p["hold"])
                c = np.zeros((3, 6))
                c[:, 0] = p["enu"]
                coefs.append(c)
                t += p["hold"]
            waypoints.append(
                Waypoint(
                    kind=p["kind"],
                    enu=tuple(p["enu"]),
                    arrival=arr,
                    departure=t,
                    id=p["id"],
                    stop=not p["through"],
                    zone=p["zone"],
                )
            )
        tr = Trajectory(0.0, np.array(seg_t), np.transpose(np.array(coefs), (1, 0, 2)))
        ts = np.linspace(0, tr.end_time, int(tr.end_time * 50) + 2)
        v = np.linalg.norm(tr.evaluate(ts, 1), axis=1)
        a = np.linalg.norm(tr.evaluate(ts, 2), axis=1)
        assert v.max() <= CRUISE and a.max() <= ACCEL, (self.uav, v.max(), a.max())
        if in_zone_limit is not None:
            t0, t1 = in_zone_limit
            inside = (ts >= t0) & (ts <= t1)
            assert v[inside].max() <= CHALL, (self.uav, v[inside].max())
        length = float(sum(np.linalg.norm(pts[i]["enu"] - pts[i - 1]["enu"]) for i in range(1, n)))
        return UavPlan(
            id=self.uav,
            waypoints=tuple(waypoints),
            path_length=length,
            flight_time=tr.end_time,
            home=tuple(self.home),
            trajectory=tr,
            max_speed=float(v.max()),
            max_acceleration=float(a.max()),
        )


def build_hand_plan(
    seed: int = 0, attribution: str | None = "© OpenStreetMap contributors"
) -> FleetPlan:
    """The three-UAV plan of the module docstring, perturbed by ``seed`` (0: none)."""
    rng = np.random.default_rng(seed)
    j = (lambda s: rng.uniform(-s, s)) if seed else (lambda s: 0.0)
    service1, service2 = 5.0 + abs(j(3.0)), 8.0 + abs(j(4.0))
    r1 = _Route(1, (0.0, 0.0, 0.0))
    r1.add("slot", (0, 0, 0))
    r1.add("slot", (0, 0, 10))
    r1.add("corner", (30 + j(5), 42 + j(5), 10 + j(2)), through=True)
    e1 = r1.add("entry", (50, 60, 10), through=True, mean=1.0, zone="Z1")
    r1.add("target", (60, 60 + j(4), 10), hold=service1, mean=0.9, ident="T1", zone="Z1")
    x1 = r1.add("exit", (70, 60, 10), through=True, mean=0.9, zone="Z1")
    r1.add("corner", (75 + j(4), 30 + j(5), 12), through=True)
    r1.add("slot", (0, 0, 10))
    r1.add("slot", (0, 0, 0))

    r2 = _Route(2, (5.0, 0.0, 0.0))
    r2.add("slot", (5, 0, 0))
    r2.add("slot", (5, 0, 10))
    r2.add("target", (20 + j(5), 80 + j(5), 15), hold=service2, ident="T2")
    f2 = r2.add("father", (47, 60, 10), hold=1.0, zone="Z1")
    r2.add("slot", (5, 0, 10))
    r2.add("slot", (5, 0, 0))

    r3 = _Route(3, (10.0, 0.0, 0.0))
    r3.add("slot", (10, 0, 0))
    r3.add("slot", (10, 0, 30))
    r3.add("corner", (30 + j(5), 58 + j(3), 30), through=True)
    e3 = r3.add("entry", (50, 60, 30), through=True, zone="Z1")
    r3.add("father", (60, 60, 30), through=True, zone="Z1")
    x3 = r3.add("exit", (70, 60, 30), through=True, zone="Z1")
    r3.add("corner", (90 + j(4), 40 + j(4), 30), through=True)
    r3.add("slot", (10, 0, 30))
    r3.add("slot", (10, 0, 0))

    for r in (r1, r2, r3):
        r.times()
    entry = max(r1.arrival(e1), r2.arrival(f2), r3.arrival(e3)) + 2.0 + abs(j(3.0))
    r1.stretch_to(e1, entry, 2)
    r2.stretch_to(f2, entry, 1)
    r3.stretch_to(e3, entry, 2)
    exit_ = r1.arrival(x1)
    r2.pts[f2]["hold"] = exit_ - entry
    r3.stretch_to(x3, exit_, 2)
    u1 = r1.build(in_zone_limit=(entry, exit_))
    uavs = (u1, r2.build(), r3.build())
    zones = (
        ZonePlan(
            "Z1",
            1,
            (
                FatherRole(2, (47.0, 60.0, 10.0), "side-3", "hover"),
                FatherRole(3, (60.0, 60.0, 30.0), "top", "flyover"),
            ),
            entry,
            exit_,
        ),
        ZonePlan("Z2", None, (), None, None),
    )
    square = lambda x0, y0, x1, y1: ((x0, y0), (x1, y0), (x1, y1), (x0, y1))  # noqa: E731
    scenario = ScenarioSummary(
        name="hand-made",
        origin={"lat": 40.857, "lon": 14.283, "alt": 20.0},
        ground_alt_amsl=20.0,
        depot=(5.0, -5.0, 0.0),
        targets={"T1": u1.waypoints[4].enu, "T2": uavs[1].waypoints[2].enu},
        obstacles=(
            ObstacleSummary(
                "B1",
                "building",
                square(100, 0, 120, 20),
                0.0,
                25.0,
                holes=(square(105, 5, 110, 10),),
            ),
            ObstacleSummary("N1", "no_fly", square(-40, 40, -20, 60), 0.0, 50.0),
            ObstacleSummary("N2", "no_fly", square(77, 46, 84, 53), 0.0, 15.0),
        ),
        zones=(
            ZoneSummary("Z1", ZONE, 0.0, 20.0, 2, ("T1",)),
            ZoneSummary("Z2", square(-30, -30, -10, -10), 0.0, 20.0, 1, ()),
        ),
        cruise_speed=CRUISE,
        challenging_speed=CHALL,
        max_acceleration=ACCEL,
        safety_margin=3.0,
        attribution=attribution,
    )
    mission_time = max(u.flight_time for u in uavs)
    return FleetPlan(scenario=scenario, uavs=uavs, zones=zones, mission_time=mission_time)


def hermite_cubics(pts: np.ndarray, vel: np.ndarray, times: np.ndarray) -> Trajectory:
    """Cubic segments through ``pts`` (N+1, 3) m with velocities ``vel`` (N+1, 3) m/s there,
    segment ``i`` lasting ``times[i]`` s: continuous position and velocity, from t = 0."""
    coefs = np.zeros((3, len(times), 4))
    for i, T in enumerate(times):
        p0, p1, v0, v1 = pts[i], pts[i + 1], vel[i], vel[i + 1]
        c2 = (3 * (p1 - p0) - (2 * v0 + v1) * T) / T**2
        c3 = (2 * (p0 - p1) + (v0 + v1) * T) / T**3
        coefs[:, i] = np.stack([p0, v0, c2, c3], axis=1)
    return Trajectory(0.0, times, coefs)


@pytest.fixture(scope="session")
def cubic_trajectory() -> Callable[[np.ndarray, np.ndarray, np.ndarray], Trajectory]:
    """:func:`hermite_cubics`, for tests that build random legs of their own."""
    return hermite_cubics


@pytest.fixture(scope="session")
def hand_plan() -> FleetPlan:
    """The unperturbed hand-made plan."""
    return build_hand_plan(0)


@pytest.fixture(scope="session")
def make_hand_plan() -> Callable[..., FleetPlan]:
    """A factory: ``make_hand_plan(seed)`` gives a perturbed variant."""
    return build_hand_plan


# ----------------------------------------------------------------------------------------------
# An independent point-mass flight of mission items, for the kinematic checks.


def _fly_leg(p0, p1, speed, vmax, accel, end, dt, t, trace, radius=0.0, turn=0.0):
    """Fly straight from p0 toward p1 by time steps; returns (time, speed, position) at the end.

    ``end`` is None to stop on p1 (braking at the constant rate that ends at rest on it), else
    the leg ends (the autopilot switches to the next one) once within ``radius`` of p1 or past
    it; on the way the speed stays below what the braking distance to a corner of ``turn``
    radians allows (``sqrt(a radius / sin(turn / 2))`` at p1).
    """
    length = float(np.linalg.norm(p1 - p0))
    if length < 1e-9:
        return t, (0.0 if end is None else speed), p1
    u = (p1 - p0) / length
    corner = np.inf
    if end is not None and turn > 1e-6:
        corner = 0.0 if turn >= np.pi * 0.999 else np.sqrt(accel * radius / np.sin(turn / 2))
    s = 0.0
    while True:
        rem = length - s
        if end is None and speed > 0 and rem <= speed * speed / (2 * accel) + speed * dt:
            tb = 2 * rem / speed  # brake at the constant rate that ends at rest on the point
            for f in (0.25, 0.5, 0.75, 1.0):
                trace.append((t + f * tb, *(p0 + u * (length - rem * (1 - f) ** 2))))
            return t + tb, 0.0, p1
        if end is not None and rem <= radius:
            return t, speed, p0 + u * s
        allowed = min(vmax, np.sqrt(corner**2 + 2 * accel * max(rem - speed * dt, 0.0)))
        if speed < allowed:
            new = min(speed + accel * dt, allowed)
        else:
            new = max(speed - accel * dt, allowed)
        ds = 0.5 * (speed + new) * dt
        if s + ds >= length:
            step = dt * (length - s) / ds
            trace.append((t + step, *p1))
            return t + step, new, p1
        s += ds
        t += dt
        speed = new
        trace.append((t, *(p0 + u * s)))


def _turn(a, b, c):
    """Turn angle (radians) at b of the polyline a-b-c."""
    u, v = b - a, c - b
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < 1e-9 or nv < 1e-9:
        return 0.0
    return float(np.arccos(np.clip(u @ v / (nu * nv), -1.0, 1.0)))


def fly_items(items, enu, climb, descent, accel, start_utc=None, dt=0.02, home=None):
    """Fly mission items as a point mass: returns arrival, departure (by seq) and the trace.

    ``enu`` maps item index to its ENU position (from the file's lat/lon/alt); the vehicle
    starts at rest on ``home``; DO_CHANGE_SPEED sets the cruise speed, which it reaches at
    ``accel``; it stops at a NAV_WAYPOINT with a hold or before a NAV_DELAY or NAV_LAND, holds
    param1 seconds, and waits on a NAV_DELAY until its UTC time of day (the next one, as
    ArduPilot does); NAV_TAKEOFF climbs at ``climb`` and NAV_LAND descends at ``descent``.
    A pass-through NAV_WAYPOINT is *reached* as an autopilot reaches it: once within its
    acceptance radius (param2) it counts as arrived, and the vehicle cuts the corner straight to
    the point as far past the waypoint on the next leg, then flies on along that leg, with the
    speed it has (braking beforehand for the corner the radius allows). ``arrival`` is that
    moment; see :func:`passage` for when the vehicle is closest to the point.
    """
    from datetime import timedelta

    arrival, departure, trace = {}, {}, []
    cur = np.asarray(home, float)
    t, speed, vmax = 0.0, 0.0, None
    navs = (16, 21, 22, 93)
    for k, it in enumerate(items):
        c = it.command
        if k == 0 and c == 16 and it.frame == 0:
            continue  # ArduPilot home
        if c == 22:
            top = np.asarray(enu[k], float)
            t, speed, cur = _fly_leg(cur, top, 0.0, climb, accel, None, dt, t, trace)
        elif c == 178:
            vmax = it.param2
        elif c == 16:
            j = next((j for j in range(k + 1, len(items)) if items[j].command in navs), None)
            nxt = None if j is None else items[j]
            stop = it.param1 > 0 or nxt is None or nxt.command != 16
            target = np.asarray(enu[k], float)
            turn = 0.0 if stop else _turn(cur, target, np.asarray(enu[j], float))
            end = None if stop else "switch"
            t, speed, cur = _fly_leg(
                cur, target, speed, vmax, accel, end, dt, t, trace, it.param2, turn
            )
            arrival[k] = t
            if not stop:
                # Cut the corner: from where it switched straight to as far past the waypoint
                # on the next leg (at most half that leg), then on along the next leg.
                after = np.asarray(enu[j], float)
                out = after - target
                reach = min(it.param2, 0.5 * float(np.linalg.norm(out)))
                rejoin = target + out / max(float(np.linalg.norm(out)), 1e-9) * reach
                # The next leg has begun: its DO_CHANGE_SPEED (between the two) applies now.
                for i in range(k + 1, j):
                    if items[i].command == 178:
                        vmax = items[i].param2
                t, speed, cur = _fly_leg(cur, rejoin, speed, vmax, accel, "on", dt, t, trace)
            t += it.param1
            departure[k] = t
            continue
        elif c == 93:
            arrival[k] = t
            day = start_utc + timedelta(seconds=t)
            want = day.replace(
                hour=int(it.param2), minute=int(it.param3), second=int(it.param4), microsecond=0
            )
            if want < day:
                want += timedelta(days=1)
            t = (want - start_utc).total_seconds()
            departure[k] = t
            speed = 0.0
            continue
        elif c == 21:
            ground = np.asarray(enu[k], float)
            above = np.array([ground[0], ground[1], cur[2]])
            t, speed, cur = _fly_leg(cur, above, speed, vmax or descent, accel, None, dt, t, trace)
            t, speed, cur = _fly_leg(above, ground, 0.0, descent, accel, None, dt, t, trace)
        arrival[k] = departure[k] = t
    return arrival, departure, np.array(trace)


def passage(trace, point, t0, t1):
    """The time in [t0, t1] at which the flown ``trace`` (rows t, x, y, z) is closest to
    ``point``: when the vehicle passes a waypoint it accepts early."""
    rows = trace[(trace[:, 0] >= t0) & (trace[:, 0] <= t1)]
    if len(rows) == 0:
        return t0
    return float(rows[int(np.argmin(np.linalg.norm(rows[:, 1:4] - point, axis=1))), 0])


@pytest.fixture(scope="session")
def point_mass_flight() -> Callable[..., tuple[dict, dict, np.ndarray]]:
    """The independent point-mass flight of mission items (see :func:`fly_items`)."""
    return fly_items


# ----------------------------------------------------------------------------------------------
# Flying a whole export folder, and the zone times it achieves.


def _enu(frame, items, home_z, alt_frame, ground):
    """ENU of every positioned item from its lat/lon/alt (NaN rows for the others)."""
    out = np.full((len(items), 3), np.nan)
    for k, it in enumerate(items):
        if it.command in (16, 21, 22):
            z = it.z + home_z if alt_frame == "relative" else it.z - ground
            out[k] = frame.to_enu(it.x / 1e7, it.y / 1e7, frame.alt + z)
            out[k, 2] = z
    return out


def _fly_export(plan, out, accel_factor=1.0):
    man = read_manifest(out / "fleet.json")
    doc = man.document
    accel = doc["speed_model"]["acceleration_mps2"] * accel_factor
    start = (
        None
        if doc["mission_start_utc"] is None
        else datetime.fromisoformat(doc["mission_start_utc"])
    )
    flights = {}
    for u in man.uavs:
        items = upload_items(read_wpl(man.file(u.id, "waypoints")), doc["firmware"])
        enu = _enu(
            plan.scenario.frame,
            items,
            u.home_enu[2],
            doc["alt_frame"],
            plan.scenario.ground_alt_amsl,
        )
        raw = u.raw
        arr, dep, trace = fly_items(
            items,
            enu,
            raw["takeoff"]["climb_rate_mps"],
            raw["landing"]["descent_rate_mps"],
            accel,
            start_utc=start,
            home=u.home_enu,
        )
        flights[u.id] = (u, items, arr, dep, trace, enu)
    return man, flights


def _passed(flight, k):
    """When the vehicle of ``flight`` passes item ``k``: its arrival if it stops there, else
    its closest approach between the items before and after it."""
    _, items, arr, _, trace = flight[:5]
    enu = flight[5]
    if items[k].param1 > 0:
        return arr[k]
    before = max((arr[j] for j in arr if j < k), default=0.0)
    after = min((arr[j] for j in arr if j > k), default=arr[k])
    return passage(trace, enu[k], before, after)


def _zone_times(plan, flights):
    """(uav, role, planned entry, measured entry, planned exit, measured exit) per zone member."""
    rows = []
    for z in plan.zones:
        if z.son is None:
            continue
        for uid in (z.son, *z.father_ids):
            u, items, arr, dep, *_ = flights[uid]
            sp = next(s for s in u.sync_points if s.zone == z.id)
            labels = [lab for *_, lab in u.item_times]
            if sp.role == "father" and sp.mode == "hover":
                last = sp.seq
                while last + 1 < len(items) and labels[last + 1] in (
                    labels[sp.seq],
                    f"delay {z.id}",
                ):
                    last += 1
                rows.append((uid, "hover", z.entry, arr[sp.seq], z.exit, dep[last]))
                continue
            k_out = next(k for k in range(sp.seq, len(items)) if f"exit {z.id}" in labels[k])
            t_in, t_out = _passed(flights[uid], sp.seq), _passed(flights[uid], k_out)
            if sp.delay_seq is not None:
                t_in = dep[sp.delay_seq]
            rows.append((uid, sp.role, z.entry, t_in, z.exit, t_out))
    return rows


class _ExportFlight:
    """``fly(plan, out, accel_factor=1)`` and ``zone_times(plan, flights)`` (see above)."""

    fly = staticmethod(_fly_export)
    zone_times = staticmethod(_zone_times)


@pytest.fixture(scope="session")
def export_flight() -> _ExportFlight:
    """Fly every UAV of an export folder from its files (``.waypoints`` and ``fleet.json``)."""
    return _ExportFlight()


# ----------------------------------------------------------------------------------------------
# The shipped scenarios and seeded random cities, planned once per session.

_ROOT = Path(__file__).resolve().parents[2]


def _planner():
    """``name -> FleetPlan`` for a shipped scenario: ``plan_mission`` when the pipeline has
    it, else its stages (``plan_routes`` then ``build_trajectories``)."""
    from gcsplan.planning import pipeline

    if hasattr(pipeline, "plan_mission"):
        return lambda scenario: pipeline.plan_mission(scenario)
    from gcsplan.planning.trajectory import build_trajectories

    return lambda scenario: build_trajectories(scenario, pipeline.plan_routes(scenario))


class _Plans:
    """Plans by name, made on first use; ``get`` skips the test where the planner refuses."""

    def __init__(self, make):
        self._make = make
        self._done = {}

    def get(self, key):
        from gcsplan.errors import PlanningError

        if key not in self._done:
            try:
                self._done[key] = self._make(key)
            except PlanningError as exc:  # every shipped and seeded scenario must plan
                self._done[key] = exc
        plan = self._done[key]
        if isinstance(plan, PlanningError):
            pytest.fail(f"{key}: the planner refuses it: {plan}")
        return plan


@pytest.fixture(scope="session")
def shipped_plans():
    """The shipped scenarios planned (``get("paper-synthetic")``; ``"paper-synthetic:5"``
    with five UAVs)."""
    import dataclasses

    from gcsplan.scenario.load import load_scenario

    plan = _planner()

    def make(key):
        name, _, uavs = key.partition(":")
        scenario = load_scenario(_ROOT / "scenarios" / name)
        if uavs:
            fleet = dataclasses.replace(scenario.fleet, uavs=int(uavs))
            scenario = dataclasses.replace(scenario, fleet=fleet)
        return plan(scenario)

    return _Plans(make)


@pytest.fixture(scope="session")
def city_plans():
    """Seeded random cities of the planning tests (tests/planning/conftest.py), planned:
    ``get(seed)``."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "planning_conftest", _ROOT / "tests" / "planning" / "conftest.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    plan = _planner()
    return _Plans(lambda seed: plan(module.random_city(seed, uavs=3 + seed % 2)))
