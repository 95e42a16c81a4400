"""UAV timing: synchronised zone entries and exits, then every waypoint (paper Section 5).

Zones are timed in an order compatible with every route (a topological order of
the zone visits). For zone c with son S and fathers F:

- eq. 4: the son's time in the zone is ``Δt_c = 2 d_in / v_chall + service``,
  ``d_in`` its path length from entry to exit; its mean speed inside is
  v_chall/2 (eq. 5). Δt_c is lengthened only where the vehicle could not fly
  that in time (see *feasibility* below), or where a flyover father's crossing
  would need a mean speed above v_cruise/2;
- eq. 7-8 (eq. 7 read as distance over mean speed): every participant h flies
  from its previous synchronisation point (the exit of its previous zone, or
  take-off at t = 0) to its entry point; the one that arrives last at v_cruise/2
  sets the common entry time T, the others are slowed to arrive together. A
  speed above the cap (v_cruise/2, as in the paper) is capped and everyone's
  arrival re-timed: ``T = max_h(t_prev,h + service_h + max(d_h / cap,
  margin * t_min,h))``;
- *feasibility*: ``t_min`` is :func:`~gcsplan.planning.retime.required_time`,
  the fastest flight of the stretch (stops, climbs and corners included) within
  v_cruise and max_acceleration in the smoothing stage's own speed-profile
  model; every interval between synchronisation points gets at least
  ``margin`` (default 1.2) times it, so that the trajectory stage always has
  room to meet the limits with a smooth polynomial. Where a UAV cannot make the
  common entry in time, the entry moves later, for everyone;
- *waiting*: a UAV whose eq. 7 speed would be a crawl (below ``wait_speed`` of
  the cap) flies there at that speed instead and waits, hovering: a side father
  at its father point, a son or a flyover father at a stop ``wait_offset`` metres
  before its entry point (outside the zone; kind ``corner``, with the wait as its
  hold), from where it moves up to the entry point at that speed, just in time;
- a hovering father holds its point until T + Δt_c; a flyover father crosses
  the zone's top from entry to exit in Δt_c (both are stops), at ``d_F / Δt_c``
  through its father point; where that would crawl (below ``crossing_speed`` of
  v_chall) it crosses at v_chall/2 and hovers at its father point instead.

All other waypoints get times by eq. 10 with the mean speed of their interval;
after its last zone a UAV flies at v_cruise/2 (or slower where feasibility needs
it). Service times are held at the targets. Entry and exit times are assigned,
not accumulated, so son and fathers share them to the last bit: the son and a
flyover father reach (and leave) their entry waypoint at T and reach their exit
waypoint at T + Δt_c; a side father holds its point over the whole interval.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError, PlanningError
from .legs import RawWaypoint
from .model import Waypoint
from .retime import required_time

__all__ = ["Schedule", "TimingParams", "ZoneTiming", "time_routes"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TimingParams:
    """Settings of the timing stage beyond the paper's.

    Parameters
    ----------
    margin : float
        Every interval between synchronisation points lasts at least this many times
        the fastest feasible flight of its path (>= 1; 1.2 leaves the smoothing stage
        room to meet the limits with its design fractions, slower corners and added
        stops; 1.15 was too tight for about one random district mission in thirty).
    wait_speed : float
        Fraction of v_cruise/2 below which an approach to a zone is not crawled: the
        UAV flies at this fraction and waits hovering at its synchronisation point
        instead, in (0, 1]. Set it to a tiny value for the paper's uniform slowing.
    crossing_speed : float
        Fraction of v_chall below which a flyover father does not crawl across the
        zone: it crosses at v_chall/2 and hovers at its father point, in (0, 0.5].
    wait_offset : float
        Metres before its entry point, along its path, where a son or a flyover
        father that is early waits (outside the zone, so that it does not hover on
        the boundary before its fathers are in place; at most half the last leg, or
        the corner that starts a last leg shorter than twice this), > 0.
    """

    margin: float = 1.2
    wait_speed: float = 0.5
    crossing_speed: float = 0.25
    wait_offset: float = 10.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin) and self.margin >= 1.0):
            raise ParameterError(f"margin: expected a value >= 1, got {self.margin!r}")
        if not 0 < self.wait_speed <= 1:
            raise ParameterError(
                f"wait_speed: expected a fraction in (0, 1], got {self.wait_speed!r}"
            )
        if not self.wait_offset > 0:
            raise ParameterError(f"wait_offset: expected a value > 0 m, got {self.wait_offset!r}")
        if not 0 < self.crossing_speed <= 0.5:
            raise ParameterError(
                f"crossing_speed: expected a fraction in (0, 0.5], got {self.crossing_speed!r}"
            )


@dataclass(frozen=True)
class ZoneTiming:
    """Common entry and exit times (s) of a zone and the speeds used to reach it."""

    id: str
    entry: float
    exit: float
    duration: float
    son_path: float
    """d_in, metres."""
    speeds: Mapping[int, float]
    """UAV index -> mean speed (m/s) flown from its previous synchronisation point."""
    waits: Mapping[int, float]
    """UAV index -> seconds spent hovering at its synchronisation point before the entry."""


@dataclass(frozen=True)
class Schedule:
    """Timed waypoints per UAV and the zone timings in the order they were solved."""

    waypoints: tuple[tuple[Waypoint, ...], ...]
    zones: tuple[ZoneTiming, ...]


def _arc(wps: Sequence[RawWaypoint]) -> FloatArray:
    p = np.array([w.pos for w in wps], dtype=float)
    if p.shape[0] < 2:
        return np.zeros(p.shape[0])
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def _zone_order(events: Sequence[Sequence[str]], first_s: Mapping[str, float]) -> list[str]:
    succ: dict[str, set[str]] = {}
    indeg: dict[str, int] = {}
    for seq in events:
        for z in seq:
            succ.setdefault(z, set())
            indeg.setdefault(z, 0)
        for a, b in itertools.pairwise(seq):
            if b not in succ[a]:
                succ[a].add(b)
                indeg[b] += 1
    order: list[str] = []
    ready = sorted((first_s[z], z) for z, d in indeg.items() if d == 0)
    while ready:
        _, z = ready.pop(0)
        order.append(z)
        for w in sorted(succ[z]):
            indeg[w] -= 1
            if indeg[w] == 0:
                ready.append((first_s[w], w))
                ready.sort()
    if len(order) != len(indeg):
        stuck = sorted(set(indeg) - set(order))
        raise PlanningError(
            f"zones {', '.join(stuck)}: the routes visit them in orders that cannot be "
            f"synchronised (a cycle of waits)"
        )
    return order


class _Clock:
    """Times of one UAV's waypoints as they are filled in."""

    def __init__(self, wps: Sequence[RawWaypoint], accel: float | None, margin: float) -> None:
        self.wps = list(wps)
        self.s = _arc(wps)
        n = len(wps)
        self.arr = np.full(n, np.nan)
        self.dep = np.full(n, np.nan)
        self.arr[0] = 0.0
        self.dep[0] = wps[0].hold
        self.last = 0  # index of the last waypoint with known departure
        self.accel, self.margin = accel, margin
        self.entry = {w.entry_of: i for i, w in enumerate(self.wps) if w.entry_of}
        self.exit = {w.exit_of: i for i, w in enumerate(self.wps) if w.exit_of}

    def insert(self, k: int, w: RawWaypoint) -> None:
        """Insert an untimed waypoint before index k (after the timed ones)."""
        a, b = np.asarray(self.wps[k - 1].pos), np.asarray(w.pos)
        s = float(self.s[k - 1] + np.linalg.norm(b - a))
        self.wps.insert(k, w)
        self.s = np.insert(self.s, k, s)
        self.arr = np.insert(self.arr, k, np.nan)
        self.dep = np.insert(self.dep, k, np.nan)
        for idx in (self.entry, self.exit):
            for z, i in idx.items():
                if i >= k:
                    idx[z] = i + 1

    def remove(self, k: int) -> None:
        """Undo :meth:`insert` of the waypoint at index k."""
        del self.wps[k]
        self.s = np.delete(self.s, k)
        self.arr = np.delete(self.arr, k)
        self.dep = np.delete(self.dep, k)
        for idx in (self.entry, self.exit):
            for z, i in idx.items():
                if i > k:
                    idx[z] = i - 1

    def service_between(self, i0: int, i1: int) -> float:
        return float(sum(w.hold for w in self.wps[i0 + 1 : i1]))

    def min_time(self, i0: int, i1: int, speed: float) -> float:
        """Shortest flight time (s, holds excluded) from waypoint i0 to i1 that the
        trajectory stage is sure to meet: ``margin`` times the fastest feasible one."""
        if self.accel is None or i1 <= i0:
            return 0.0
        w = self.wps[i0 : i1 + 1]
        pts = np.fromiter(itertools.chain.from_iterable(x.pos for x in w), float, 3 * len(w))
        rest = [x.stop or x.hold > 0 or x.kind == "slot" for x in w]
        rest[0] = rest[-1] = True  # every synchronisation point is a stop
        fastest = required_time(pts.reshape(-1, 3), rest, [speed] * (len(w) - 1), self.accel)
        return self.margin * float(fastest)

    def flight(self, i0: int, i1: int, speed: float, cruise: float) -> float:
        """Flight time (s, holds excluded) from i0 to i1 at mean ``speed`` or slower."""
        d = float(self.s[i1] - self.s[i0])
        return max(d / speed, self.min_time(i0, i1, cruise))

    def fill(self, i1: int, t1: float, speed: float | None = None) -> float:
        """Times for last+1..i1 so that arrival at i1 is exactly t1; returns the mean speed.

        Eq. 10: every leg at one mean speed (``speed``, or the one that fills the time).
        """
        i0 = self.last
        t0 = float(self.dep[i0])
        d = float(self.s[i1] - self.s[i0])
        tw = self.service_between(i0, i1)
        moving = t1 - t0 - tw
        if d <= 1e-12:
            # no distance to cover: wait at the previous point
            self.dep[i0] = t1 - tw
            t0 = float(self.dep[i0])
            v = 0.0
        else:
            v = d / moving if speed is None else speed
        t = t0
        for k in range(i0 + 1, i1 + 1):
            leg = float(self.s[k] - self.s[k - 1])
            t = t + (leg / v if leg > 0 and v > 0 else 0.0)
            self.arr[k] = t
            self.dep[k] = t + self.wps[k].hold
            t = float(self.dep[k])
        self.arr[i1] = t1
        self.dep[i1] = t1 + self.wps[i1].hold
        self.last = i1
        return v


def time_routes(
    legs: Sequence[Sequence[RawWaypoint]],
    sons: Mapping[str, int],
    fathers: Mapping[str, Sequence[tuple[int, str]]],
    cruise_speed: float,
    challenging_speed: float,
    max_acceleration: float | None = None,
    params: TimingParams | None = None,
) -> Schedule:
    """Time every UAV's waypoints (see the module docstring).

    Parameters
    ----------
    legs : per UAV, its untimed waypoints (from :func:`gcsplan.planning.legs.expand_route`).
    sons : zone id -> son UAV index.
    fathers : zone id -> [(father UAV index, "hover" | "flyover")].
    cruise_speed, challenging_speed : v_cruise and v_chall, m/s.
    max_acceleration : m/s^2; when given, no interval is timed shorter than
        ``params.margin`` times the fastest the vehicle can fly it.
    params : TimingParams, optional
        Feasibility margin and the crawl thresholds.
    """
    prm = params or TimingParams()
    cap = cruise_speed / 2.0
    v_in = challenging_speed / 2.0
    slowest = prm.wait_speed * cap
    clocks = [_Clock(w, max_acceleration, prm.margin) for w in legs]
    events: list[list[str]] = []
    first_s: dict[str, float] = {}
    for c in clocks:
        seq = sorted(c.entry, key=lambda z: c.entry[z])
        events.append(seq)
        for z in seq:
            first_s[z] = min(first_s.get(z, np.inf), float(c.s[c.entry[z]]))
    timings: list[ZoneTiming] = []
    for z in _zone_order(events, first_s):
        son = sons[z]
        members = [h for h in range(len(clocks)) if z in clocks[h].entry]
        modes = dict(fathers.get(z, ()))
        cs = clocks[son]
        i_in, i_out = cs.entry[z], cs.exit[z]
        d_in = float(cs.s[i_out] - cs.s[i_in])
        service_in = cs.service_between(i_in, i_out)
        duration = service_in + cs.flight(i_in, i_out, v_in, challenging_speed)
        for h in members:
            i1, i2 = clocks[h].entry[z], clocks[h].exit[z]
            if h != son and i2 > i1 and modes.get(h) == "flyover":
                # a flyover crossing: at most v_cruise/2 on average, and feasible
                c = clocks[h]
                cross = c.service_between(i1, i2) + c.flight(i1, i2, cap, cruise_speed)
                duration = max(duration, cross)
        arrive = []
        for h in members:
            c = clocks[h]
            i1 = c.entry[z]
            arrive.append(
                float(c.dep[c.last])
                + c.service_between(c.last, i1)
                + c.flight(c.last, i1, cap, cruise_speed)
            )
        entry = max(arrive)
        leave = entry + duration
        speeds: dict[int, float] = {}
        waits: dict[int, float] = {}
        for h in members:
            c = clocks[h]
            speeds[h], waits[h] = _approach(c, z, entry, slowest, cruise_speed, prm.wait_offset)
            i1, i2 = c.entry[z], c.exit[z]
            if h == son:
                c.fill(i2, leave)
            elif i2 == i1:  # hovering father
                c.dep[i1] = leave
            else:
                _cross(c, i1, i2, leave, prm.crossing_speed * challenging_speed, v_in,
                       cruise_speed)
            c.last = i2
        timings.append(ZoneTiming(z, entry, leave, duration, d_in, speeds, waits))
    out = []
    for c in clocks:
        n = len(c.wps)
        if c.last < n - 1:
            i0 = c.last
            t_end = (
                float(c.dep[i0])
                + c.service_between(i0, n - 1)
                + c.flight(i0, n - 1, cap, cruise_speed)
            )
            c.fill(n - 1, t_end)
        out.append(tuple(_waypoint(w, float(a), float(dp)) for w, a, dp in
                         zip(c.wps, c.arr, c.dep, strict=True)))
    return Schedule(tuple(out), tuple(timings))


def _approach(c: _Clock, zone: str, entry: float, slowest: float, cruise: float,
              offset: float) -> tuple[float, float]:
    """Time the approach to the synchronisation point of ``zone`` for the common entry.

    Eq. 7-8: the mean speed that arrives exactly at ``entry``. Below ``slowest`` the
    UAV flies at ``slowest`` (or as fast as feasibility allows) and waits: a side
    father at its father point, a son or flyover father at a stop ``offset`` metres
    before its entry point (inserted), from where it moves up to the entry point
    just in time. Returns (mean speed, seconds of waiting).
    """
    i0, i1 = c.last, c.entry[zone]
    d = float(c.s[i1] - c.s[i0])
    service = c.service_between(i0, i1)
    moving = entry - float(c.dep[i0]) - service
    if d <= 1e-12 or d / moving >= slowest:
        return c.fill(i1, entry), 0.0
    if c.exit[zone] == i1:  # a side father waits at its own point
        early = float(c.dep[i0]) + service + c.flight(i0, i1, slowest, cruise)
        if early >= entry:
            return c.fill(i1, entry), 0.0
        v = c.fill(i1, early)
        c.dep[i1] = entry + c.wps[i1].hold
        return v, entry - early
    a, b = np.asarray(c.wps[i1 - 1].pos), np.asarray(c.wps[i1].pos)
    leg = float(np.linalg.norm(b - a))
    if i1 - 1 < i0 or leg < 2e-2:
        return c.fill(i1, entry), 0.0
    prev = c.wps[i1 - 1]
    if leg < 2.0 * offset and i1 - 1 > i0 and prev.kind == "corner" and not prev.stop:
        # a short last leg after a corner: wait at that corner
        w, inserted = i1 - 1, False
        c.wps[w] = replace(prev, stop=True)
    else:
        pos = b + (a - b) * (min(offset, 0.5 * leg) / leg)
        w, inserted = i1, True
        c.insert(w, RawWaypoint("corner", (float(pos[0]), float(pos[1]), float(pos[2])),
                                stop=True))
        i1 += 1
    early = float(c.dep[i0]) + service + c.flight(i0, w, slowest, cruise)
    go = entry - c.flight(w, i1, slowest, cruise)
    if early >= go:  # no time to wait after all
        if inserted:
            c.remove(w)
        else:
            c.wps[w] = prev
        return c.fill(c.entry[zone], entry), 0.0
    v = c.fill(w, early)
    c.dep[w] = go
    c.fill(i1, entry)
    return v, go - early


def _cross(c: _Clock, i1: int, i2: int, leave: float, floor: float, speed: float,
           cruise: float) -> None:
    """Time a flyover father's crossing from its entry (departed) to its exit at ``leave``."""
    d_f = float(c.s[i2] - c.s[i1])
    moving = leave - float(c.dep[i1]) - c.service_between(i1, i2)
    f = next((k for k in range(i1 + 1, i2) if c.wps[k].kind == "father"), None)
    if f is None or d_f <= 1e-12 or d_f / moving >= floor:
        c.fill(i2, leave)
        return
    # A crawl: cross at the son's mean speed and hover at the father point instead.
    c.wps[f] = replace(c.wps[f], stop=True)
    before = c.flight(i1, f, speed, cruise)
    after = c.flight(f, i2, speed, cruise)
    t_f = float(c.dep[i1]) + c.service_between(i1, f) + before
    t_go = leave - c.service_between(f, i2) - after
    if t_go < t_f:  # no room to hover: cross at one speed after all
        c.wps[f] = replace(c.wps[f], stop=False)
        c.fill(i2, leave)
        return
    c.fill(f, t_f)
    c.dep[f] = t_go
    c.fill(i2, leave)


def _waypoint(w: RawWaypoint, arrival: float, departure: float) -> Waypoint:
    kind = w.kind
    return Waypoint(
        kind=kind,
        enu=w.pos,
        arrival=arrival,
        departure=departure,
        id=w.id,
        stop=w.stop,
        zone=w.zone,
    )
