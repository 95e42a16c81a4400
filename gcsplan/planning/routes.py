"""Routes under construction: per-UAV point sequences over an EdgeTable, with their rules.

A route is a list of point indices into the :class:`~gcsplan.planning.edges.EdgeTable`,
starting and ending at the depot (index 0), as in the paper's Section 4 (launch
slots are added only after assignment). :class:`Routes` keeps the lengths, the
roles (son of a zone, fathers of a zone) and answers the questions every
assignment and improvement move asks:

- where a point may be inserted (never inside a son's block of zone targets,
  which stays contiguous so that the son enters and leaves each zone once);
- whether new legs cross another UAV's path (2D proper crossings where the two
  paths are less than the safety margin apart vertically; touching, overlapping
  along an inflated edge, or meeting at the shared depot are not crossings);
- whether the order in which the routes visit zones can be synchronised (the
  precedence graph of zone visits must stay acyclic).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .edges import EdgeTable

__all__ = [
    "FatherSlot",
    "PointInfo",
    "Routes",
    "SegmentSet",
    "crossing_mask",
    "crossing_pairs",
    "crossing_pairs_of",
    "zone_order_acyclic",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PointInfo:
    """What a mission point is: ``kind`` depot/target/father/candidate, its zone, its label."""

    kind: str
    zone: str | None = None
    label: str | None = None


@dataclass(frozen=True)
class FatherSlot:
    """A father point of a zone: the point index, the face it serves from, hover or flyover."""

    point: int
    face: str
    mode: str


# columns of SegmentSet.rows
_X0, _Y0, _Z0, _DX, _DY, _DZ, _LEN, _MARGIN, _LOX, _LOY, _HIX, _HIY = range(12)


@dataclass(frozen=True)
class SegmentSet:
    """Per-segment quantities of :func:`crossing_pairs`, computed once for a set of segments
    (ENU m) and packed in one (K, 12) array ``rows`` so that a subset is one indexing call:
    start point, plan direction and altitude change, plan length, end margin (fraction of
    the length that is 1 mm), plan bounding box."""

    rows: FloatArray

    @classmethod
    def of(cls, a0: FloatArray, a1: FloatArray) -> SegmentSet:
        """The set of segments ``a0[k] -> a1[k]``."""
        rows = np.empty((a0.shape[0], 12))
        rows[:, _X0:_DX] = a0
        np.subtract(a1, a0, out=rows[:, _DX:_LEN])  # plan direction and altitude change
        rows[:, _LEN] = np.hypot(rows[:, _DX], rows[:, _DY])
        rows[:, _MARGIN] = 1e-3 / np.maximum(rows[:, _LEN], 1e-12)
        np.minimum(a0[:, :2], a1[:, :2], out=rows[:, _LOX:_HIX])
        np.maximum(a0[:, :2], a1[:, :2], out=rows[:, _HIX:])
        return cls(rows)

    @classmethod
    def of_polyline(cls, poly: FloatArray) -> SegmentSet:
        """The consecutive segments of a (K, 3) polyline (none for a single point)."""
        return cls.of(poly[:-1], poly[1:])

    @classmethod
    def concat(cls, sets: Sequence[SegmentSet]) -> SegmentSet:
        """One set holding the segments of ``sets`` in order."""
        if len(sets) == 1:
            return sets[0]
        if not sets:
            return cls(np.zeros((0, 12)))
        return cls(np.concatenate([s.rows for s in sets]))

    @property
    def p0(self) -> FloatArray:
        """(K, 3) segment starts, ENU m."""
        return self.rows[:, _X0:_DX]

    @property
    def lo(self) -> FloatArray:
        """(K, 2) lower corners of the plan bounding boxes, m."""
        return self.rows[:, _LOX:_HIX]

    @property
    def hi(self) -> FloatArray:
        """(K, 2) upper corners of the plan bounding boxes, m."""
        return self.rows[:, _HIX:]

    @property
    def d(self) -> FloatArray:
        """(K, 2) plan directions (end minus start), m."""
        return self.rows[:, _DX:_DZ]

    @property
    def length(self) -> FloatArray:
        """(K,) plan lengths, m."""
        return self.rows[:, _LEN]

    @property
    def margin(self) -> FloatArray:
        """(K,) 1 mm as a fraction of each plan length."""
        return self.rows[:, _MARGIN]

    @property
    def dz(self) -> FloatArray:
        """(K,) altitude change along each segment, m."""
        return self.rows[:, _DZ]

    def __len__(self) -> int:
        return int(self.rows.shape[0])


def crossing_pairs(
    a0: FloatArray, a1: FloatArray, b0: FloatArray, b1: FloatArray, vertical: float
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs (k, m) where segment ``a0[k]->a1[k]`` properly crosses ``b0[m]->b1[m]``.

    Crossing is tested in the horizontal plane, away from the segments' ends
    (1 mm), and only counts where the two segments are less than ``vertical``
    metres apart in altitude at the crossing point. Bounding boxes prefilter.
    """
    if a0.shape[0] == 0 or b0.shape[0] == 0:
        return _EMPTY, _EMPTY
    return crossing_pairs_of(SegmentSet.of(a0, a1), SegmentSet.of(b0, b1), vertical)


_EMPTY = np.zeros(0, dtype=np.intp)
_EMPTY.flags.writeable = False


def crossing_pairs_of(a: SegmentSet, b: SegmentSet, vertical: float
                      ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """:func:`crossing_pairs` of two prepared segment sets."""
    A, B = a.rows, b.rows
    if A.shape[0] == 0 or B.shape[0] == 0:
        return _EMPTY, _EMPTY
    # boxes overlapping in x and y, as one (K, M) mask: the pairs gathered are fewer
    ov = A[:, _LOX, None] <= B[None, :, _HIX]
    ov &= B[None, :, _LOX] <= A[:, _HIX, None]
    ov &= A[:, _LOY, None] <= B[None, :, _HIY]
    ov &= B[None, :, _LOY] <= A[:, _HIY, None]
    ki, mi = np.nonzero(ov)
    if ki.size == 0:
        return _EMPTY, _EMPTY
    P, Q = A[ki].T, B[mi].T  # one row per quantity, one column per pair
    w0, w1 = Q[_X0] - P[_X0], Q[_Y0] - P[_Y0]
    denom = P[_DX] * Q[_DY] - P[_DY] * Q[_DX]
    hit = np.abs(denom) > 1e-9 * P[_LEN] * Q[_LEN] + 1e-12
    safe = np.where(hit, denom, 1.0)
    t = (w0 * Q[_DY] - w1 * Q[_DX]) / safe
    u = (w0 * P[_DY] - w1 * P[_DX]) / safe
    et, eu = P[_MARGIN], Q[_MARGIN]
    hit &= t > et
    hit &= t < 1 - et
    hit &= u > eu
    hit &= u < 1 - eu
    if not hit.any():
        return _EMPTY, _EMPTY
    za = P[_Z0] + t * P[_DZ]
    zb = Q[_Z0] + u * Q[_DZ]
    hit &= np.abs(za - zb) < vertical
    return ki[hit], mi[hit]


def crossing_mask(
    a0: FloatArray, a1: FloatArray, b0: FloatArray, b1: FloatArray, vertical: float
) -> NDArray[np.bool_]:
    """(K, M) boolean matrix of :func:`crossing_pairs`, computed densely (no prefilter):
    the faster choice when most bounding boxes overlap, as for legs leaving one depot."""
    d1 = (a1 - a0)[:, None, :]
    d2 = (b1 - b0)[None, :, :]
    w = b0[None, :, :2] - a0[:, None, :2]
    den = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    l1 = np.hypot(d1[..., 0], d1[..., 1])
    l2 = np.hypot(d2[..., 0], d2[..., 1])
    ok = np.abs(den) > 1e-9 * l1 * l2 + 1e-12
    safe = np.where(ok, den, 1.0)
    t = (w[..., 0] * d2[..., 1] - w[..., 1] * d2[..., 0]) / safe
    u = (w[..., 0] * d1[..., 1] - w[..., 1] * d1[..., 0]) / safe
    et = 1e-3 / np.maximum(l1, 1e-12)
    eu = 1e-3 / np.maximum(l2, 1e-12)
    hit = ok & (t > et) & (t < 1 - et) & (u > eu) & (u < 1 - eu)
    za = a0[:, None, 2] + t * d1[..., 2]
    zb = b0[None, :, 2] + u * d2[..., 2]
    return np.asarray(hit & (np.abs(za - zb) < vertical))


def zone_order_acyclic(sequences: Iterable[Sequence[str]]) -> bool:
    """True if the zone visits of all routes admit one global order (no precedence cycle)."""
    succ: dict[str, set[str]] = {}
    indeg: dict[str, int] = {}
    for seq in sequences:
        for z in seq:
            succ.setdefault(z, set())
            indeg.setdefault(z, 0)
        for a, b in itertools.pairwise(seq):
            if b not in succ[a]:
                succ[a].add(b)
                indeg[b] += 1
    ready = [z for z, d in indeg.items() if d == 0]
    seen = 0
    while ready:
        z = ready.pop()
        seen += 1
        for w in succ[z]:
            indeg[w] -= 1
            if indeg[w] == 0:
                ready.append(w)
    return seen == len(indeg)


_TWO_PI = 2 * math.pi
_RAY_TOL = 1e-9


def _interleave(a: tuple[float, float], b: tuple[float, float] | None) -> bool:
    """Whether exactly one of b's two bearings lies strictly inside the arc a[0] -> a[1]
    (a bearing on either ray of the arc is touching: no interleaving)."""
    if b is None:
        return False
    a0 = a[0]
    span = (a[1] - a0) % _TWO_PI
    if span < _RAY_TOL:
        return False
    t = (b[0] - a0) % _TWO_PI
    if t < _RAY_TOL or abs(t - span) < _RAY_TOL or t > _TWO_PI - _RAY_TOL:
        return False
    first = t < span
    t = (b[1] - a0) % _TWO_PI
    if t < _RAY_TOL or abs(t - span) < _RAY_TOL or t > _TWO_PI - _RAY_TOL:
        return False
    return first != (t < span)


def _interleave_rows(a0: FloatArray, a1: FloatArray, b0: FloatArray, b1: FloatArray
                     ) -> NDArray[np.bool_]:
    """(K, M) matrix of :func:`_interleave_many`: row k for the bearings ``(a0[k], a1[k])``."""
    two_pi = 2 * np.pi
    tol = 1e-9
    span = ((a1 - a0) % two_pi)[:, None]
    t0 = (b0[None, :] - a0[:, None]) % two_pi
    t1 = (b1[None, :] - a0[:, None]) % two_pi

    def on_ray(t: FloatArray) -> NDArray[np.bool_]:
        return np.asarray((t < tol) | (np.abs(t - span) < tol) | (t > two_pi - tol))

    return np.asarray((span >= tol) & ~on_ray(t0) & ~on_ray(t1) & ((t0 < span) != (t1 < span)))


def _interleave_many(a: tuple[float, float], b0: FloatArray, b1: FloatArray) -> NDArray[np.bool_]:
    """:func:`_interleave` of one pair of bearings against many."""
    two_pi = 2 * np.pi
    span = (a[1] - a[0]) % two_pi
    tol = 1e-9
    if span < tol:
        return np.zeros(b0.shape, dtype=bool)
    t0 = (b0 - a[0]) % two_pi
    t1 = (b1 - a[0]) % two_pi

    def on_ray(t: FloatArray) -> NDArray[np.bool_]:
        return np.asarray((t < tol) | (np.abs(t - span) < tol) | (t > two_pi - tol))

    return np.asarray(~on_ray(t0) & ~on_ray(t1) & ((t0 < span) != (t1 < span)))


@dataclass
class Routes:
    """Per-UAV routes over an edge table (UAV ``h`` is index ``h``, id ``h + 1``)."""

    table: EdgeTable
    info: list[PointInfo]
    m: int
    vertical: float
    routes: list[list[int]] = field(default_factory=list)
    sons: dict[str, int] = field(default_factory=dict)
    fathers: dict[str, list[tuple[int, FatherSlot]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.routes:
            self.routes = [[0, 0] for _ in range(self.m)]
        self._poly: dict[int, FloatArray] = {}
        self._segs: tuple[FloatArray, FloatArray, NDArray[np.intp]] | None = None
        self._seg_set: tuple[SegmentSet, NDArray[np.intp]] | None = None
        self._route_sets: dict[int, SegmentSet] = {}
        self._leg_sets: dict[tuple[int, int], SegmentSet] = {}
        self._leg_sets_state = len(self.table)
        self._leg_counts: dict[tuple[int, int], list[int]] = {}
        self._leg_state = -1
        self._bearing: dict[int, float | None] = {}
        self._bear_cache: tuple[FloatArray, FloatArray, NDArray[np.bool_]] | None = None
        self._bear_list: tuple[Any, list[tuple[int, tuple[float, float]]]] | None = None
        self._gaps: dict[tuple[int, ...], tuple[int, ...]] = {}
        self._events: dict[tuple[int, ...], tuple[str, ...]] = {}
        self._orders: dict[tuple[tuple[str, ...], ...], bool] = {}
        self._edge_dist: dict[Any, Any] = {}
        self._table_len = len(self.table)
        self.lengths = np.array([self.route_length(r) for r in self.routes])

    # ------------------------------------------------------------------ basics
    def route_length(self, route: Sequence[int]) -> float:
        """Sum of edge lengths along a point sequence, metres (in order, in plain floats:
        a route has a few dozen legs)."""
        return float(sum(map(self.table.lengths.item, route[:-1], route[1:]), 0.0))

    def copy(self) -> Routes:
        """An independent copy (the edge table is shared)."""
        new = Routes(
            self.table,
            self.info,
            self.m,
            self.vertical,
            routes=[list(r) for r in self.routes],
            sons=dict(self.sons),
            fathers={z: list(v) for z, v in self.fathers.items()},
        )
        if len(self.table) == self._table_len:
            # every cache was filled against the current table: the copy starts with them
            # (per-route ones are dropped by set_route; the rest depend on the table only)
            new._poly = dict(self._poly)
            new._route_sets = dict(self._route_sets)
            new._leg_sets, new._leg_sets_state = self._leg_sets, self._leg_sets_state
            new._segs, new._seg_set = self._segs, self._seg_set
            new._leg_counts, new._leg_state = dict(self._leg_counts), self._leg_state
            new._bear_cache = self._bear_cache
            new._bearing, new._gaps, new._events = self._bearing, self._gaps, self._events
            new._orders = self._orders
        return new

    def set_route(self, h: int, route: list[int]) -> None:
        """Replace UAV ``h``'s route and refresh its length and polyline cache."""
        self.routes[h] = route
        self.lengths[h] = self.route_length(route)
        self._poly.pop(h, None)
        self._route_sets.pop(h, None)
        self._segs = None
        self._seg_set = None
        self._leg_counts = {}
        self._bear_cache = None

    def insert(self, h: int, pos: int, point: int) -> None:
        """Insert ``point`` before position ``pos`` of route ``h``."""
        r = self.routes[h]
        self.set_route(h, [*r[:pos], point, *r[pos:]])

    def assigned_points(self) -> list[int]:
        """Distinct points in any route (the depot included)."""
        return sorted({p for r in self.routes for p in r})

    # ------------------------------------------------------------------ geometry
    def polyline(self, h: int) -> FloatArray:
        """UAV ``h``'s full path as a (K, 3) polyline, ENU m."""
        poly = self._poly.get(h)
        if poly is None:
            poly = self.path_of(self.routes[h])
            self._poly[h] = poly
        return poly

    def path_of(self, route: Sequence[int]) -> FloatArray:
        """The polyline of any point sequence."""
        head = self.table.points[route[0]][None, :]
        if len(route) < 2:
            return head.copy()
        pts, sizes = self.table.paths(list(itertools.pairwise(route)))
        keep = np.ones(pts.shape[0], dtype=bool)
        keep[np.cumsum(sizes) - sizes] = False  # each leg's first point ends the one before
        return np.concatenate([head, pts[keep]])

    def _all_segments(self) -> tuple[FloatArray, FloatArray, NDArray[np.intp]]:
        if self._segs is not None:
            return self._segs
        starts, ends, owner = [], [], []
        for g in range(self.m):
            p = self.polyline(g)
            if p.shape[0] >= 2:
                starts.append(p[:-1])
                ends.append(p[1:])
                owner.append(np.full(p.shape[0] - 1, g, dtype=np.intp))
        if not starts:
            e = np.zeros((0, 3))
            self._segs = (e, e, np.zeros(0, dtype=np.intp))
        else:
            self._segs = (np.vstack(starts), np.vstack(ends), np.concatenate(owner))
        return self._segs

    def route_segments(self, h: int) -> SegmentSet:
        """The segments of UAV ``h``'s polyline, kept until its route changes."""
        s = self._route_sets.get(h)
        if s is None:
            s = self._route_sets[h] = self.segments_of(self.routes[h])
        return s

    def leg_segments(self, a: int, b: int) -> SegmentSet:
        """The segments of the path from point ``a`` to point ``b`` (in that direction),
        kept until points are added to the table."""
        if self._leg_sets_state != len(self.table):
            self._leg_sets.clear()
            self._leg_sets_state = len(self.table)
        key = (a, b)
        s = self._leg_sets.get(key)
        if s is None:
            s = self._leg_sets[key] = SegmentSet.of_polyline(self.table.path(a, b))
        return s

    def leg_segment_sets(self, keys: Sequence[tuple[int, int]]) -> list[SegmentSet]:
        """:meth:`leg_segments` of many legs, those not yet known prepared in one batch."""
        if self._leg_sets_state != len(self.table):
            self._leg_sets.clear()
            self._leg_sets_state = len(self.table)
        known = self._leg_sets
        fresh = [key for key in dict.fromkeys(keys) if key not in known]
        if len(fresh) > 1:
            pts, sizes = self.table.paths(fresh)
            ends = np.cumsum(sizes)
            start = np.ones(pts.shape[0], dtype=bool)
            start[ends - 1] = False  # a polyline's last point starts no segment
            rows = SegmentSet.of(pts[start], pts[1:][start[:-1]]).rows
            lo = 0
            for key, size in zip(fresh, sizes, strict=True):
                known[key] = SegmentSet(rows[lo : lo + size - 1])
                lo += size - 1
        elif fresh:
            a, b = fresh[0]
            known[fresh[0]] = SegmentSet.of_polyline(self.table.path(a, b))
        return [known[key] for key in keys]

    def segments_of(self, route: Sequence[int]) -> SegmentSet:
        """The segments of :meth:`path_of` ``(route)``, assembled from the legs' kept sets."""
        keys = list(itertools.pairwise(route))
        sets = self.leg_segment_sets(keys)
        if any(len(s) == 0 and a != b for s, (a, b) in zip(sets, keys, strict=True)):
            # a path shrunk to one point (two points closer than the duplicate tolerance):
            # the polyline joins its neighbours differently, so build it as path_of does
            return SegmentSet.of_polyline(self.path_of(route))
        return SegmentSet.concat(sets)

    def segment_set(self) -> tuple[SegmentSet, NDArray[np.intp]]:
        """Every route's segments in one set, and the UAV owning each segment."""
        if self._seg_set is None:
            sets = [self.route_segments(g) for g in range(self.m)]
            owner = np.repeat(np.arange(self.m, dtype=np.intp), [len(x) for x in sets])
            self._seg_set = (SegmentSet.concat(sets), owner)
        return self._seg_set

    def others_segments(self, h: int | Iterable[int]) -> tuple[FloatArray, FloatArray]:
        """Segments (starts, ends) of every route except ``h`` (one UAV or several)."""
        skip = np.zeros(self.m, dtype=bool)
        skip[[h] if isinstance(h, int) else list(h)] = True
        a, b, owner = self._all_segments()
        keep = ~skip[owner]
        return a[keep], b[keep]

    def crossings(self, legs: Sequence[tuple[int, int]], h: int) -> int:
        """How many segments of the legs (point pairs) properly cross routes other than ``h``,
        plus interleavings at the depot when a leg starts or ends there."""
        return int(self.crossing_counts([(h, list(legs))])[0])

    def crossing_counts(self, cands: Sequence[tuple[int, Sequence[tuple[int, int]]]]
                        ) -> NDArray[np.intp]:
        """:meth:`crossings` for many candidates ``(uav, legs)`` at once."""
        if not cands:
            return np.zeros(0, dtype=np.intp)
        # every distinct leg is tested once, against every route at once; its counts per UAV
        # are kept until a route changes or points are added to the table
        state = len(self.table)
        if self._leg_state != state:
            self._leg_counts.clear()
            self._leg_state = state
        known = self._leg_counts
        fresh: dict[tuple[int, int], None] = {}
        for _, legs in cands:
            for a, b in legs:
                key = (a, b) if a <= b else (b, a)
                if key not in known:
                    fresh[key] = None
        if fresh:
            keys = list(fresh)
            for key, row in zip(keys, self._leg_crossings(keys), strict=True):
                known[key] = row
        out = [sum(known[(a, b) if a <= b else (b, a)][h] for a, b in legs) for h, legs in cands]
        touch = [c for c, (_, legs) in enumerate(cands)
                 if legs and (legs[0][0] == 0 or legs[-1][1] == 0)]
        if touch:
            rows, mine_o, mine_i = [], [], []
            for c in touch:
                h, legs = cands[c]
                r = self.routes[h]
                out_pt = legs[0][1] if legs[0][0] == 0 else r[1]
                in_pt = legs[-1][0] if legs[-1][1] == 0 else r[-2]
                mine = self.depot_angles([0, out_pt, in_pt, 0])
                if mine is None:
                    continue
                rows.append(c)
                mine_o.append(mine[0])
                mine_i.append(mine[1])
            if rows and len(rows) * self.m <= 64:  # few: plain floats beat array calls
                others = self._route_bearing_list()
                for c, o, i in zip(rows, mine_o, mine_i, strict=True):
                    h = cands[c][0]
                    out[c] += sum(1 for g, other in others if g != h and _interleave((o, i), other))
            elif rows:
                out_b, in_b, live = self._route_bearings()
                hit = _interleave_rows(np.array(mine_o), np.array(mine_i), out_b, in_b) & live
                uav = [cands[c][0] for c in rows]
                hit[np.arange(len(rows)), uav] = False
                for c, n in zip(rows, hit.sum(axis=1).tolist(), strict=True):
                    out[c] += n
        return np.array(out, dtype=np.intp)

    def _route_bearing_list(self) -> list[tuple[int, tuple[float, float]]]:
        """(UAV, (out, in) bearings) of every route that has depot bearings."""
        cache = self._route_bearings()
        hit = self._bear_list
        if hit is not None and hit[0] is cache:
            return hit[1]
        out_b, in_b, live = cache
        rows = [(g, (float(out_b[g]), float(in_b[g]))) for g in np.flatnonzero(live).tolist()]
        self._bear_list = (cache, rows)
        return rows

    def _leg_crossings(self, keys: Sequence[tuple[int, int]]) -> list[list[int]]:
        """Per leg (point pair), per UAV h: how many of the leg's segments properly cross a
        route other than h's."""
        # fresh legs are mostly seen once: one batch of segments, not one set per leg
        pts, sizes = self.table.paths(keys)
        per_leg = [[0] * self.m for _ in sizes]
        ends = np.cumsum(sizes)
        start = np.ones(pts.shape[0], dtype=bool)
        start[ends - 1] = False  # a polyline's last point starts no segment
        mine = SegmentSet.of(pts[start], pts[1:][start[:-1]])
        if self._leg_sets_state == len(self.table):
            # the legs' own segment sets, for route polylines assembled later
            known, lo = self._leg_sets, 0
            for key, size in zip(keys, sizes, strict=True):
                if key not in known:
                    known[key] = SegmentSet(mine.rows[lo : lo + size - 1])
                lo += size - 1
        every, rown = self.segment_set()
        ki, mi = crossing_pairs_of(mine, every, self.vertical)
        if ki.size:
            # which routes each crossing segment crosses; it counts for every UAV but those
            crossed: dict[int, set[int]] = {}
            for k, g in zip(ki.tolist(), rown[mi].tolist(), strict=True):
                crossed.setdefault(k, set()).add(g)
            seg_leg = np.repeat(np.arange(len(sizes)), np.asarray(sizes) - 1).tolist()
            for k, gs in crossed.items():
                row = per_leg[seg_leg[k]]
                for h in range(self.m):
                    if len(gs) > 1 or h not in gs:
                        row[h] += 1
        return per_leg

    def _route_bearings(self) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """Out and in bearings (rad) of every route at the depot, and which routes have them."""
        if self._bear_cache is None:
            o = np.zeros(self.m)
            i = np.zeros(self.m)
            live = np.zeros(self.m, dtype=bool)
            for g in range(self.m):
                ang = self.depot_angles(self.routes[g])
                if ang is not None:
                    o[g], i[g] = ang
                    live[g] = True
            self._bear_cache = (o, i, live)
        return self._bear_cache

    def bearing(self, p: int) -> float | None:
        """Bearing (rad) from the depot of the first leg of the path depot -> ``p``."""
        cache = self._bearing
        if p not in cache:
            dx, dy = (float(c) for c in self.table.points[0, :2])
            cache[p] = None
            for x, y, _ in self.table.path(0, p).tolist():  # a few points: plain floats
                if math.hypot(x - dx, y - dy) > 1e-9:
                    cache[p] = math.atan2(y - dy, x - dx)
                    break
        return cache[p]

    def depot_angles(self, route: Sequence[int]) -> tuple[float, float] | None:
        """Bearings (rad) of a route's first leg out of and last leg into the depot."""
        if len(route) < 3:
            return None
        a, b = self.bearing(route[1]), self.bearing(route[-2])
        if a is None or b is None:
            return None
        return a, b

    def total_crossings(self) -> int:
        """Crossing segment pairs between all routes (each pair of UAVs once)."""
        every, owner = self.segment_set()
        ki, mi = crossing_pairs_of(every, every, self.vertical)
        return int(np.count_nonzero(owner[ki] < owner[mi]))

    # ------------------------------------------------------------------ zone rules
    def block_zone(self, point: int) -> str | None:
        """The zone of a target point (its son block), else None."""
        inf = self.info[point]
        return inf.zone if inf.kind == "target" else None

    def open_gaps(self, route: Sequence[int]) -> list[int]:
        """Positions ``k`` (insert between route[k-1] and route[k]) outside son blocks."""
        key = tuple(route)
        hit = self._gaps.get(key)
        if hit is not None:
            return list(hit)
        out = self._open_gaps(route)
        if len(self._gaps) > 4096:
            self._gaps.clear()
        self._gaps[key] = tuple(out)
        return out

    def _open_gaps(self, route: Sequence[int]) -> list[int]:
        out = []
        for k in range(1, len(route)):
            za, zb = self.block_zone(route[k - 1]), self.block_zone(route[k])
            if za is not None and za == zb:
                continue
            out.append(k)
        return out

    def zone_events(self, route: Sequence[int]) -> list[str]:
        """Zones visited by a route in order (a son block or a father point each)."""
        return list(self.zone_event_tuple(route))

    def zone_event_tuple(self, route: Sequence[int]) -> tuple[str, ...]:
        """:meth:`zone_events` as the tuple kept for this plan (not to be changed)."""
        key = tuple(route)
        hit = self._events.get(key)
        if hit is None:
            if len(self._events) > 4096:
                self._events.clear()
            hit = self._events[key] = tuple(self._zone_events(route))
        return hit

    def _zone_events(self, route: Sequence[int]) -> list[str]:
        out: list[str] = []
        for p in route:
            inf = self.info[p]
            if inf.zone is None or inf.kind not in ("target", "father"):
                continue
            if inf.kind == "target" and out and out[-1] == inf.zone:
                continue
            out.append(inf.zone)
        return out

    def order_acyclic(self, seqs: tuple[tuple[str, ...], ...]) -> bool:
        """:func:`zone_order_acyclic` of zone visit sequences, remembered for this plan's
        routes (many insertion positions give the same visits)."""
        hit = self._orders.get(seqs)
        if hit is None:
            if len(self._orders) > 4096:
                self._orders.clear()
            hit = self._orders[seqs] = zone_order_acyclic(seqs)
        return hit

    def acyclic_with(self, h: int, route: Sequence[int], g: int | None = None,
                     route_g: Sequence[int] | None = None) -> bool:
        """Whether replacing route ``h`` (and optionally ``g``) keeps zone order acyclic."""
        seqs = []
        for k in range(self.m):
            if k == h:
                seqs.append(self.zone_events(route))
            elif g is not None and k == g and route_g is not None:
                seqs.append(self.zone_events(route_g))
            else:
                seqs.append(self.zone_events(self.routes[k]))
        return zone_order_acyclic(seqs)

    def roles_ok(self, h: int, route: Sequence[int]) -> bool:
        """Whether UAV ``h`` may fly ``route``: never son and father of one zone, one block
        per zone, and zone targets only in the son's route."""
        blocks: list[str] = []
        fathers: set[str] = set()
        prev: str | None = None
        for p in route:
            inf = self.info[p]
            if inf.kind == "target" and inf.zone is not None:
                if inf.zone != prev:
                    if inf.zone in blocks:
                        return False
                    blocks.append(inf.zone)
                prev = inf.zone
                continue
            prev = None
            if inf.kind == "father" and inf.zone is not None:
                if inf.zone in fathers:
                    return False
                fathers.add(inf.zone)
        return not (set(blocks) & fathers)

    def summary_roles(self) -> tuple[dict[str, int], dict[str, list[tuple[int, int]]]]:
        """(sons, fathers) read back from the routes: zone -> UAV, zone -> [(UAV, point)]."""
        sons: dict[str, int] = {}
        fathers: dict[str, list[tuple[int, int]]] = {}
        for h, r in enumerate(self.routes):
            for p in r:
                inf = self.info[p]
                if inf.zone is None:
                    continue
                if inf.kind == "target":
                    sons[inf.zone] = h
                elif inf.kind == "father":
                    fathers.setdefault(inf.zone, []).append((h, p))
        return sons, fathers

    def distances_to_edges(self, pts: FloatArray, edges: Sequence[tuple[int, int]]) -> FloatArray:
        """(P, E) Euclidean distance from points to the polylines of edges (point pairs)."""
        if not edges:
            return np.zeros((pts.shape[0], 0))
        return _point_polyline_distances(pts, self.table.polylines(edges))

    def target_edge_distances(self, targets: Sequence[int], edges: Sequence[tuple[int, int]]
                              ) -> FloatArray:
        """(T, E) distances from target points to edge polylines, cached per edge (one
        growing matrix, one column per edge, read back with one indexing call)."""
        cache = self._edge_dist
        key = tuple(targets)
        if cache.get("_key") != key:
            cache.clear()
            cache["_key"] = key
            cache["_targets"] = np.asarray(targets, dtype=np.intp)
            cache["_cols"] = {}
            cache["_mat"] = np.zeros((len(key), 16))
        t = cache["_targets"]
        cols: dict[tuple[int, int], int] = cache["_cols"]
        missing = [e for e in dict.fromkeys(edges) if e not in cols]
        if missing:
            d = self.distances_to_edges(self.table.points[t], missing)
            mat = cache["_mat"]
            n = len(cols)
            if n + len(missing) > mat.shape[1]:
                grown = np.zeros((t.size, 2 * (n + len(missing))))
                grown[:, :n] = mat[:, :n]
                mat = cache["_mat"] = grown
            mat[:, n : n + len(missing)] = d
            for k, e in enumerate(missing):
                cols[e] = n + k
        if not edges:
            return np.zeros((t.size, 0))
        return np.asarray(cache["_mat"][:, [cols[e] for e in edges]])


def _point_polyline_distances(pts: FloatArray, polys: Sequence[FloatArray]) -> FloatArray:
    """(P, E) Euclidean distance (m) from points to polylines; a single-point polyline is one
    zero-length segment. The segment ends are gathered by slicing (few array calls: the
    inputs are small), the arithmetic is the same per segment whatever the batch."""
    starts_l, ends_l, first, n_seg = [], [], [], 0
    for p in polys:
        first.append(n_seg)
        if p.shape[0] > 1:
            starts_l.append(p[:-1])
            ends_l.append(p[1:])
            n_seg += p.shape[0] - 1
        else:
            starts_l.append(p)
            ends_l.append(p)
            n_seg += 1
    a0 = np.concatenate(starts_l) if len(starts_l) > 1 else starts_l[0]
    a1 = np.concatenate(ends_l) if len(ends_l) > 1 else ends_l[0]
    d = a1 - a0
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    rel = pts[:, None, :] - a0[None, :, :]
    t = np.einsum("pij,ij->pi", rel, d) / dd
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    near = a0[None] + t[..., None] * d[None]
    gap = pts[:, None, :] - near
    gap *= gap
    dist = np.sqrt(np.add.reduce(gap, axis=2))  # np.linalg.norm(axis=2) exactly
    if len(polys) == 1:
        return np.asarray(np.minimum.reduce(dist, axis=1, keepdims=True))
    return np.asarray(np.minimum.reduceat(dist, first, axis=1))
