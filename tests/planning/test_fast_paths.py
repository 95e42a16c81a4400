"""The fast paths of the trajectory, slot and timing stages give exactly what the plain
computations give (bit for bit: plans must not change when the code gets faster)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Polygon, box

from gcsplan.planning.clock import clock_positions
from gcsplan.planning.deconflict import _evaluate
from gcsplan.planning.knots import Knot, knot_arrays, knot_columns, make_knot, make_waypoint
from gcsplan.planning.legs import RawWaypoint, _zone_crossings
from gcsplan.planning.minsnap import solve_min_snap
from gcsplan.planning.model import Trajectory, Waypoint
from gcsplan.planning.obstacles import ObstacleField
from gcsplan.planning.repair import _straight_legs
from gcsplan.planning.retime import Design, plan_interval, route_arrays, route_speed_caps
from gcsplan.planning.slots import slot_positions
from gcsplan.planning.speed_profile import (
    TURN_FACTOR,
    Profile,
    corner_limits,
    corner_speeds,
    leg_geometry,
    numpy_sum,
    padded_total,
    profile,
    profile_of_rows,
    profile_rows,
)

SEEDS = range(12)


@pytest.mark.parametrize("seed", SEEDS)
def test_numpy_sum_matches_numpy_bit_for_bit(seed: int) -> None:
    """numpy_sum repeats np.sum's pairwise order exactly, below, at and above 8 and 128 values."""
    rng = np.random.default_rng(seed)
    for n in (0, 1, 5, 7, 8, 9, 15, 16, 17, 127, 128, 129, 255, 300, 1000):
        x = rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, n)
        assert numpy_sum(x.tolist()) == float(np.sum(x))


@pytest.mark.parametrize("seed", SEEDS)
def test_profile_times_match_the_array_formulas(seed: int) -> None:
    """The leg times a profile carries, and its padded duration, equal the numpy formulas."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    length = rng.uniform(0.0, 60.0, n)
    caps = rng.uniform(1.0, 10.0, n)
    knot_caps = rng.uniform(0.0, 10.0, n + 1) * (rng.random(n + 1) < 0.7)
    turn = rng.uniform(0.0, 0.4, n + 1) * (rng.random(n + 1) < 0.5)
    prof = profile(length, caps, knot_caps, float(rng.uniform(0.3, 3.0)), turn)
    plain = Profile(*(getattr(prof, f) for f in (
        "speed", "zone", "cruise", "d_in", "d_cruise", "d_out", "t_in", "t_cruise", "t_out",
        "accel",
    )))  # no leg times given: computed from the arrays
    assert plain.leg_times.tobytes() == prof.leg_times.tobytes()
    floor = float(rng.uniform(0.0, 0.5))
    assert prof.padded_duration(floor) == float(np.sum(np.maximum(plain.leg_times, floor)))


@pytest.mark.parametrize("seed", SEEDS)
def test_corner_speeds_match_corner_limits(seed: int) -> None:
    """corner_speeds gives corner_limits' caps and zones as floats, and the leg lengths."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30))
    pts = rng.uniform(-50.0, 50.0, (n + 1, 3))
    if n > 2:
        pts[2] = pts[1] + 0.5 * (pts[1] - pts[0])  # a straight-through knot
    rest = rng.random(n + 1) < 0.3
    caps = rng.uniform(1.0, 9.0, n)
    length, knot_caps, turn = corner_speeds(pts, rest, caps, 2.0)
    ref_caps, ref_turn = corner_limits(pts, rest, caps, 2.0)
    assert np.array(knot_caps).tobytes() == ref_caps.tobytes()
    assert np.array(turn).tobytes() == ref_turn.tobytes()
    assert length == np.linalg.norm(np.diff(pts, axis=0), axis=1).tolist()


def _knots(rng: np.random.Generator, n: int) -> list[Knot]:
    t = np.cumsum(rng.uniform(0.5, 3.0, n))
    out = []
    for i in range(n):
        hold = float(rng.uniform(0, 2)) if rng.random() < 0.3 else 0.0
        w = Waypoint("corner", tuple(rng.uniform(-99, 99, 3).tolist()), float(t[i]),
                     float(t[i]) + hold)
        out.append(Knot(w, bool(rng.random() < 0.3), False, 5.0))
    return out


@pytest.mark.parametrize("seed", SEEDS)
def test_knot_arrays_fast_path_matches(seed: int) -> None:
    """knots.knot_arrays gives the positions and times of plain array construction, same
    shapes and bits."""
    knots = _knots(np.random.default_rng(seed), 1 + seed * 7)
    plain = (np.array([k.waypoint.enu for k in knots], dtype=float),
             np.array([k.waypoint.arrival for k in knots], dtype=float),
             np.array([k.waypoint.departure for k in knots], dtype=float))
    for a, b in zip(knot_arrays(knots), plain, strict=True):
        assert a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("seed", SEEDS)
def test_clock_positions_match_evaluate_past_the_landing(seed: int) -> None:
    """Positions on a clock that runs past the landing equal the polynomials everywhere (to
    rounding), the last point after the landing."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    tau = rng.uniform(0.5, 4.0, n)
    pts = rng.uniform(-50, 50, (n + 1, 3))
    coef = solve_min_snap(tau, pts, rng.random(n + 1) < 0.4).copy()
    tr = Trajectory(start_time=float(rng.uniform(0, 5)), segment_times=tau, coefficients=coef)
    for end in (tr.end_time - 1.0, tr.end_time, tr.end_time + 0.05, tr.end_time + 30.0):
        t = np.arange(0.0, end, 0.1)
        _assert_rounding_close(_evaluate(tr, t), tr, t)


def _assert_rounding_close(got: np.ndarray, tr: Trajectory, t: np.ndarray) -> None:
    """``got`` within a few rounding errors of ``tr``'s polynomials at ``t`` (clamped to its
    span), evaluated as sums of powers in extended precision; the bound grows with the
    size of the terms, as any evaluation order's rounding does."""
    knots = tr.knots
    idx = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, tr.segment_times.size - 1)
    tau = (np.clip(t, knots[0], knots[-1]) - knots[idx]).astype(np.longdouble)
    c = tr.coefficients[:, idx, :].astype(np.longdouble)  # (3, T, p)
    powers = tau[:, None] ** np.arange(c.shape[2])[None, :]
    ref = np.einsum("atp,tp->ta", c, powers)
    size = np.einsum("atp,tp->ta", np.abs(c), powers)
    err = np.abs(got.astype(np.longdouble) - ref)
    assert np.all(err <= 64 * np.finfo(float).eps * size + 1e-12)


def _spans_one_by_one(wps, poly, lo, hi, use_z):  # type: ignore[no-untyped-def]
    """Reference: every segment met with the footprint on its own (LineString.intersection)."""
    out = []
    for k in range(len(wps) - 1):
        p0, p1 = np.asarray(wps[k].pos), np.asarray(wps[k + 1].pos)
        if np.linalg.norm(p1[:2] - p0[:2]) <= 1e-12:
            spans = [(0.0, 1.0)] if poly.contains(shapely.Point(p0[0], p0[1])) else []
        else:
            seg = LineString([tuple(p0[:2]), tuple(p1[:2])])
            spans = []
            inter = seg.intersection(poly)
            for g in getattr(inter, "geoms", [inter]):
                if g.is_empty or g.length <= 1e-9:
                    continue
                c = np.asarray(g.coords)
                t = [seg.project(shapely.Point(*xy)) / seg.length for xy in (c[0], c[-1])]
                spans.append((min(t), max(t)))
        if use_z and spans:
            dz = p1[2] - p0[2]
            if abs(dz) < 1e-12:
                spans = spans if lo < p0[2] < hi else []
            else:
                a, b = (lo - p0[2]) / dz, (hi - p0[2]) / dz
                za, zb = max(0.0, min(a, b)), min(1.0, max(a, b))
                spans = [(max(s, za), min(e, zb)) for s, e in spans]
        out += [(k, s, e) for s, e in sorted(sp for sp in spans if sp[1] - sp[0] > 1e-9)]
    return out


@pytest.mark.parametrize("seed", range(40))
def test_zone_crossings_match_one_segment_at_a_time(seed: int) -> None:
    """The vectorised zone crossing gives the spans of a segment-by-segment intersection."""
    rng = np.random.default_rng(seed)
    if seed % 3 == 0:  # a footprint with a hole, vertices on a 10 m grid
        poly = Polygon([(-10, -10), (10, -10), (10, 10), (-10, 10)],
                       [[(-3, -3), (3, -3), (3, 3), (-3, 3)]])
    else:
        poly = box(*np.sort(rng.uniform(-15, 15, (2, 2)), axis=0).ravel())
    n = int(rng.integers(1, 12))
    pts = rng.uniform(-25, 25, (n + 1, 3))
    if seed % 2:
        pts[:, :2] = np.round(pts[:, :2] / 10.0) * 10.0  # along edges and through corners
    if n > 1:
        pts[1, :2] = pts[0, :2]  # a vertical leg
    wps = [RawWaypoint("corner", tuple(p.tolist())) for p in pts]
    lo, hi = (2.0, 18.0) if seed % 4 else (-np.inf, np.inf)
    for use_z in (False, True):
        assert _zone_crossings(wps, 0, n, poly, lo, hi, use_z) == _spans_one_by_one(
            wps, poly, lo, hi, use_z
        )


@pytest.mark.parametrize(("count", "extra"), [(1, 0), (3, 8), (12, 5), (40, 8)])
def test_slot_search_stops_early_with_the_same_slots(
    scenario_factory, count: int, extra: int
) -> None:
    """Slots found by testing the nearest lattice points first equal testing the whole lattice."""
    sc = scenario_factory(  # buildings next to the depot block part of the lattice
        [(100.0, 0.0, 20.0)],
        buildings=[(4.0, -12.0, 14.0, 12.0, 60.0), (-30.0, 6.0, -8.0, 9.0, 40.0)],
    )
    field = ObstacleField.from_scenario(sc)
    depot = np.asarray(sc.depot.position, dtype=float)
    got = slot_positions(depot, count, 5.0, field, extra=extra)
    every = slot_positions(depot, count, 5.0, field, extra=10**6)  # nothing left untested
    assert got.tobytes() == every[: count + extra].tobytes()


@pytest.mark.parametrize("seed", SEEDS)
def test_place_knots_on_plain_floats_matches_the_array_formulas(seed: int) -> None:
    """place_knots' knot times are numpy's cumsum formula, each placed knot lies on its
    leg with velocity and acceleration along it, and given lengths change nothing."""
    from gcsplan.planning.speed_profile import RAMP_MEAN, corner_speeds, place_knots

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 12))
    pts = np.cumsum(rng.uniform(-40.0, 40.0, (n + 1, 3)), axis=0)
    rest = rng.random(n + 1) < 0.3
    rest[0] = rest[-1] = True
    caps = rng.uniform(2.0, 9.0, n)
    length, knot_caps, turn = corner_speeds(pts, rest, caps, 2.0)
    prof = profile(length, caps, knot_caps, RAMP_MEAN * 2.0, turn)
    total = prof.padded_duration(1e-3) * float(rng.uniform(1.0, 1.6))
    kp = place_knots(pts, prof, total, 1.0, 1e-3)
    leg_t = np.maximum(prof.leg_times, 1e-3)
    sigma = float(np.sum(leg_t)) / total
    assert kp.sigma == sigma
    ref_times = np.concatenate([[0.0], np.cumsum(leg_t)]) / sigma
    assert kp.knot_times.tobytes() == ref_times.tobytes()
    legs = np.diff(pts, axis=0)
    unit = legs / np.linalg.norm(legs, axis=1)[:, None]
    for i, x, t, v, a in kp.inserted:
        off = x - pts[i]
        along = float(off @ unit[i])
        assert 0.0 < along < length[i]
        assert np.linalg.norm(off - along * unit[i]) <= 1e-9 * (1.0 + length[i])
        assert np.linalg.norm(np.cross(v, unit[i])) <= 1e-9 * (1.0 + np.linalg.norm(v))
        assert np.linalg.norm(np.cross(a, unit[i])) <= 1e-9 * (1.0 + np.linalg.norm(a))
        assert ref_times[i] < t < ref_times[i + 1]
    again = place_knots(pts, prof, total, 1.0, 1e-3, length)
    for f in ("knot_times", "legs", "positions", "times", "velocities", "accelerations"):
        assert getattr(again, f).tobytes() == getattr(kp, f).tobytes()


@pytest.mark.parametrize("seed", SEEDS)
def test_direct_knot_construction_equals_the_constructors(seed: int) -> None:
    """make_waypoint and make_knot build objects equal to (and hashing like) the dataclasses'."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        enu = tuple(float(c) for c in rng.normal(size=3))
        t = float(rng.uniform(0.0, 100.0))
        zone = None if rng.random() < 0.5 else "z1"
        args = ("vertex", enu, t, t + float(rng.uniform(0, 5)), None, bool(rng.random() < 0.5),
                zone)
        w, fast_w = Waypoint(*args), make_waypoint(*args)
        assert fast_w == w and hash(fast_w) == hash(w) and repr(fast_w) == repr(w)
        vel = tuple(float(c) for c in rng.normal(size=3))
        kargs = (w, False, bool(rng.random() < 0.5), float(rng.uniform(1, 10)), zone, vel,
                 "ramp", None if rng.random() < 0.3 else vel)
        k, fast_k = Knot(*kargs), make_knot(*kargs)  # type: ignore[arg-type]
        assert fast_k == k and hash(fast_k) == hash(k) and repr(fast_k) == repr(k)
        with pytest.raises(AttributeError):
            fast_k.rest = True  # type: ignore[misc]  # still frozen


@pytest.mark.parametrize("seed", SEEDS)
def test_profile_rows_give_the_profile_and_its_duration(seed: int) -> None:
    """profile_rows + profile_of_rows is profile_of_floats, and padded_total its padded duration."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30))
    ln = rng.uniform(0.0, 60.0, n).tolist()
    caps = rng.uniform(1.0, 10.0, n).tolist()
    kc = (rng.uniform(0.0, 10.0, n + 1) * (rng.random(n + 1) < 0.7)).tolist()
    tc = (rng.uniform(0.0, 0.4, n + 1) * (rng.random(n + 1) < 0.5)).tolist()
    acc = float(rng.uniform(0.3, 3.0))
    rows = profile_rows(ln, caps, kc, acc, tc)
    whole = profile(np.array(ln), np.array(caps), np.array(kc), acc, np.array(tc))
    again = profile_of_rows(rows, acc)
    for name in ("speed", "zone", "cruise", "d_in", "d_cruise", "d_out", "t_in", "t_cruise",
                 "t_out", "leg_times"):
        assert getattr(again, name).tobytes() == getattr(whole, name).tobytes()
    floor = float(rng.uniform(0.0, 0.5))
    assert padded_total(rows[3], floor) == float(np.sum(np.maximum(whole.leg_times, floor)))


@pytest.mark.parametrize("seed", SEEDS)
def test_knot_columns_match_the_knots(seed: int) -> None:
    """knot_columns reads rest, prescribed velocities and accelerations, and leg limits of
    every knot (zeros where none is given; moving only where not at rest)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    knots = []
    for i in range(n):
        w = Waypoint("vertex", tuple(float(c) for c in rng.normal(size=3)), float(i), float(i))
        vel = tuple(float(c) for c in rng.normal(size=3)) if rng.random() < 0.6 else None
        acc = tuple(float(c) for c in rng.normal(size=3)) if rng.random() < 0.5 else None
        knots.append(Knot(w, bool(rng.random() < 0.3), False, float(rng.uniform(1, 9)),
                          velocity=vel, acceleration=acc))  # type: ignore[arg-type]
    cols = knot_columns(knots)
    for i, k in enumerate(knots):
        assert cols.rest[i] == k.rest
        assert cols.moving[i] == (k.velocity is not None and not k.rest)
        assert tuple(cols.velocity[i]) == (k.velocity or (0.0, 0.0, 0.0))
        assert tuple(cols.acceleration[i]) == (k.acceleration or (0.0, 0.0, 0.0))
    assert cols.limits.tolist() == [k.leg_limit for k in knots[:-1]]


@pytest.mark.parametrize("seed", SEEDS)
def test_straight_legs_cross_products_match_numpy(seed: int) -> None:
    """_straight_legs finds a leg straight exactly where np.cross says its end velocities and
    accelerations lie along it."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 25))
    pts = rng.uniform(-20.0, 20.0, (n, 3))
    knots = []
    for i in range(n):
        w = Waypoint("vertex", tuple(float(c) for c in pts[i]), float(i), float(i))
        d = pts[min(i + 1, n - 1)] - pts[max(i - 1, 0)]
        along = rng.random() < 0.7
        v = d * rng.uniform(0.1, 2.0) if along else rng.normal(size=3)
        a = d * rng.uniform(-1.0, 1.0) if along else rng.normal(size=3)
        rest = bool(rng.random() < 0.3)
        knots.append(Knot(w, rest, False, 5.0, velocity=None if rest else tuple(v.tolist()),
                          acceleration=None if rest else tuple(a.tolist())))
    got = _straight_legs(knots)
    p, _, _ = knot_arrays(knots)
    for i in range(n - 1):
        u = (p[i + 1] - p[i]) / np.linalg.norm(p[i + 1] - p[i])

        def ok(k: Knot, u: np.ndarray = u) -> bool:
            if k.rest:
                return True
            w = np.array([k.velocity, k.acceleration or (0.0, 0.0, 0.0)])
            off = np.linalg.norm(np.cross(w, np.array([u, u])), axis=1)
            return bool(np.all(off <= 1e-9 * (1.0 + np.linalg.norm(w, axis=1))))

        assert got[i] == (ok(knots[i]) and ok(knots[i + 1]))


@pytest.mark.parametrize("seed", SEEDS)
def test_plan_interval_with_route_arrays_is_the_same_plan(seed: int) -> None:
    """plan_interval given the route's arrays (sliced) plans exactly what it plans reading the
    knots, with and without ramp knots inside the interval."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 20))
    pts = np.cumsum(rng.uniform(-15.0, 15.0, (n, 3)), axis=0)
    t = np.cumsum(rng.uniform(3.0, 12.0, n))
    knots = []
    for i in range(n):
        hold = float(rng.uniform(0, 4)) if rng.random() < 0.3 else 0.0
        w = Waypoint("corner", tuple(pts[i].tolist()), float(t[i]), float(t[i]) + hold)
        ramp = 0 < i < n - 1 and rng.random() < 0.2
        knots.append(Knot(w, i in (0, n - 1) or rng.random() < 0.2, False, 6.0,
                          origin="ramp" if ramp else "plan"))
        t[i + 1 :] += hold
    arrays = route_arrays(knots)
    for _ in range(5):
        a = int(rng.integers(0, n - 2))
        b = int(rng.integers(a + 1, n))
        design = Design(float(rng.uniform(0.5, 1)), float(rng.uniform(0.5, 1)))
        end = (None, 3.0) if rng.random() < 0.3 else (None, None)
        plain = plan_interval(knots, a, b, b == n - 1, design, 2.0, 1.0, end_caps=end)
        fast = plan_interval(knots, a, b, b == n - 1, design, 2.0, 1.0, end_caps=end,
                             arrays=arrays)
        for f in ("sub", "have", "need", "top_start", "top_end", "total", "sigma", "stops",
                  "lengths"):
            assert getattr(fast, f) == getattr(plain, f)
        for f in ("points", "arrival", "departure"):
            assert getattr(fast, f).tobytes() == getattr(plain, f).tobytes()
        assert fast.prof.leg_times.tobytes() == plain.prof.leg_times.tobytes()


@pytest.mark.parametrize("seed", SEEDS)
def test_clock_positions_on_long_clocks_match_evaluate(seed: int) -> None:
    """clock_positions equals the polynomials to rounding on long clocks, with times before
    the start, on the knots themselves and after the end."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 80))
    tau = rng.uniform(0.05, 9.0, n)
    pts = rng.uniform(-80, 80, (n + 1, 3))
    coef = solve_min_snap(tau, pts, rng.random(n + 1) < 0.4).copy()
    tr = Trajectory(start_time=float(rng.uniform(0, 5)), segment_times=tau, coefficients=coef)
    step = float(rng.uniform(0.01, 0.1))
    t = np.arange(0.0, tr.end_time + float(rng.uniform(-1.0, 20.0)), step)
    if t.size < 2100:
        t = np.linspace(0.0, float(t[-1]), 2100)
    t = np.sort(np.concatenate([t, tr.knots[rng.random(n + 1) < 0.5]]))  # some on the knots
    _assert_rounding_close(clock_positions(tr, t), tr, t)


@pytest.mark.parametrize("seed", SEEDS)
def test_leg_geometry_of_a_stretch_is_a_slice(seed: int) -> None:
    """The leg lengths and consecutive dot products of a stretch of a polyline are the
    longer polyline's, bit for bit (what plan_interval relies on to slice a route's)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 120))
    pts = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-2, 3)
    ln, dots = leg_geometry(pts)
    assert ln == np.linalg.norm(np.diff(pts, axis=0), axis=1).tolist()
    for _ in range(30):
        a = int(rng.integers(0, n - 1))
        b = int(rng.integers(a + 1, n))
        sub_ln, sub_dots = leg_geometry(pts[a : b + 1])
        assert sub_ln == ln[a:b]
        assert sub_dots == dots[a : b - 1]


def _corner_reference(points, rest, caps, accel):  # type: ignore[no-untyped-def]
    """Corner caps and zones in plain numpy (np.clip, np.minimum, np.where)."""
    legs = np.diff(points, axis=0)
    ln = np.linalg.norm(legs, axis=1)
    u = np.concatenate([[caps[0]], np.minimum(caps[:-1], caps[1:]), [caps[-1]]])
    turn = np.zeros(ln.size + 1)
    if ln.size > 1:
        dots = np.einsum("ij,ij->i", legs[:-1], legs[1:])
        cos = np.clip(dots / np.maximum(ln[:-1] * ln[1:], 1e-300), -1.0, 1.0)
        half_sin = np.sqrt(np.maximum(0.0, 0.5 * (1.0 - cos)))
        tc = np.where(half_sin > 1e-9, TURN_FACTOR * half_sin / accel, 0.0)
        on = tc > 0
        cap = np.sqrt(0.5 * np.minimum(ln[:-1], ln[1:]) / np.where(on, tc, 1.0))
        u[1:-1] = np.where(on, np.minimum(u[1:-1], cap), u[1:-1])
        turn[1:-1] = tc
    u[rest] = 0.0
    turn[rest] = 0.0
    return u, turn


@pytest.mark.parametrize("seed", range(40))
def test_corner_speeds_match_a_numpy_reference(seed: int) -> None:
    """corner_speeds' caps and zones equal a plain numpy formulation bit for bit (straight
    runs, reversals and zero-length legs included)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    pts = rng.normal(size=(n, 3)) * 10.0
    if n > 4:
        pts[2] = pts[1] + 0.3 * (pts[1] - pts[0])  # straight on
        pts[3] = pts[2] - 0.5 * (pts[2] - pts[1])  # straight back
        pts[4] = pts[3]  # a zero-length leg
    rest = rng.random(n) < 0.3
    caps = rng.uniform(1.0, 9.0, n - 1)
    accel = float(rng.uniform(0.3, 3.0))
    _, u, turn = corner_speeds(pts, rest, caps, accel)
    ref_u, ref_turn = _corner_reference(pts, rest, caps, accel)
    assert np.array(u).tobytes() == ref_u.tobytes()
    assert np.array(turn).tobytes() == ref_turn.tobytes()


def _profile_reference(ln, v, cap, accel, tc):  # type: ignore[no-untyped-def]
    """The profile's speeds and leg rows with the builtin min and max, term by term."""
    n = len(ln)
    uu = cap[:]
    dd = [2.0 * accel * max(0.0, ln[i] - tc[i] * cap[i] ** 2 - tc[i + 1] * cap[i + 1] ** 2)
          for i in range(n)]
    for k in range(1, n + 1):
        uu[k] = min(uu[k], math.sqrt(uu[k - 1] ** 2 + dd[k - 1]))
    for k in range(n - 1, -1, -1):
        uu[k] = min(uu[k], math.sqrt(uu[k + 1] ** 2 + dd[k]))
    zn = [t * x * x for t, x in zip(tc, uu, strict=True)]
    legs = []
    for i in range(n):
        u0, u1 = uu[i], uu[i + 1]
        ramp = max(0.0, ln[i] - zn[i] - zn[i + 1])
        fastest = math.sqrt(0.5 * (2.0 * accel * ramp + u0 * u0 + u1 * u1))
        slowest = math.sqrt(max(0.0, 0.5 * (u0 * u0 + u1 * u1) - accel * ramp))
        c = max(slowest, min(v[i], fastest))
        d_a = abs(c * c - u0 * u0) / (2.0 * accel)
        d_b = abs(c * c - u1 * u1) / (2.0 * accel)
        d_c = max(0.0, ramp - d_a - d_b)
        legs.append((c, d_a, d_c, d_b, abs(c - u0) / accel, d_c / c if c > 0 else 0.0,
                     abs(c - u1) / accel))
    return uu, zn, legs


@pytest.mark.parametrize("seed", range(40))
def test_profile_rows_match_the_builtin_min_max_formulas(seed: int) -> None:
    """profile_rows gives the speeds, zones and leg rows of the formulas written with the
    builtin min and max, bit for bit (long legs, and legs shorter than their zones)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30))
    scale = 0.01 if seed % 2 else 1.0
    ln = (rng.uniform(0.0, 60.0, n) * scale * (rng.random(n) < 0.95)).tolist()
    caps = rng.uniform(0.5, 10.0, n).tolist()
    kc = (rng.uniform(0.0, 10.0, n + 1) * (rng.random(n + 1) < 0.7)).tolist()
    tc = (rng.uniform(0.0, 0.6, n + 1) * (rng.random(n + 1) < 0.5)).tolist()
    acc = float(rng.uniform(0.2, 3.0))
    uu, zn, legs, _ = profile_rows(ln, caps, kc, acc, tc)
    assert repr((uu, zn, legs)) == repr(_profile_reference(ln, caps, kc, acc, tc))


@pytest.mark.parametrize("seed", SEEDS)
def test_route_speed_caps_from_route_arrays_are_the_same(seed: int) -> None:
    """route_speed_caps given the route's arrays equals reading the knots (no ramp knots),
    and ignores the arrays when ramp knots are present."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 30))
    pts = np.cumsum(rng.uniform(-15.0, 15.0, (n, 3)), axis=0)
    knots = []
    for i in range(n):
        w = Waypoint("corner", tuple(pts[i].tolist()), float(i), float(i))
        knots.append(Knot(w, i in (0, n - 1) or rng.random() < 0.2, False,
                          float(rng.uniform(2.0, 8.0))))
    assert route_speed_caps(knots, 2.0, route_arrays(knots)) == route_speed_caps(knots, 2.0)
    ramped = [*knots[:2], replace(knots[2], origin="ramp"), *knots[2:]]
    got = route_speed_caps(ramped, 2.0, route_arrays(ramped))
    assert got == route_speed_caps(ramped, 2.0) and 2 not in got


@pytest.mark.parametrize("seed", SEEDS)
def test_summary_rings_read_together_match_one_by_one(seed: int) -> None:
    """The footprint rings read in one coordinate call equal each polygon's own exterior and
    holes (closing point dropped), for plain, holed and multi-part footprints."""
    from shapely.geometry import MultiPolygon

    from gcsplan.planning.summary import _polygons

    rng = np.random.default_rng(seed)
    polys = []
    for _ in range(int(rng.integers(1, 12))):
        x, y = rng.uniform(-100, 100, 2)
        w, h = rng.uniform(4, 30, 2)
        outer = box(x, y, x + w, y + h)
        kind = rng.integers(3)
        if kind == 1:
            outer = outer.difference(box(x + 1, y + 1, x + w / 2, y + h / 2))
        elif kind == 2:
            outer = MultiPolygon([outer, box(x + w + 5, y, x + w + 6, y + 1)])
        polys.append(outer)
    got = _polygons(polys)
    for poly, (ring, holes) in zip(polys, got, strict=True):
        part = poly if isinstance(poly, Polygon) else max(poly.geoms, key=lambda g: g.area)
        ext = [tuple(c) for c in part.exterior.coords]
        assert ring == tuple(ext[:-1])
        assert holes == tuple(tuple(tuple(c) for c in h.coords)[:-1] for h in part.interiors)


@pytest.mark.parametrize("seed", SEEDS)
def test_collision_samples_by_horner_match_the_polynomials(seed: int) -> None:
    """The collision check's sample positions equal the legs' polynomials at the sampled
    normalised times to rounding (extended-precision sums of powers as the reference)."""
    from gcsplan.planning.repair import _sample_positions

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    tau = rng.uniform(0.05, 9.0, n)
    coef = solve_min_snap(tau, rng.uniform(-80, 80, (n + 1, 3)), rng.random(n + 1) < 0.4)
    leg = rng.integers(0, n, 400)
    s = rng.random(400)
    got = _sample_positions(coef, tau, leg, s)
    t = (s * tau[leg]).astype(np.longdouble)
    c = coef[:, leg, :].astype(np.longdouble)
    powers = t[:, None] ** np.arange(8)[None, :]
    ref = np.einsum("amp,mp->ma", c, powers)
    size = np.einsum("amp,mp->ma", np.abs(c), powers)
    assert np.all(np.abs(got - ref) <= 64 * np.finfo(float).eps * size + 1e-12)
