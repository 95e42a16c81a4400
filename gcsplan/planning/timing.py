"""UAV timing: synchronised zone entries and exits, then every waypoint (paper Section 5).

Zones are timed in an order compatible with every route (a topological order of
the zone visits). For zone c with son S and fathers F:

- eq. 4: the son's time in the zone is ``Δt_c = 2 d_in / v_chall + service``,
  ``d_in`` its path length from entry to exit; its mean speed inside is
  v_chall/2 (eq. 5);
- eq. 7-8 (eq. 7 read as distance over mean speed): every participant h flies
  from its previous synchronisation point (the exit of its previous zone, or
  take-off at t = 0) to its entry point at one mean speed; the one that left
  last gets v_cruise/2, the others the speed that makes them arrive together.
  A speed above the cap (v_cruise/2, as in the paper) is capped and everyone's
  arrival re-timed. The vehicle's capability also bounds the time: a leg
  with stops and turns cannot be flown faster than
  :func:`~gcsplan.planning.retime.required_time` allows within v_cruise and
  max_acceleration (the smoothing stage's own speed-profile model), so the common
  entry time is ``T = max_h(t_prev,h + service_h + max(d_h / cap, t_min,h))``;
- a hovering father holds its point from T to T + Δt_c; a flyover father
  crosses the zone's top between entry and exit at ``d_F / Δt_c`` (holding at its
  point if that would exceed the cap).

All other waypoints get times by eq. 10 with the mean speed of their interval;
after its last zone a UAV flies at v_cruise/2 (or slower where the same
capability bound needs it). Service times are held at the targets. Entry and
exit times are assigned, not accumulated, so son and fathers share them to the
last bit.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..errors import PlanningError
from .legs import RawWaypoint
from .model import Waypoint
from .retime import required_time

__all__ = ["Schedule", "ZoneTiming", "time_routes"]

FloatArray = NDArray[np.float64]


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
    """UAV index -> mean speed (m/s) from its previous synchronisation point."""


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

    def __init__(self, wps: Sequence[RawWaypoint]) -> None:
        self.wps = list(wps)
        self.s = _arc(wps)
        n = len(wps)
        self.arr = np.full(n, np.nan)
        self.dep = np.full(n, np.nan)
        self.arr[0] = 0.0
        self.dep[0] = wps[0].hold
        self.last = 0  # index of the last waypoint with known departure

    def service_between(self, i0: int, i1: int) -> float:
        return float(sum(w.hold for w in self.wps[i0 + 1 : i1]))

    def min_time(self, i0: int, i1: int, speed: float, accel: float | None) -> float:
        """Shortest flight time (holds excluded) from waypoint i0 to i1 within the limits."""
        if accel is None or i1 <= i0:
            return 0.0
        w = self.wps[i0 : i1 + 1]
        pts = np.array([x.pos for x in w], dtype=float)
        rest = np.array([x.stop or x.hold > 0 or x.kind == "slot" for x in w], dtype=bool)
        return float(required_time(pts, rest, np.full(len(w) - 1, speed), accel))

    def fill(self, i1: int, t1: float, speed: float | None = None) -> float:
        """Times for last+1..i1 so that arrival at i1 is exactly t1; returns the mean speed."""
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
) -> Schedule:
    """Time every UAV's waypoints (see the module docstring).

    Parameters
    ----------
    legs : per UAV, its untimed waypoints (from :func:`gcsplan.planning.legs.expand_route`).
    sons : zone id -> son UAV index.
    fathers : zone id -> [(father UAV index, "hover" | "flyover")].
    cruise_speed, challenging_speed : v_cruise and v_chall, m/s.
    max_acceleration : m/s^2; when given, no interval is timed shorter than the vehicle
        can fly it (see the module docstring).
    """
    cap = cruise_speed / 2.0
    v_in = challenging_speed / 2.0
    clocks = [_Clock(w) for w in legs]
    entry_idx: list[dict[str, int]] = []
    exit_idx: list[dict[str, int]] = []
    events: list[list[str]] = []
    first_s: dict[str, float] = {}
    for c in clocks:
        ei = {w.entry_of: i for i, w in enumerate(c.wps) if w.entry_of}
        xi = {w.exit_of: i for i, w in enumerate(c.wps) if w.exit_of}
        entry_idx.append(ei)
        exit_idx.append(xi)
        seq = sorted(ei, key=lambda z: ei[z])
        events.append(seq)
        for z in seq:
            first_s[z] = min(first_s.get(z, np.inf), float(c.s[ei[z]]))
    timings: list[ZoneTiming] = []
    for z in _zone_order(events, first_s):
        son = sons[z]
        members = [h for h in range(len(clocks)) if z in entry_idx[h]]
        cs = clocks[son]
        i_in, i_out = entry_idx[son][z], exit_idx[son][z]
        d_in = float(cs.s[i_out] - cs.s[i_in])
        duration = d_in / v_in + cs.service_between(i_in, i_out)
        arrive = []
        for h in members:
            c = clocks[h]
            i1 = entry_idx[h][z]
            d = float(c.s[i1] - c.s[c.last])
            fly = max(d / cap, c.min_time(c.last, i1, cruise_speed, max_acceleration))
            arrive.append(float(c.dep[c.last]) + c.service_between(c.last, i1) + fly)
        entry = max(arrive)
        leave = entry + duration
        speeds: dict[int, float] = {}
        modes = dict(fathers.get(z, ()))
        for h in members:
            c = clocks[h]
            speeds[h] = c.fill(entry_idx[h][z], entry)
            i1, i2 = entry_idx[h][z], exit_idx[h][z]
            if h == son:
                c.fill(i2, leave, speed=v_in)
            elif i2 == i1:  # hovering father
                c.dep[i1] = leave
            else:
                d_f = float(c.s[i2] - c.s[i1])
                v_f = d_f / duration if duration > 0 else 0.0
                if v_f > cap and modes.get(h) == "flyover":
                    f = next(k for k in range(i1, i2 + 1) if c.wps[k].kind == "father")
                    c.wps[f] = replace(c.wps[f], stop=True)
                    c.fill(f, entry + float(c.s[f] - c.s[i1]) / cap, speed=cap)
                    c.dep[f] = leave - float(c.s[i2] - c.s[f]) / cap
                    c.fill(i2, leave, speed=cap)
                else:
                    c.fill(i2, leave)
            c.arr[i2] = c.arr[i2] if i2 == i1 else leave
            c.last = i2
        timings.append(ZoneTiming(z, entry, leave, duration, d_in, speeds))
    out = []
    for c in clocks:
        n = len(c.wps)
        if c.last < n - 1:
            i0 = c.last
            d = float(c.s[-1] - c.s[i0])
            fly = max(d / cap, c.min_time(i0, n - 1, cruise_speed, max_acceleration))
            t_end = float(c.dep[i0]) + c.service_between(i0, n - 1) + fly
            c.fill(n - 1, t_end)
        out.append(tuple(_waypoint(w, float(a), float(dp)) for w, a, dp in
                         zip(c.wps, c.arr, c.dep, strict=True)))
    return Schedule(tuple(out), tuple(timings))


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
