"""Trajectory repair on hand-made routes: limits, synchronisation times, collisions, refusals."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import box

from gcsplan.errors import PlanningError
from gcsplan.planning.knots import Knot, solve_knots
from gcsplan.planning.model import Waypoint
from gcsplan.planning.obstacles import InflatedPrism, ObstacleField
from gcsplan.planning.repair import RepairParams, fit_route

V_CRUISE, V_CHALL, A_MAX = 5.0, 2.0, 3.0
SEEDS = range(30)


def _clear(points: np.ndarray) -> np.ndarray:
    return np.zeros(len(points))


def _nobody(point: np.ndarray) -> str:
    return "nothing"


def _timed(points, kinds, zone_legs=(), holds=None) -> list[Knot]:
    """Knots timed like the planning core: mean speed v/2 on every leg (eq. 10), holds at stops."""
    holds = holds or {}
    t = 0.0
    knots = []
    for i, (p, kind) in enumerate(zip(points, kinds, strict=True)):
        if i:
            limit = V_CHALL if (i - 1) in zone_legs else V_CRUISE
            t += float(np.linalg.norm(np.subtract(p, points[i - 1]))) / (limit / 2)
        hold = holds.get(i, 2.0 if kind == "target" else 0.0)
        rest = kind in ("slot", "target") or hold > 0 or i in (0, len(points) - 1)
        in_zone = i in zone_legs
        w = Waypoint(
            kind,
            tuple(map(float, p)),
            t,
            t + hold,
            stop=rest,
            zone="z" if in_zone or (i - 1) in zone_legs else None,
        )
        knots.append(
            Knot(
                w,
                rest=rest,
                sync=kind in ("entry", "exit", "father"),
                leg_limit=V_CHALL if in_zone else V_CRUISE,
                leg_zone="z" if in_zone else None,
            )
        )
        t += hold
    return knots


def _random_route(seed: int) -> list[Knot]:
    """Slot, climb, 15-60 m legs through corners, targets, sync points and hovers, back down."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 12))
    pts = [np.zeros(3), np.array([0.0, 0.0, 20.0])]
    kinds = ["slot", "slot"]
    for _ in range(n):
        heading = rng.uniform(0, 2 * np.pi)
        step = rng.uniform(15, 60) * np.array([np.cos(heading), np.sin(heading), 0.0])
        pts.append(pts[-1] + step + [0.0, 0.0, rng.normal() * 2])
        kinds.append(str(rng.choice(["corner", "target", "entry", "father"])))
    pts += [np.array([0.0, 0.0, 20.0]), np.zeros(3)]
    kinds += ["slot", "slot"]
    holds = {i: 5.0 for i, k in enumerate(kinds) if k == "father"}
    return _timed(pts, kinds, holds=holds)


def _dense_check(result, knots_out):
    """Brute-force limits on a 0.02 s grid: speed per leg limit, acceleration everywhere."""
    tr = result.trajectory
    t = np.arange(tr.start_time, tr.end_time, 0.02)
    v = np.linalg.norm(tr.evaluate(t, 1), axis=1)
    a = np.linalg.norm(tr.evaluate(t, 2), axis=1)
    dep = np.array([k.waypoint.departure for k in knots_out])
    leg = np.clip(np.searchsorted(dep, t, side="right") - 1, 0, len(knots_out) - 2)
    limit = np.array([k.leg_limit for k in knots_out[:-1]])[leg]
    return v, a, limit


@pytest.mark.parametrize("seed", SEEDS)
def test_random_routes_meet_every_limit(seed: int) -> None:
    """After repair no sampled speed or acceleration exceeds its limit; maxima are reported."""
    knots = _random_route(seed)
    result = fit_route(knots, 1, A_MAX, _clear, _nobody)
    v, a, limit = _dense_check(result, result.knots)
    assert np.all(v <= limit + 1e-9)
    assert np.all(a <= A_MAX + 1e-9)
    assert v.max() <= result.max_speed * (1 + 1e-9)  # refined peaks, at least every sample
    assert a.max() <= result.max_acceleration * (1 + 1e-9)
    assert result.max_speed == pytest.approx(v.max(), rel=1e-2)


def test_planner_mean_speed_alone_breaks_the_limit() -> None:
    """The v/2 mean speed of a rest-to-rest leg peaks at 35/32 v: the repair is needed."""
    knots = _timed(
        [np.zeros(3), np.array([0, 0, 20.0]), np.array([100, 0, 20.0]), np.array([100, 0, 0.0])],
        ["slot", "slot", "target", "slot"],
    )
    result = fit_route(knots, 1, A_MAX, _clear, _nobody)
    assert result.retimed_intervals >= 1
    assert result.max_speed <= V_CRUISE
    # The landing may move (nothing is synchronised), but not earlier than planned.
    assert result.knots[-1].waypoint.arrival >= knots[-1].waypoint.arrival - 1e-9


@pytest.mark.parametrize("seed", SEEDS)
def test_sync_times_and_waypoints_survive_repair(seed: int) -> None:
    """Sync times are unchanged bit for bit; every plan waypoint is kept, in order, hold kept."""
    knots = _random_route(seed)
    result = fit_route(knots, 1, A_MAX, _clear, _nobody)
    plan_out = [k for k in result.knots if k.origin == "plan"]
    assert [k.waypoint.kind for k in plan_out] == [k.waypoint.kind for k in knots]
    assert [k.waypoint.enu for k in plan_out] == [k.waypoint.enu for k in knots]
    for before, after in zip(knots, plan_out, strict=True):
        assert after.waypoint.hold == pytest.approx(before.waypoint.hold, abs=1e-9)
        if before.sync:
            assert after.waypoint.arrival == before.waypoint.arrival
            assert after.waypoint.departure == before.waypoint.departure
    times = np.array([[k.waypoint.arrival, k.waypoint.departure] for k in result.knots]).ravel()
    assert np.all(np.diff(times) >= 0)
    assert all(k.waypoint.kind == "vertex" for k in result.knots if k.origin != "plan")


@pytest.mark.parametrize("seed", SEEDS)
def test_trajectory_passes_knots_at_their_times_and_rests(seed: int) -> None:
    """Position at each knot's arrival and departure within 1e-6 m; zero v, a, j at rest."""
    result = fit_route(_random_route(seed), 1, A_MAX, _clear, _nobody)
    tr = result.trajectory
    arr = np.array([k.waypoint.arrival for k in result.knots])
    dep = np.array([k.waypoint.departure for k in result.knots])
    enu = np.array([k.waypoint.enu for k in result.knots])
    assert np.abs(tr.evaluate(arr) - enu).max() <= 1e-6
    assert np.abs(tr.evaluate(dep) - enu).max() <= 1e-6
    rest = np.array([k.rest for k in result.knots])
    for k in (1, 2, 3):
        assert np.abs(tr.evaluate(arr[rest] - 1e-9, k)).max() <= 1e-5
        assert np.abs(tr.evaluate(dep[rest] + 1e-9, k)).max() <= 1e-5
    prescribed = [i for i, k in enumerate(result.knots) if k.velocity is not None]
    for i in prescribed:
        assert np.allclose(tr.evaluate(arr[i], 1), result.knots[i].velocity, atol=1e-6)


def test_son_respects_the_challenging_speed_inside_its_zone() -> None:
    """Between entry and exit the son stays under v_chall; outside it may go up to v_cruise."""
    pts = [
        np.zeros(3),
        [0, 0, 20.0],
        [60, 0, 20.0],
        [80, 0, 20.0],
        [90, 10, 20.0],
        [110, 10, 20.0],
        [170, 10, 20.0],
        [170, 10, 0.0],
    ]
    kinds = ["slot", "slot", "entry", "target", "corner", "exit", "slot", "slot"]
    knots = _timed([np.asarray(p, float) for p in pts], kinds, zone_legs={2, 3, 4})
    result = fit_route(knots, 2, A_MAX, _clear, _nobody)
    tr = result.trajectory
    entry = next(k.waypoint for k in result.knots if k.waypoint.kind == "entry")
    exit_ = next(k.waypoint for k in result.knots if k.waypoint.kind == "exit")
    t = np.linspace(entry.arrival, exit_.arrival, 4001)
    assert np.linalg.norm(tr.evaluate(t, 1), axis=1).max() <= V_CHALL + 1e-9
    t_all = np.linspace(tr.start_time, tr.end_time, 20001)
    assert np.linalg.norm(tr.evaluate(t_all, 1), axis=1).max() > V_CHALL  # cruise is faster
    assert entry.arrival == knots[2].waypoint.arrival
    assert exit_.arrival == knots[5].waypoint.arrival


def test_interval_too_short_is_refused_with_what_it_needs() -> None:
    """Two sync points 100 m apart with 15 s between them: PlanningError naming UAV and need."""
    w = [
        Waypoint("slot", (0.0, 0.0, 0.0), 0.0, 0.0, stop=True),
        Waypoint("entry", (0.0, 0.0, 20.0), 10.0, 10.0, zone="z"),
        Waypoint("exit", (100.0, 0.0, 20.0), 25.0, 25.0, zone="z"),
        Waypoint("slot", (100.0, 0.0, 0.0), 60.0, 60.0, stop=True),
    ]
    knots = [Knot(x, rest=x.kind == "slot", sync=x.kind != "slot", leg_limit=V_CRUISE) for x in w]
    with pytest.raises(PlanningError, match=r"UAV 7: .*too short.*100 m.*needs about"):
        fit_route(knots, 7, A_MAX, _clear, _nobody)


def test_time_order_is_checked() -> None:
    """A waypoint reached before the previous one is left: PlanningError naming both."""
    w = [
        Waypoint("slot", (0.0, 0.0, 0.0), 0.0, 0.0, stop=True),
        Waypoint("target", (0.0, 0.0, 20.0), 10.0, 12.0, id="t1", stop=True),
        Waypoint("slot", (0.0, 0.0, 0.0), 11.0, 11.0, stop=True),
    ]
    knots = [Knot(x, rest=True, sync=False, leg_limit=V_CRUISE) for x in w]
    with pytest.raises(PlanningError, match=r"UAV 3: waypoint 2 \(slot\).*target t1"):
        fit_route(knots, 3, A_MAX, _clear, _nobody)


def _field(boxes, margin=3.0) -> ObstacleField:
    prisms = [
        InflatedPrism(
            f"b{i}",
            "building",
            box(x0 - margin, y0 - margin, x1 + margin, y1 + margin),
            0.0,
            top + margin,
            f"b{i}",
        )
        for i, (x0, y0, x1, y1, top) in enumerate(boxes)
    ]
    return ObstacleField(prisms, margin)


def _depth_fn(field: ObstacleField):
    def depth(points: np.ndarray) -> np.ndarray:
        d = np.zeros(len(points))
        inside = field.inside(points)
        if inside.any():
            d[inside] = -field.clearance(points[inside])
        return d

    return depth


@pytest.mark.parametrize("seed", range(12))
def test_corners_around_a_building_are_repaired(seed: int) -> None:
    """A route hugging inflated corners: after repair no sample is deeper than the tolerance."""
    rng = np.random.default_rng(seed)
    w, h, top = rng.uniform(10, 40), rng.uniform(10, 40), 40.0
    field = _field([(0.0, 0.0, w, h, top)])
    m, alt = 3.0, 15.0
    corners = [(-m, -m), (w + m, -m), (w + m, h + m)]
    start = np.array([-m - rng.uniform(15, 40), -m - rng.uniform(0, 10), alt])
    end = np.array([w + m + rng.uniform(0, 10), h + m + rng.uniform(15, 40), alt])
    pts = [
        np.r_[start[:2], 0.0],
        start,
        *[np.array([x, y, alt]) for x, y in corners],
        end,
        np.r_[end[:2], 0.0],
    ]
    kinds = ["slot", "slot", "corner", "corner", "corner", "target", "slot"]
    knots = _timed(pts, kinds)
    params = RepairParams()
    result = fit_route(knots, 1, A_MAX, _depth_fn(field), _nobody, params)
    tr = result.trajectory
    t = np.linspace(tr.start_time, tr.end_time, 40001)
    p = tr.evaluate(t)
    assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) <= 0.1
    assert _depth_fn(field)(p).max() <= params.collision_tolerance + 1e-9
    v, a, limit = _dense_check(result, result.knots)
    assert np.all(v <= limit + 1e-9) and np.all(a <= A_MAX + 1e-9)


def test_unrepaired_corners_do_cut_into_the_building() -> None:
    """The plain solve through hugged corners enters the inflated building; the repair does not."""
    field = _field([(0.0, 0.0, 30.0, 30.0, 40.0)])
    pts = [
        np.array(p, float)
        for p in [
            (-40, -3, 0),
            (-40, -3, 15),
            (-3, -3, 15),
            (33, -3, 15),
            (33, 33, 15),
            (33, 70, 15),
            (33, 70, 0),
        ]
    ]
    knots = _timed(pts, ["slot", "slot", "corner", "corner", "corner", "target", "slot"])
    plain, _, _ = solve_knots(knots, 1)
    t = np.linspace(plain.start_time, plain.end_time, 20001)
    assert _depth_fn(field)(plain.evaluate(t)).max() > 0.5
    result = fit_route(knots, 1, A_MAX, _depth_fn(field), _nobody)
    tr = result.trajectory
    t = np.linspace(tr.start_time, tr.end_time, 20001)
    assert _depth_fn(field)(tr.evaluate(t)).max() <= RepairParams().collision_tolerance


def test_waypoint_inside_an_obstacle_is_refused() -> None:
    """A route through a building's inside: PlanningError naming the UAV and the obstacle."""
    field = _field([(0.0, 0.0, 30.0, 30.0, 40.0)])
    pts = [
        np.array(p, float)
        for p in [(-40, 15, 0), (-40, 15, 15), (15, 15, 15), (60, 15, 15), (60, 15, 0)]
    ]
    knots = _timed(pts, ["slot", "slot", "corner", "target", "slot"])

    def name(point: np.ndarray) -> str:
        return "building b0"

    with pytest.raises(PlanningError, match=r"UAV 4: .*enters building b0 at \("):
        fit_route(knots, 4, A_MAX, _depth_fn(field), name)
