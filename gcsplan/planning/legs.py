"""From point routes to waypoint sequences: slots, corners, zone entry and exit points.

Each UAV's route (depot ... depot over the edge table) becomes the sequence the
timing stage and the trajectory stage work on:

``slot`` (ground, stop) -> ``slot`` (climbed vertically to the depot's altitude,
or to where the depot leg climbs to, stop) -> corners and targets along the edge
polylines -> ... -> ``slot`` (air, stop) -> ``slot`` (ground, stop).

The depot of the paper is replaced by the UAV's slot: a vertical leg leaving
the depot is moved above the slot, and where the shifted first (or last) leg
would touch an obstacle (or a zone) the leg is planned afresh from the slot
on the edge table. A son gets an
``entry`` and an ``exit`` waypoint where its path enters and leaves its zone's
prism (a_h^c, b_h^c), and comes to rest at both: it changes there between
cruise flight and the slow cooperative flight (below v_chall) inside, with its
fathers already in place. A flyover father gets entry and exit waypoints where
its path crosses into and out of the projection of the zone's top face, and
also comes to rest at both: every synchronisation point is a stop, so the
intervals between them can be timed and smoothed independently (the crossing
itself is slow, so the stops cost next to nothing). Consecutive duplicate points
are merged, so no leg has zero length.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon

from ..errors import PlanningError
from .model import WaypointKind
from .obstacles import ObstacleField
from .routes import PointInfo, Routes

__all__ = ["DepotLegs", "Leg", "RawWaypoint", "expand_route", "fleet_depot_legs"]

FloatArray = NDArray[np.float64]
_MERGE = 1e-6


@dataclass(frozen=True)
class RawWaypoint:
    """A waypoint before timing: ``hold`` is the service time; ``entry_of``/``exit_of`` name
    the zone whose common entry/exit time this waypoint carries."""

    kind: WaypointKind
    pos: tuple[float, float, float]
    id: str | None = None
    stop: bool = False
    zone: str | None = None
    hold: float = 0.0
    entry_of: str | None = None
    exit_of: str | None = None


Leg = list[RawWaypoint]


def _within(a: Sequence[float] | FloatArray, b: Sequence[float] | FloatArray, limit: float,
            inclusive: bool = False) -> bool:
    """``np.linalg.norm(np.subtract(a, b)) < limit`` (``<=`` if ``inclusive``), deciding on
    plain floats where the answer is clear by far more than rounding (numpy is asked only
    near the limit)."""
    q = 0.0
    for x, y in zip(a, b, strict=True):
        d = x - y
        q += d * d
    lim2 = limit * limit
    if q > lim2 * (1.0 + 1e-9):
        return False
    if q < lim2 * (1.0 - 1e-9):
        return True
    dist = float(np.linalg.norm(np.subtract(a, b)))
    return dist <= limit if inclusive else dist < limit


def _point_waypoint(routes: Routes, p: int, service: Mapping[int, float],
                    modes: Mapping[int, str]) -> RawWaypoint:
    inf = routes.info[p]
    x, y, z = (float(c) for c in routes.table.points[p])
    pos = (x, y, z)
    if inf.kind == "target":
        return RawWaypoint("target", pos, inf.label, True, inf.zone, float(service.get(p, 0.0)))
    if inf.kind == "father":
        hover = modes.get(p, "hover") == "hover"
        if hover:
            return RawWaypoint("father", pos, inf.zone, True, inf.zone, 0.0, inf.zone, inf.zone)
        return RawWaypoint("father", pos, inf.zone, False, inf.zone)
    return RawWaypoint("depot", pos, None, False)


def _merge(wps: list[RawWaypoint]) -> list[RawWaypoint]:
    """Merge consecutive waypoints closer than 1 micrometre, keeping the stronger kind."""
    rank = {"corner": 0, "vertex": 0, "depot": 1, "entry": 2, "exit": 2, "slot": 3,
            "father": 4, "target": 5}
    out: list[RawWaypoint] = []
    for w in wps:
        if out and _within(out[-1].pos, w.pos, _MERGE):
            a = out[-1]
            keep = a if rank[a.kind] >= rank[w.kind] else w
            out[-1] = replace(
                keep,
                stop=a.stop or w.stop,
                hold=a.hold + w.hold,
                zone=keep.zone or a.zone or w.zone,
                entry_of=a.entry_of or w.entry_of,
                exit_of=a.exit_of or w.exit_of,
            )
        else:
            out.append(w)
    return out


def _intervals(p0: FloatArray, p1: FloatArray, poly: Polygon, lo: float, hi: float,
               use_z: bool) -> list[tuple[float, float]]:
    """Parameter intervals of segment p0->p1 inside the prism (or its 2D footprint)."""
    return _segment_spans(np.asarray(p0, dtype=float)[None], np.asarray(p1, dtype=float)[None],
                          poly, lo, hi, use_z)[0]


def _segment_spans(p0: FloatArray, p1: FloatArray, poly: Polygon, lo: float, hi: float,
                   use_z: bool) -> list[list[tuple[float, float]]]:
    """:func:`_intervals` of every segment ``p0[k] -> p1[k]`` (shapes (M, 3)), in one pass.

    Segments whose box misses the footprint's have no interval; the others meet the
    footprint in one vectorised intersection (the same geometry operations as one
    segment at a time).
    """
    m = p0.shape[0]
    out: list[list[tuple[float, float]]] = [[] for _ in range(m)]
    x0, y0, x1, y1 = poly.bounds
    spans: dict[int, list[tuple[float, float]]] = {}
    lines: list[int] = []
    for k, (a, b) in enumerate(zip(p0.tolist(), p1.tolist(), strict=True)):
        if (max(a[0], b[0]) < x0 or min(a[0], b[0]) > x1
                or max(a[1], b[1]) < y0 or min(a[1], b[1]) > y1):
            continue  # the segment's box misses the footprint's
        if _within(b[:2], a[:2], 1e-12, True):  # no 2D extent: inside or not
            spans[k] = [(0.0, 1.0)] if poly.contains(shapely.Point(a[0], a[1])) else []
        else:
            lines.append(k)
            spans[k] = []
    if lines:
        segs = shapely.linestrings(np.stack([p0[lines, :2], p1[lines, :2]], axis=1))
        seg_len = shapely.length(segs)
        parts, which = shapely.get_parts(shapely.intersection(segs, poly), return_index=True)
        ok = ~shapely.is_empty(parts)
        ok[ok] = shapely.length(parts[ok]) > 1e-9
        parts, which = parts[ok], which[ok]
        if parts.size:
            on, length = segs[which], seg_len[which]
            a = shapely.line_locate_point(on, shapely.get_point(parts, 0)) / length
            b = shapely.line_locate_point(on, shapely.get_point(parts, -1)) / length
            for j, ta, tb in zip(which.tolist(), a.tolist(), b.tolist(), strict=True):
                spans[lines[j]].append((min(ta, tb), max(ta, tb)))
    for k, sp in spans.items():
        if use_z:
            z0 = float(p0[k, 2])
            dz = float(p1[k, 2]) - z0
            if abs(dz) < 1e-12:
                if not (lo < z0 < hi):
                    continue
            else:
                ta, tb = (lo - z0) / dz, (hi - z0) / dz
                za, zb = max(0.0, min(ta, tb)), min(1.0, max(ta, tb))
                sp = [(max(s0, za), min(e0, zb)) for s0, e0 in sp]
        out[k] = sorted((s0, e0) for s0, e0 in sp if e0 - s0 > 1e-9)
    return out


def _cut(
    wps: list[RawWaypoint], k: int, t: float, new: RawWaypoint
) -> tuple[list[RawWaypoint], int]:
    """Insert ``new`` at parameter t of segment k (wps[k] -> wps[k+1]); returns its index."""
    a, b = np.asarray(wps[k].pos), np.asarray(wps[k + 1].pos)
    p = a + t * (b - a)
    for j in (k, k + 1):
        if _within(wps[j].pos, p, 1e-6):
            w = wps[j]
            if w.kind == "corner":
                wps[j] = replace(new, pos=w.pos)
                return wps, j
            if w.kind == "father" and new.kind in ("entry", "exit"):
                if new.kind == "entry":
                    wps[j] = replace(w, entry_of=new.zone)
                else:
                    wps[j] = replace(w, exit_of=new.zone)
                return wps, j
            raise PlanningError(
                f"zone {new.zone}: the {new.kind} point coincides with {w.kind} "
                f"{w.id or ''} on the zone boundary; move it off the boundary"
            )
    wps.insert(k + 1, replace(new, pos=(float(p[0]), float(p[1]), float(p[2]))))
    return wps, k + 1


def _zone_crossings(wps: list[RawWaypoint], first: int, last: int, poly: Polygon, lo: float,
                    hi: float, use_z: bool) -> list[tuple[int, float, float]]:
    """(segment, t_in, t_out) spans inside the prism for segments first..last-1."""
    return _zone_crossings_of(wps, [(first, last)], poly, lo, hi, use_z)[0]


def _zone_crossings_of(wps: list[RawWaypoint], stretches: list[tuple[int, int]], poly: Polygon,
                       lo: float, hi: float, use_z: bool) -> list[list[tuple[int, float, float]]]:
    """:func:`_zone_crossings` of several stretches ``(first, last)`` in one
    :func:`_segment_spans` query (each segment's spans are its own)."""
    p0: list[tuple[float, float, float]] = []
    p1: list[tuple[float, float, float]] = []
    for first, last in stretches:
        for k in range(first, last):
            p0.append(wps[k].pos)
            p1.append(wps[k + 1].pos)
    if not p0:
        return [[] for _ in stretches]
    spans = _segment_spans(np.array(p0, dtype=float), np.array(p1, dtype=float), poly, lo, hi,
                           use_z)
    out = []
    at = 0
    for first, last in stretches:
        n = max(0, last - first)
        out.append([(first + k, s, e) for k, sp in enumerate(spans[at : at + n]) for s, e in sp])
        at += n
    return out


def _mark_son(wps: list[RawWaypoint], zone: str, poly: Polygon, floor: float,
              ceiling: float) -> list[RawWaypoint]:
    idx = [i for i, w in enumerate(wps) if w.kind == "target" and w.zone == zone]
    lo_i, hi_i = idx[0], idx[-1]
    a = max(i for i in range(lo_i) if wps[i].kind != "corner" or i == 0)
    b = min(i for i in range(hi_i + 1, len(wps)) if wps[i].kind != "corner" or i == len(wps) - 1)
    lo = floor if floor > 0 else -np.inf
    before, after = _zone_crossings_of(wps, [(a, lo_i), (hi_i, b)], poly, lo, ceiling, True)
    if not before or not after:
        raise PlanningError(f"zone {zone}: cannot find where the son's path enters or leaves it")
    # exit first (later index), so the entry index stays valid
    k, _, e = after[-1]
    wps, _ = _cut(wps, k, e, RawWaypoint("exit", (0.0, 0.0, 0.0), zone, True, zone, 0.0,
                                         None, zone))
    k, s, _ = before[0]
    wps, i_in = _cut(wps, k, s, RawWaypoint("entry", (0.0, 0.0, 0.0), zone, True, zone, 0.0,
                                            zone, None))
    i_out = next(i for i in range(i_in + 1, len(wps)) if wps[i].exit_of == zone)
    for i in range(i_in + 1, i_out):
        if wps[i].kind == "corner":
            wps[i] = replace(wps[i], zone=zone)
    return wps


def _run_end(spans: list[tuple[int, float, float]], seg: int, forward: bool
             ) -> tuple[int, float] | None:
    """Where the stretch inside the projection that touches segment ``seg``'s start
    (forward) or end (backward) ends: (segment, parameter), following contiguous spans."""
    by_seg = {k: (s0, s1) for k, s0, s1 in spans}
    if forward:
        if seg not in by_seg or by_seg[seg][0] > 1e-9:
            return None
        while by_seg[seg][1] >= 1 - 1e-9 and seg + 1 in by_seg and by_seg[seg + 1][0] <= 1e-9:
            seg += 1
        return seg, by_seg[seg][1]
    if seg not in by_seg or by_seg[seg][1] < 1 - 1e-9:
        return None
    while by_seg[seg][0] <= 1e-9 and seg - 1 in by_seg and by_seg[seg - 1][1] >= 1 - 1e-9:
        seg -= 1
    return seg, by_seg[seg][0]


def _mark_flyover(wps: list[RawWaypoint], zone: str, poly: Polygon) -> list[RawWaypoint]:
    f = next(i for i, w in enumerate(wps) if w.kind == "father" and w.zone == zone)
    a = max(i for i in range(f) if wps[i].kind != "corner" or i == 0)
    b = min(i for i in range(f + 1, len(wps)) if wps[i].kind != "corner" or i == len(wps) - 1)
    # both stretches' crossings at once: what is cut after the father leaves a..f as it is
    spans_before, spans_after = _zone_crossings_of(wps, [(a, f), (f, b)], poly, -np.inf, np.inf,
                                                   False)
    after = _run_end(spans_after, f, True)
    if after is not None and after[1] < 1 - 1e-9:
        wps, _ = _cut(wps, after[0], after[1],
                      RawWaypoint("exit", (0.0, 0.0, 0.0), zone, True, zone, 0.0, None, zone))
    elif after is not None:  # the stretch ends exactly at a waypoint
        k = after[0] + 1
        wps[k] = replace(wps[k], kind="exit", exit_of=zone, zone=zone, stop=True) \
            if wps[k].kind == "corner" else replace(wps[k], exit_of=zone, stop=True)
    else:
        wps[f] = replace(wps[f], exit_of=zone, stop=True)
    before = _run_end(spans_before, f - 1, False)
    if before is not None and before[1] > 1e-9:
        wps, _ = _cut(wps, before[0], before[1],
                      RawWaypoint("entry", (0.0, 0.0, 0.0), zone, True, zone, 0.0, zone, None))
    elif before is not None:
        k = before[0]
        wps[k] = replace(wps[k], kind="entry", entry_of=zone, zone=zone, stop=True) \
            if wps[k].kind == "corner" else replace(wps[k], entry_of=zone, stop=True)
    else:
        wps[f] = replace(wps[f], entry_of=zone, stop=True)
    return wps


DepotLegs = tuple[dict[int, FloatArray], list[list[FloatArray] | None]]
"""A route's depot legs: the edge polylines of its first and last edge (by edge number),
and their corners as flown from the slot (None where that is not clear)."""


def _depot_request(
    routes: Routes, h: int, slot_xy: Sequence[float], depot: FloatArray
) -> tuple[dict[int, FloatArray], list[list[FloatArray]], list[FloatArray]] | None:
    """The depot legs' polylines of UAV ``h``, their corners and the points after them
    (ordered from the depot); None for a route that never leaves its slot."""
    route = routes.routes[h]
    if len(route) <= 2 and all(p == 0 for p in route):
        return None
    n_edges = len(route) - 1
    ends = [0] if n_edges == 1 else [0, n_edges - 1]
    paths = {e: routes.table.path(route[e], route[e + 1]) for e in ends}
    inners = [[np.asarray(c) for c in paths[0][1:-1]]]
    nxts = [np.asarray(paths[0][-1])]
    if n_edges > 1:
        inners.append([np.asarray(c) for c in paths[n_edges - 1][1:-1]][::-1])
        nxts.append(np.asarray(paths[n_edges - 1][0]))
    return paths, inners, nxts


def fleet_depot_legs(
    routes: Routes, slots: Sequence[Sequence[float]], depot: ArrayLike, field: ObstacleField
) -> list[DepotLegs | None]:
    """Every UAV's :data:`DepotLegs` (``slots[h]`` its slot), checked in one segment query."""
    d = np.asarray(depot, dtype=float)
    sons = {z: u + 1 for z, u in routes.sons.items()}
    requests = [_depot_request(routes, h, slots[h], d) for h in range(routes.m)]
    shifted = _shift_from_depot(
        [
            (req[1], d, _air(slots[h], d), req[2], h + 1)
            for h, req in enumerate(requests)
            if req is not None
        ],
        field,
        sons,
    )
    out: list[DepotLegs | None] = []
    k = 0
    for req in requests:
        if req is None:
            out.append(None)
            continue
        out.append((req[0], shifted[k]))
        k += 1
    return out


def _air(slot_xy: Sequence[float], depot: FloatArray) -> tuple[float, float, float]:
    return (float(slot_xy[0]), float(slot_xy[1]), float(depot[2]))


def expand_route(
    routes: Routes,
    h: int,
    slot_xy: Sequence[float],
    depot: ArrayLike,
    field: ObstacleField,
    zones: Mapping[str, tuple[Polygon, float, float]],
    service: Mapping[int, float],
    modes: Mapping[int, str],
    depot_legs: DepotLegs | None = None,
) -> list[RawWaypoint]:
    """UAV ``h``'s waypoint sequence (untimed), see the module docstring.

    ``depot_legs`` are its :func:`fleet_depot_legs` if the caller has them.
    """
    route = routes.routes[h]
    d = np.asarray(depot, dtype=float)
    ground = (float(slot_xy[0]), float(slot_xy[1]), 0.0)
    air = _air(slot_xy, d)
    if len(route) <= 2 and all(p == 0 for p in route):
        return [RawWaypoint("slot", ground, None, True)]
    sons = {z: u + 1 for z, u in routes.sons.items()}
    uav = h + 1
    wps: list[RawWaypoint] = [RawWaypoint("slot", ground, None, True),
                              RawWaypoint("slot", air, None, True)]
    n_edges = len(route) - 1
    # The depot legs (first and last edge) as flown from the slot, checked in one query.
    if depot_legs is None:
        req = _depot_request(routes, h, slot_xy, d)
        assert req is not None
        paths, inners, nxts = req
        shifted = _shift_from_depot([(inners, d, air, nxts, uav)], field, sons)[0]
    else:
        paths, shifted = depot_legs
    for e in range(n_edges):
        a, b = route[e], route[e + 1]
        poly = paths[e] if e in paths else routes.table.path(a, b)
        inner = [np.asarray(c) for c in poly[1:-1]]
        if e == 0:
            inner = _slot_path(routes, air, b, _climb(inner, d, air), field, uav, sons) \
                if shifted[0] is None else shifted[0]
        elif e == n_edges - 1:
            rev = inner[::-1]
            back = shifted[1]
            inner = (_slot_path(routes, air, a, _climb(rev, d, air), field, uav, sons)[::-1]
                     if back is None else back[::-1])
        for c in inner:
            wps.append(RawWaypoint("corner", (float(c[0]), float(c[1]), float(c[2]))))
        if e < n_edges - 1:
            wps.append(_point_waypoint(routes, b, service, modes))
    wps += [RawWaypoint("slot", air, None, True), RawWaypoint("slot", ground, None, True)]
    wps = _merge(wps)
    for z, son in routes.sons.items():
        if son == h:
            poly2, floor, ceiling = zones[z]
            wps = _mark_son(wps, z, poly2, floor, ceiling)
    for z, slots in routes.fathers.items():
        for g, slot in slots:
            if g == h and slot.mode == "flyover":
                wps = _mark_flyover(wps, z, zones[z][0])
    return _vertical_ends(_merge(wps))


def _vertical_ends(wps: list[RawWaypoint]) -> list[RawWaypoint]:
    """Stop at the top of the vertical take-off climb and of the landing descent.

    Where the slot's climb goes straight on to a corner above it (a depot leg that
    climbs before it leaves), that corner becomes the climbed slot: take-off and
    landing stay vertical and the UAV turns on the spot, not in a swing over the
    slots of its neighbours.
    """
    for top, ground in ((1, 0), (len(wps) - 2, len(wps) - 1)):
        if not 0 < top < len(wps) - 1:
            continue
        w, g = wps[top], wps[ground]
        above = np.hypot(w.pos[0] - g.pos[0], w.pos[1] - g.pos[1]) < _MERGE and w.pos[2] > g.pos[2]
        if above and w.kind in ("corner", "slot", "depot"):
            wps[top] = replace(w, kind="slot", stop=True, id=None)
    return wps


def _shift_from_depot(
    requests: Sequence[
        tuple[list[list[FloatArray]], FloatArray, tuple[float, float, float], list[FloatArray],
              int]
    ],
    field: ObstacleField,
    sons: Mapping[str, int],
) -> list[list[list[FloatArray] | None]]:
    """Corners of depot legs (each ordered from the depot) as flown from the slot.

    Per request ``(inners, depot, air, nxts, uav)``: ``inners[k]`` are the corners of leg
    ``k``, ``nxts[k]`` the point after them, ``air`` the slot at the depot's altitude. A
    climb above the depot moves above the slot; None for a leg whose shifted segments are
    not clear for its UAV (the caller then plans the leg from the slot itself). One segment
    query for all the legs of all the requests.
    """
    outs, p0s, p1s, counts, owner = [], [], [], [], []
    for inners, depot, air, nxts, uav in requests:
        a = np.asarray(air, dtype=float)
        for inner, nxt in zip(inners, nxts, strict=True):
            out = [c.copy() for c in inner]
            if out and _within(out[0][:2], depot[:2], 1e-9):
                out[0] = np.array([a[0], a[1], out[0][2]])
            chain = [a, *out, np.asarray(nxt, dtype=float)][:3]
            outs.append(out)
            p0s += chain[:-1]
            p1s += chain[1:]
            counts.append(len(chain) - 1)
            owner += [uav] * (len(chain) - 1)
    clear = np.ones(len(p0s), dtype=bool)
    if p0s:  # field.segments_clear of each UAV's segments, from one query
        si, ki = field.segment_hits(np.array(p0s), np.array(p1s))
        by = np.array(owner)[si]
        for uav in dict.fromkeys(owner):
            hit = (by == uav) & field.active(uav, sons)[ki]
            clear[si[hit]] = False
    result: list[list[list[FloatArray] | None]] = []
    start = leg = 0
    for inners, *_ in requests:
        legs: list[list[FloatArray] | None] = []
        for _ in inners:
            n = counts[leg]
            legs.append(outs[leg] if bool(clear[start : start + n].all()) else None)
            start += n
            leg += 1
        result.append(legs)
    return result


def _climb(inner: list[FloatArray], depot: FloatArray, air: tuple[float, float, float]) -> float:
    """Altitude of the vertical leg leaving the depot on this path (the slot's own otherwise)."""
    if inner and _within(inner[0][:2], depot[:2], 1e-9):
        return float(inner[0][2])
    return float(air[2])


def _slot_path(routes: Routes, air: tuple[float, float, float], p: int, climb: float,
               field: ObstacleField, uav: int, sons: Mapping[str, int]) -> list[FloatArray]:
    """Corners of a path from a slot to route point ``p``, planned on demand: a vertical
    climb at the slot to the altitude the depot leg climbed to (if that is clear), then the
    shortest obstacle-free path on the edge table, to which the climbed slot is added.
    Ordered from the slot."""
    table = routes.table
    top = (air[0], air[1], max(float(air[2]), climb))
    corners: list[FloatArray] = []
    start = top
    if top[2] > air[2] + 1e-9:
        if bool(field.segments_clear(np.array([air]), np.array([top]), uav, sons)[0]):
            corners.append(np.asarray(top, dtype=float))
        else:
            start = air
    k = int(  # nobody else's path passes over a slot
        table.add_points(np.asarray([start], dtype=float), partners=sorted({0, p}), via=[False])[0]
    )
    routes.info.append(PointInfo("slot"))
    if not np.isfinite(table.lengths[k, p]):
        raise PlanningError(f"launch slot at {tuple(round(c, 1) for c in air)} m: no path to "
                            f"{routes.info[p].label or 'its first waypoint'}")
    return corners + [np.asarray(c) for c in table.path(k, p)[1:-1]]
