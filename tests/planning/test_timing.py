"""Section 5 timing re-derived independently from the planned waypoints, and eq. 2 / alpha(k)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from shapely.geometry import Point

from gcsplan.planning.assignment import alpha_schedule, eq2_cost
from gcsplan.planning.pipeline import plan_routes
from gcsplan.planning.retime import required_time
from gcsplan.planning.timing import TimingParams
from gcsplan.scenario.load import load_scenario


@pytest.fixture(scope="module")
def cases(city_factory):
    """Plans of random cities and of the shipped paper-synthetic scenario."""
    out = []
    for seed in (2, 5, 11, 17):
        sc = city_factory(seed, n_targets=9, uavs=4, altitude=(12.0, 40.0) if seed % 2 else 20.0)
        out.append((sc, plan_routes(sc)))
    sc = load_scenario("paper-synthetic")
    out.append((sc, plan_routes(sc)))
    return out


MARGIN = TimingParams().margin


def _sync_points(plan):
    """Per UAV: list of (zone, entry index, exit index) in route order."""
    out = {}
    for u in plan.uavs:
        ev = []
        for k, w in enumerate(u.waypoints):
            if w.kind == "entry":
                ev.append([w.zone, k, None])
            elif w.kind == "exit":
                ev[-1][2] = k
            elif w.kind == "father" and w.stop and w.zone is not None:
                zp = plan.zone(w.zone)
                if any(f.uav == u.id and f.mode == "hover" for f in zp.fathers):
                    ev.append([w.zone, k, k])
        out[u.id] = ev
    return out


def _fastest(wps, speed, accel):
    """The model's fastest flight over waypoints ``wps``, stopping at both ends."""
    p = np.array([w.enu for w in wps])
    rest = [w.stop or w.hold > 0 or w.kind == "slot" for w in wps]
    rest[0] = rest[-1] = True
    return required_time(p, rest, np.full(len(p) - 1, speed), accel)


def _path(wps):
    p = np.array([w.enu for w in wps])
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def test_entry_times_follow_eq7_8_with_the_cap(cases):
    """Each zone's entry is max over its UAVs of t_prev + service + d / (v_cruise / 2), or of
    the margin times the vehicle's fastest feasible flight there if that is longer."""
    for sc, plan in cases:
        cap = sc.fleet.cruise_speed / 2
        sync = _sync_points(plan)
        for zp in sorted((z for z in plan.zones if z.son is not None), key=lambda z: z.entry):
            arrivals = []
            for uid, events in sync.items():
                wps = plan.uav(uid).waypoints
                for n, (zone, i_in, _) in enumerate(events):
                    if zone != zp.id:
                        continue
                    i0 = 0 if n == 0 else events[n - 1][2]
                    t0 = wps[i0].departure if n else 0.0
                    service = sum(sc.target(w.id).service_time for w in wps[i0 + 1 : i_in]
                                  if w.kind == "target")
                    fastest = _fastest(wps[i0 : i_in + 1], 2 * cap, sc.fleet.max_acceleration)
                    arrivals.append(t0 + service + max(_path(wps[i0 : i_in + 1]) / cap,
                                                       MARGIN * fastest))
            assert len(arrivals) == 1 + len(zp.fathers)
            assert zp.entry == pytest.approx(max(arrivals), abs=1e-6)


def _waits(wps):
    """Indices of the wait stops (corners held before a zone entry)."""
    return [k for k, w in enumerate(wps) if w.kind == "corner" and w.stop and w.hold > 0]


def test_nobody_crawls_to_a_zone(cases):
    """An approach to a zone is flown at v_cruise / 4 mean speed or faster, or as fast as it
    can be; an early UAV waits hovering outside the zone, then moves up to its entry."""
    for sc, plan in cases:
        slowest = TimingParams().wait_speed * sc.fleet.cruise_speed / 2
        waited = 0
        for uid, events in _sync_points(plan).items():
            wps = plan.uav(uid).waypoints
            for n, (zone, i_in, _) in enumerate(events):
                i0 = 0 if n == 0 else events[n - 1][2]
                cuts = [i0, *(k for k in _waits(wps) if i0 < k < i_in), i_in]
                assert len(cuts) <= 3
                if len(cuts) == 3:
                    waited += 1
                    assert cuts[1] == i_in - 1 and wps[i_in - 1].departure < zp_entry(plan, zone)
                for a, b in itertools.pairwise(cuts):
                    seg = wps[a : b + 1]
                    hold = sum(w.hold for w in seg[1:-1])
                    moving = seg[-1].arrival - seg[0].departure - hold
                    fastest = _fastest(seg, sc.fleet.cruise_speed, sc.fleet.max_acceleration)
                    assert _path(seg) / moving >= slowest * (1 - 1e-9) or moving == pytest.approx(
                        MARGIN * fastest, rel=1e-9
                    )
        if sc.name == "paper-synthetic":
            assert waited > 0  # the shipped scenario has early UAVs


def zp_entry(plan, zone):
    """The common entry time of a zone."""
    return plan.zone(zone).entry


def test_zone_duration_is_eq4(cases):
    """exit - entry = 2 d_in / v_chall + service inside, d_in along the son's path (unless the
    son or a flyover father could not fly its part in that time)."""
    for sc, plan in cases:
        for zp in plan.zones:
            if zp.son is None:
                continue
            wps = plan.uav(zp.son).waypoints
            i = next(k for k, w in enumerate(wps) if w.kind == "entry" and w.zone == zp.id)
            j = next(k for k, w in enumerate(wps) if w.kind == "exit" and w.zone == zp.id)
            service = sum(sc.target(w.id).service_time for w in wps[i:j] if w.kind == "target")
            fleet = sc.fleet
            expected = [
                2 * _path(wps[i : j + 1]) / fleet.challenging_speed + service,
                service + MARGIN * _fastest(wps[i : j + 1], fleet.challenging_speed,
                                            fleet.max_acceleration),
            ]
            for f in zp.fathers:
                if f.mode == "flyover":
                    fw = plan.uav(f.uav).waypoints
                    a = next(k for k, w in enumerate(fw) if w.kind == "entry" and w.zone == zp.id)
                    b = next(k for k, w in enumerate(fw) if w.kind == "exit" and w.zone == zp.id)
                    expected += [_path(fw[a : b + 1]) / (fleet.cruise_speed / 2),
                                 MARGIN * _fastest(fw[a : b + 1], fleet.cruise_speed,
                                                   fleet.max_acceleration)]
            assert zp.exit - zp.entry == pytest.approx(max(expected), rel=1e-12)


def test_eq10_one_mean_speed_between_sync_points(cases):
    """Between two synchronisation points every leg of a UAV has the same mean speed."""
    for _, plan in cases:
        sync = _sync_points(plan)
        for u in plan.uavs:
            if len(u.waypoints) < 2:
                continue
            cuts = sorted({0, len(u.waypoints) - 1, *(k for e in sync[u.id] for k in e[1:]),
                           *_waits(u.waypoints)})
            for a, b in itertools.pairwise(cuts):
                speeds = []
                for w0, w1 in itertools.pairwise(u.waypoints[a : b + 1]):
                    if w0.zone is not None and w1.zone is not None and w0.zone == w1.zone \
                            and any(zp.son == u.id and zp.id == w0.zone for zp in plan.zones):
                        continue  # inside the son's own zone: v_chall / 2, checked elsewhere
                    d = np.linalg.norm(np.subtract(w1.enu, w0.enu))
                    speeds.append(d / (w1.arrival - w0.departure))
                if speeds and not any(
                    w.kind == "father" and w.stop and w.zone for w in u.waypoints[a + 1 : b]
                ):
                    assert max(speeds) == pytest.approx(min(speeds), rel=1e-9)


def test_uavs_after_their_last_zone_fly_at_half_cruise(cases):
    """From the last synchronisation point to landing the mean speed is v_cruise / 2,
    unless the margin times the vehicle's fastest feasible flight there is slower."""
    for sc, plan in cases:
        sync = _sync_points(plan)
        for u in plan.uavs:
            if len(u.waypoints) < 2:
                continue
            start = sync[u.id][-1][2] if sync[u.id] else 0
            w = u.waypoints
            hold = sum(x.departure - x.arrival for x in w[start + 1 : -1])
            moving = w[-1].arrival - w[start].departure - hold
            fastest = _fastest(w[start:], sc.fleet.cruise_speed, sc.fleet.max_acceleration)
            expected = max(_path(w[start:]) / (sc.fleet.cruise_speed / 2), MARGIN * fastest)
            assert moving == pytest.approx(expected, rel=1e-9)


def test_alpha_schedule_is_quadratic_with_its_ends_and_peak():
    """alpha(1) = alpha(n) = alpha_min, peak alpha_max mid-way, constant second difference."""
    for n in (3, 8, 15, 90):
        a = np.array([alpha_schedule(k, n, 0.1, 1.0) for k in range(1, n + 1)])
        assert a[0] == pytest.approx(0.1) and a[-1] == pytest.approx(0.1)
        assert a.max() == pytest.approx(1.0, abs=0.5 / n if n % 2 == 0 else 1e-12)
        assert np.allclose(np.diff(a, 2), np.diff(a, 2)[0])


def test_eq2_cost_by_hand():
    """f_p for lengths [100, 0] adding 50 m to UAV 1 at alpha = 2, computed by hand."""
    lengths = np.array([100.0, 0.0])
    new = np.array([100.0, 50.0])
    expected = (np.std(new, ddof=1) / 2 + 2 * 50) / new.mean()
    assert eq2_cost(lengths, 1, 50.0, 2.0) == pytest.approx(expected)
    # a small alpha prefers the even split, a large one the small increase
    low = [eq2_cost(lengths, g, inc, 0.05) for g, inc in ((0, 10.0), (1, 60.0))]
    high = [eq2_cost(lengths, g, inc, 20.0) for g, inc in ((0, 10.0), (1, 60.0))]
    assert int(np.argmin(low)) == 1 and int(np.argmin(high)) == 0


def test_early_uavs_wait_outside_their_zone_just_before_the_entry(cases):
    """A wait stop lies on the last leg before the entry, wait_offset back (or at the corner
    that starts a last leg shorter than twice that), outside the zone's footprint or above
    its ceiling."""
    offset = TimingParams().wait_offset
    seen = 0
    for sc, plan in cases:
        for u in plan.uavs:
            w = u.waypoints
            for k in _waits(w):
                nxt = w[k + 1]
                assert nxt.kind == "entry"
                gap = float(np.linalg.norm(np.subtract(nxt.enu, w[k].enu)))
                assert 0 < gap <= 2 * offset + 1e-9
                zone = sc.zone(nxt.zone)
                x, y, z = w[k].enu
                inside = zone.footprint.buffer(-1e-6).contains(Point(x, y))
                assert not inside or z >= zone.ceiling - 1e-9
                assert w[k].departure < nxt.arrival == plan.zone(nxt.zone).entry
                seen += 1
    assert seen > 0


def test_flyover_fathers_do_not_crawl_over_the_zone(cases):
    """A flyover father crosses at v_chall / 4 or faster, or hovers at its father point."""
    floor = TimingParams().crossing_speed
    for sc, plan in cases:
        for zp in plan.zones:
            for f in zp.fathers:
                if f.mode != "flyover":
                    continue
                w = plan.uav(f.uav).waypoints
                a = next(k for k, x in enumerate(w) if x.kind == "entry" and x.zone == zp.id)
                b = next(k for k, x in enumerate(w) if x.kind == "exit" and x.zone == zp.id)
                hold = sum(x.hold for x in w[a + 1 : b])
                speed = _path(w[a : b + 1]) / (zp.exit - zp.entry - hold)
                point = next(x for x in w[a:b] if x.kind == "father")
                assert speed >= floor * sc.fleet.challenging_speed * (1 - 1e-9) or (
                    point.stop and point.hold > 0
                )
