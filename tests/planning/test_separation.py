"""Separation moves on hand-made flights: exact re-timing, time bounds, vertical lifts, the
search, and refusals that name both UAVs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gcsplan.errors import ParameterError, PlanningError
from gcsplan.planning.deconflict import SeparationParams, deconflict
from gcsplan.planning.knots import Knot
from gcsplan.planning.lift import Lifter
from gcsplan.planning.model import Waypoint
from gcsplan.planning.repair import RepairParams, fit_route
from gcsplan.planning.shift import Flight, retime, time_bounds

V, A_MAX = 8.0, 3.0
SEEDS = range(12)


def _clear(points: np.ndarray) -> np.ndarray:
    return np.zeros(len(points))


def _nobody(point: np.ndarray) -> str:
    return "nothing"


def _knots(points, kinds, speed=4.0, holds=None, zone=None):
    """Knots at a mean speed ``speed``; slots, targets, entries and exits are stops."""
    holds = holds or {}
    t, out = 0.0, []
    for i, (p, kind) in enumerate(zip(points, kinds, strict=True)):
        if i:
            t += float(np.linalg.norm(np.subtract(p, points[i - 1]))) / speed
        hold = holds.get(i, 0.0)
        rest = kind in ("slot", "target", "entry", "exit") or hold > 0
        w = Waypoint(kind, tuple(map(float, p)), t, t + hold, id=f"t{i}" if kind == "target"
                     else None, stop=rest, zone=zone if kind in ("entry", "exit") else None)
        out.append(Knot(w, rest, kind in ("entry", "exit"), V))
        t += hold
    return out


def _flight(knots, uav=1, service=None):
    fit = fit_route(knots, uav, A_MAX, _clear, _nobody)
    s = fit.solved
    bounds = time_bounds(fit.knots, service or {}, {}, frozenset())
    return Flight(uav, fit.knots, s.coef, s.tau, s.speed, s.accel, bounds)


def _random_flight(seed: int) -> Flight:
    rng = np.random.default_rng(seed)
    pts = [np.zeros(3), np.array([0.0, 0.0, 20.0])]
    kinds = ["slot", "slot"]
    for _ in range(int(rng.integers(3, 8))):
        h = rng.uniform(0, 2 * np.pi)
        pts.append(pts[-1] + rng.uniform(15, 50) * np.array([np.cos(h), np.sin(h), 0.0]))
        kinds.append(str(rng.choice(["corner", "target"])))
    pts += [np.array([0.0, 0.0, 20.0]), np.zeros(3)]
    kinds += ["slot", "slot"]
    holds = {i: 2.0 for i, k in enumerate(kinds) if k == "target"}
    return _flight(_knots(pts, kinds, holds=holds), service={f"t{i}": 1.0 for i in holds})


@pytest.mark.parametrize("seed", SEEDS)
def test_retime_is_the_same_path_on_a_scaled_clock(seed: int) -> None:
    """Between the two stops every point is passed at the scaled time, derivatives scale by
    powers of 1/lambda, and nothing moves outside the re-timed span."""
    f = _random_flight(seed)
    rest = np.flatnonzero(f.rest)
    i, j = int(rest[1]), int(rest[-2])
    arr, dep = f.times
    g = retime(f, i, j, dep[i] + 1.5, arr[j] + 4.0, A_MAX)  # leave later, arrive later: slower
    assert g is not None
    hold = (dep - arr)[i + 1 : j].sum()
    lam = (arr[j] + 4.0 - dep[i] - 1.5 - hold) / (arr[j] - dep[i] - hold)
    ga, gd = g.times
    rng = np.random.default_rng(seed)
    for leg in range(i, j):
        s = rng.uniform(0, 1, 20)
        old = f.trajectory.evaluate(dep[leg] + s * f.tau[leg])
        new = g.trajectory.evaluate(gd[leg] + s * g.tau[leg])
        assert np.abs(new - old).max() <= 1e-9
        v_old = f.trajectory.evaluate(dep[leg] + s * f.tau[leg], 1)
        v_new = g.trajectory.evaluate(gd[leg] + s * g.tau[leg], 1)
        assert np.abs(v_new * lam - v_old).max() <= 1e-9
        assert g.tau[leg] == pytest.approx(lam * f.tau[leg], rel=1e-12)
    t = np.linspace(0.0, dep[i], 200)
    assert np.abs(f.trajectory.evaluate(t) - g.trajectory.evaluate(t)).max() <= 1e-9
    assert ga[j] == arr[j] + 4.0  # the stop after waits less, or everything after moves
    assert gd[j] == pytest.approx(max(dep[j], arr[j] + 4.0 + g.bounds.hold_min[j]))
    assert np.all(np.diff(np.c_[ga, gd].ravel()) >= 0)


@pytest.mark.parametrize("seed", SEEDS)
def test_retime_refuses_what_breaks_a_limit(seed: int) -> None:
    """A squeeze is allowed exactly when the scaled peaks stay within the limits (dense check)."""
    f = _random_flight(seed)
    rest = np.flatnonzero(f.rest)
    i, j = int(rest[1]), int(rest[2])
    arr, dep = f.times
    for squeeze in (0.98, 0.9, 0.8, 0.7, 0.6, 0.5):
        g = retime(f, i, j, dep[i], dep[i] + squeeze * (arr[j] - dep[i]), A_MAX)
        lam = squeeze
        t = np.linspace(dep[i], arr[j], 4001)
        v = np.linalg.norm(f.trajectory.evaluate(t, 1), axis=1).max() / lam
        a = np.linalg.norm(f.trajectory.evaluate(t, 2), axis=1).max() / lam**2
        fits = v <= 0.998 * V and a <= 0.998 * A_MAX  # squeezes keep 0.1 % off the limits
        breaks = v > V * (1 + 1e-3) or a > A_MAX * (1 + 1e-3)
        if fits:
            assert g is not None
            tt = np.linspace(g.times[1][i], g.times[0][j], 4001)
            assert np.linalg.norm(g.trajectory.evaluate(tt, 1), axis=1).max() <= V + 1e-9
            assert np.linalg.norm(g.trajectory.evaluate(tt, 2), axis=1).max() <= A_MAX + 1e-9
        elif breaks:
            assert g is None


def _at(f: Flight, *kinds: str) -> list[int]:
    """Indices of the fitted knots that are plan waypoints of these kinds, in order."""
    return [i for i, k in enumerate(f.knots) if k.origin == "plan" and k.waypoint.kind in kinds]


def test_sync_times_service_and_take_off_are_kept() -> None:
    """Entries and exits keep their times, a target keeps its service, take-off stays at 0."""
    pts = [(0, 0, 0), (0, 0, 20), (40, 0, 20), (80, 0, 20), (120, 0, 20), (120, 0, 0)]
    kinds = ["slot", "slot", "entry", "target", "exit", "slot"]
    knots = _knots(pts, kinds, speed=2.0, holds={3: 3.0}, zone="z")
    f = _flight(knots, service={"t3": 3.0})
    ground, air, home = _at(f, "slot")
    (entry,), (target,), (exit_,) = _at(f, "entry"), _at(f, "target"), _at(f, "exit")
    arr, dep = f.times
    assert retime(f, ground, air, 1.0, arr[air] + 1.0, A_MAX) is None  # take-off later
    assert retime(f, air, entry, dep[air], arr[entry] + 1.0, A_MAX) is None  # the entry later
    assert retime(f, entry, target, dep[entry] + 1.0, arr[target] + 1.0, A_MAX) is None
    assert retime(f, target, exit_, dep[target] - 1.0, arr[exit_], A_MAX) is None  # service cut
    assert retime(f, target, exit_, dep[target], arr[exit_] - 1.0, A_MAX) is None  # exit earlier
    assert retime(f, target, exit_, dep[target] + 1.0, arr[exit_], A_MAX) is not None
    late = retime(f, exit_, home, dep[exit_] + 2.0, arr[home] + 2.0, A_MAX)  # wait, land later
    assert late is not None and late.times[0][-1] == pytest.approx(arr[-1] + 2.0)
    assert late.times[0][exit_] == arr[exit_]


def test_a_late_stop_pushes_the_way_home_later() -> None:
    """Arriving at a stop later than it leaves moves it and every later knot, if none is fixed."""
    pts = [(0, 0, 0), (0, 0, 20), (40, 0, 20), (80, 0, 20), (80, 0, 0)]
    kinds = ["slot", "slot", "corner", "target", "slot"]
    f = _flight(_knots(pts, kinds, holds={3: 1.0}), service={"t3": 1.0})
    air = _at(f, "slot")[1]
    (target,) = _at(f, "target")
    arr, dep = f.times
    g = retime(f, air, target, dep[air] + 5.0, arr[target] + 5.0, A_MAX)
    assert g is not None
    ga, gd = g.times
    assert np.allclose(ga[target:], arr[target:] + 5.0)
    assert np.allclose(gd[target:], dep[target:] + 5.0)
    assert g.trajectory.end_time == pytest.approx(f.trajectory.end_time + 5.0)


def _head_on() -> tuple[Flight, Flight]:
    """Two UAVs flying one corridor in opposite directions between fixed entries and exits."""
    line = [(-60.0, 0.0, 20.0), (-20.0, 0.0, 20.0), (20.0, 0.0, 20.0), (60.0, 0.0, 20.0)]
    a = _knots(line, ["entry", "corner", "corner", "exit"], zone="za")
    b = _knots(line[::-1], ["entry", "corner", "corner", "exit"], zone="zb")
    return _flight(a, 1), _flight(b, 2)


def _lifter(uav: int, seen: list[tuple[np.ndarray, np.ndarray]] | None = None) -> Lifter:
    def clear(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        if seen is not None:
            seen.append((p0, p1))
        return np.ones(len(p0), dtype=bool)

    return Lifter(uav, clear, _clear, _nobody, A_MAX, RepairParams(),
                  lambda ks: time_bounds(ks, {}, {}, frozenset()), frozenset(), frozenset())


def test_head_on_in_one_corridor_is_separated_by_flying_higher() -> None:
    """No re-timing can pass a head-on meeting between fixed times: one UAV climbs over."""
    fa, fb = _head_on()
    lifters = {0: _lifter(1), 1: _lifter(2)}
    flights, _, lifts, _ = deconflict(
        [1, 2], [fa, fb], [(0, 0, 0), (0, 0, 0)], 3.0, A_MAX,
        lift=lambda k, f, t1, t2, dz: lifters[k].lift(f, t1, t2, dz),
    )
    assert lifts >= 1
    ga, gb = flights
    assert ga is not None and gb is not None
    t = np.linspace(0.0, max(ga.trajectory.end_time, gb.trajectory.end_time), 20001)
    gap = np.linalg.norm(ga.trajectory.evaluate(t) - gb.trajectory.evaluate(t), axis=1)
    assert gap.min() >= 3.0
    for old, new in ((fa, ga), (fb, gb)):  # entries and exits untouched
        assert [k.waypoint.enu for k in new.knots if k.sync] == [
            k.waypoint.enu for k in old.knots if k.sync
        ]
        assert new.times[0][[0, -1]].tolist() == old.times[0][[0, -1]].tolist()


def test_lift_is_checked_against_obstacles_and_limits() -> None:
    """A lift asks whether its new legs are clear, keeps the limits, raises only inner knots."""
    fa, _ = _head_on()
    seen: list[tuple[np.ndarray, np.ndarray]] = []
    arr, _ = fa.times
    c1, c2 = _at(fa, "corner")
    g = _lifter(1, seen).lift(fa, float(arr[c1]), float(arr[c2]), 4.0)
    assert g is not None and seen
    plan = [k for k in g.knots if k.origin == "plan"]
    assert [k.waypoint.enu[2] for k in plan] == [20.0, 24.0, 24.0, 20.0]
    t = np.linspace(0.0, g.trajectory.end_time, 8001)
    assert np.linalg.norm(g.trajectory.evaluate(t, 1), axis=1).max() <= V + 1e-9
    assert np.linalg.norm(g.trajectory.evaluate(t, 2), axis=1).max() <= A_MAX + 1e-9

    def blocked(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        return np.zeros(len(p0), dtype=bool)

    wall = Lifter(1, blocked, _clear, _nobody, A_MAX, RepairParams(),
                  lambda ks: time_bounds(ks, {}, {}, frozenset()), frozenset(), frozenset())
    assert wall.lift(fa, float(arr[c1]), float(arr[c2]), 4.0) is None


def test_an_unresolvable_meeting_names_both_uavs_the_time_and_the_place() -> None:
    """Without lifts the head-on meeting is refused with both UAVs, a time and a place."""
    fa, fb = _head_on()
    with pytest.raises(PlanningError, match=r"UAV 1 and UAV 2 come within .* at t = .* near \("):
        deconflict([1, 2], [fa, fb], [(0, 0, 0), (0, 0, 0)], 3.0, A_MAX)


def _crossing() -> tuple[Flight, Flight]:
    """UAV 1 serves three targets (service 1 s; the last holds 12 s) before a fixed zone
    entry; UAV 2 crosses its line between two fixed times just as it passes x = 60 m."""
    pts = [(0, 0, 0), (0, 0, 20), (40, 0, 20), (80, 0, 20), (120, 0, 20), (160, 0, 20)]
    kinds = ["slot", "slot", "target", "target", "target", "entry"]
    service = {"t2": 1.0, "t3": 1.0, "t4": 1.0}
    fa = _flight(_knots(pts, kinds, holds={2: 1.0, 3: 1.0, 4: 12.0}, zone="z"), 1, service)
    t = np.linspace(0.0, fa.trajectory.end_time, 20001)
    x = fa.trajectory.evaluate(t)[:, 0]
    when = float(t[np.argmin(np.abs(x - 60.0) + 1e9 * (t < fa.times[1][2]))])
    line = [(60, -60, 20), (60, -20, 20), (60, 20, 20), (60, 60, 20)]
    kb = _knots(line, ["entry", "corner", "corner", "exit"], zone="zb")
    lag = when - kb[0].waypoint.arrival - 60.0 / 4.0  # mean speed 4 m/s: y = 0 after 15 s
    kb = [replace(k, waypoint=replace(k.waypoint, arrival=k.waypoint.arrival + lag,
                                      departure=k.waypoint.departure + lag)) for k in kb]
    return fa, _flight(kb, 2)


def test_a_span_over_several_stops_passes_a_crossing_later() -> None:
    """Where the stops next to a conflict cannot move (service holds, a fixed entry after),
    the span from the stop before it to a later stop with time to spare is passed later."""
    fa, fb = _crossing()
    parked = [(0, 0, 0), (60, -60, 20)]
    with pytest.raises(PlanningError, match="UAV 1 and UAV 2 come within"):
        deconflict([1, 2], [fa, fb], parked, 3.0, A_MAX, SeparationParams(reach=1))
    (ga, gb), moves, _, _ = deconflict([1, 2], [fa, fb], parked, 3.0, A_MAX)
    assert moves >= 1 and ga is not None and gb is not None
    t = np.linspace(0.0, max(ga.trajectory.end_time, gb.trajectory.end_time), 40001)
    gap = np.linalg.norm(ga.trajectory.evaluate(t) - gb.trajectory.evaluate(t), axis=1)
    assert gap.min() >= 3.0
    assert gb.times[0].tolist() == fb.times[0].tolist()  # the crossing UAV is fixed
    arr, dep = ga.times
    old_arr, _ = fa.times
    sync = [i for i, k in enumerate(ga.knots) if k.sync]
    assert arr[sync].tolist() == old_arr[[i for i, k in enumerate(fa.knots) if k.sync]].tolist()
    targets = [i for i, k in enumerate(ga.knots) if k.waypoint.kind == "target"]
    assert np.all(dep[targets] - arr[targets] >= 1.0 - 1e-9)  # service kept
    v = np.linalg.norm(ga.trajectory.evaluate(t[t <= ga.trajectory.end_time], 1), axis=1)
    assert v.max() <= V + 1e-9


def test_separation_reach_is_validated() -> None:
    """A span reaching fewer than one stop either side is a parameter error."""
    with pytest.raises(ParameterError, match="reach"):
        SeparationParams(reach=0)
