"""Improvement phase after insertion (not in the paper): local search on the routes.

Moves, all evaluated with numpy over every candidate at once from the edge-cost
matrix:

- **relocate** a unit (a target, a chain of two or three targets, a father point,
  or a son's whole block of zone targets, either way round) to any open position
  of any route (or-opt);
- **swap** two units of different routes;
- **2-opt** inside a route (reverse a stretch);
- **2-opt\\*** between two routes (exchange their tails).

A move is taken only if it lowers the longest route, or the total length at
an equal longest route, and the result still keeps the rules: a son's block
stays whole and with one UAV, no UAV is son and father of one zone, the zone
visits stay synchronisable (acyclic order), and the moved routes cross the
others no more often than before. Best-improvement first; candidates are tried
in order of their objective until one passes the checks.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .routes import (
    FatherSlot,
    Routes,
    SegmentSet,
    _interleave,
    _interleave_many,
    crossing_pairs_of,
)

__all__ = ["ImproveParams", "improve_routes", "untangle_routes"]

FloatArray = NDArray[np.float64]
_EPS = 1e-6


@dataclass(frozen=True)
class ImproveParams:
    """Limits of the local search: rounds, feasibility checks per round, how many times a
    fruitless round may look further, and an optional wall-clock limit (seconds)."""

    max_iterations: int = 400
    tries_per_iteration: int = 40
    wider_rounds: int = 2
    time_limit: float | None = None
    """Seconds; None (the default) keeps the result independent of the machine's speed."""

    def __post_init__(self) -> None:
        if self.max_iterations < 0 or self.tries_per_iteration < 1:
            raise ValueError("ImproveParams: max_iterations >= 0 and tries_per_iteration >= 1")
        if self.time_limit is not None and self.time_limit < 0:
            raise ValueError("ImproveParams: time_limit must be >= 0 seconds")


@dataclass(frozen=True)
class _Unit:
    uav: int
    start: int
    end: int
    zone: str | None  # a son block of this zone (targets), or a father point's zone
    father: bool


def _route_units(routes: Routes, h: int, r: list[int]) -> tuple[list[_Unit], list[_Unit]]:
    """The movable units of UAV ``h``'s route ``r``: single points and son blocks, then
    chains of two and three consecutive free targets (or-opt)."""
    out = []
    i = 1
    while i < len(r) - 1:
        inf = routes.info[r[i]]
        if inf.kind == "target" and inf.zone is not None:
            j = i
            while j + 1 < len(r) - 1 and routes.block_zone(r[j + 1]) == inf.zone:
                j += 1
            out.append(_Unit(h, i, j, inf.zone, False))
            i = j + 1
            continue
        out.append(_Unit(h, i, i, inf.zone if inf.kind == "father" else None,
                         inf.kind == "father"))
        i += 1
    chains = []
    for k in range(len(out)):
        for length in (2, 3):
            last = k + length - 1
            if last >= len(out):
                break
            part = out[k : last + 1]
            if all(u.zone is None and u.start == u.end for u in part) \
                    and all(b.start == a.end + 1 for a, b in itertools.pairwise(part)):
                chains.append(_Unit(h, out[k].start, out[last].end, None, False))
    return out, chains


Roles = tuple[dict[str, int], dict[str, list[tuple[int, int]]]]


def _allowed(routes: Routes, u: _Unit, roles: Roles) -> NDArray[np.bool_]:
    """Which UAVs may own unit ``u`` (role rules)."""
    ok = np.ones(routes.m, dtype=bool)
    if u.zone is None:
        return ok
    sons, fathers = roles
    if u.father:
        if u.zone in sons:
            ok[sons[u.zone]] = False
        for h, _ in fathers.get(u.zone, []):
            if h != u.uav:
                ok[h] = False
    else:
        for h, _ in fathers.get(u.zone, []):
            ok[h] = False
    return ok


class _Maker(Protocol):
    """A candidate move: the new routes of the UAVs it changes."""

    def build(self, r: Routes) -> dict[int, list[int]] | None: ...


class _Search:
    def __init__(self, routes: Routes, params: ImproveParams) -> None:
        self.r = routes
        self.p = params
        self.d = routes.table.lengths
        self._pairs: NDArray[np.intp] | None = None
        self._unit_cache: dict[tuple[int, tuple[int, ...]], tuple[list[_Unit], list[_Unit]]] = {}
        self._prefix: list[FloatArray] = []
        # per-route pieces of the candidate arrays, kept while the route is unchanged
        self._prefix_cache: dict[tuple[int, ...], FloatArray] = {}
        self._zones_cache: dict[tuple[int, ...], frozenset[str]] = {}
        self._moves_cache: tuple[tuple[tuple[int, ...], ...], list[Any]] | None = None
        self._opt_cache: dict[tuple[int, tuple[int, ...]], tuple[NDArray[Any], ...] | None] = {}
        self._star_cache: dict[tuple[int, tuple[int, ...]], tuple[NDArray[Any], ...] | None] = {}
        # feasibility verdicts by (routes, move): see :meth:`feasible`
        self._verdicts: dict[tuple[Any, ...], bool] = {}

    # -------------------------------------------------------------- objective
    def _key(self, lengths: FloatArray) -> tuple[float, float]:
        return float(lengths.max()), float(lengths.sum())

    def _better(self, new_max: FloatArray, new_sum: FloatArray, cur: tuple[float, float]
                ) -> NDArray[np.bool_]:
        return (new_max < cur[0] - _EPS) | ((np.abs(new_max - cur[0]) <= _EPS)
                                            & (new_sum < cur[1] - _EPS))

    def _max_except(self, a: NDArray[np.intp], b: NDArray[np.intp]) -> FloatArray:
        """Per pair, the longest route length (m) among the UAVs other than ``a`` and ``b``
        (0 if there is none), read from an (m, m) table of every UAV pair."""
        L = self.r.lengths
        m = L.shape[0]
        table = np.zeros((m, m))
        done = np.zeros((m, m), dtype=bool)
        ids = np.arange(m)
        for k in np.argsort(-L, kind="stable")[:3].tolist():
            take = ~done & (ids[:, None] != k) & (ids[None, :] != k)
            table[take] = L[k]
            done |= take
        return np.asarray(table[a, b])

    # -------------------------------------------------------------- candidates
    def candidates(self, improving: bool = True, limit: int | None = None
                   ) -> Iterator[tuple[float, float, _Maker]]:
        """Moves as (new longest, new total, maker), best first within each move type and the
        types taken in turn, at most ``limit`` of them; only improving ones unless told.

        Everything is computed from the routes as they are at the first ``next``; the makers
        are created as the moves are drawn."""
        L = self.r.lengths
        cap = limit if limit is not None else self.p.tries_per_iteration * 4
        out = self._moves()
        cur = self._key(L)
        # best first within each move type, the types taken in turn, so that one type
        # whose best moves all break a rule does not hide the others
        per_type = []
        for g, (new_max, new_sum, _) in enumerate(out):
            if new_max.size == 0:
                continue
            good = (np.flatnonzero(self._better(new_max, new_sum, cur)) if improving
                    else np.arange(new_max.size))
            mx, sm = new_max[good], new_sum[good]
            order = np.lexsort((sm, mx))[:cap]
            per_type.append(list(zip(mx[order].tolist(), sm[order].tolist(),
                                     itertools.repeat(g), good[order].tolist())))
        merged = []
        longest = max((len(lst) for lst in per_type), default=0)
        for rank in range(min(cap, longest)):
            for lst in per_type:
                if rank < len(lst):
                    merged.append(lst[rank])
            if len(merged) >= cap:
                break
        for m_, s_, g, k in merged[:cap]:
            yield m_, s_, out[g][2](k)

    def _moves(self) -> list[Any]:
        """(new longest, new total, make(k) -> maker) per move type for the current routes;
        kept until a route changes (a fruitless round's wider look reuses them)."""
        r = self.r
        key = tuple(tuple(rt) for rt in r.routes)
        if self._moves_cache is not None and self._moves_cache[0] == key:
            return self._moves_cache[1]
        self._prefix = [self._route_prefix(rt) for rt in r.routes]
        out: list[Any] = []
        units = self._units()
        gaps = [(h, k) for h, route in enumerate(r.routes) for k in r.open_gaps(route)]
        if units:
            arrays = self._unit_arrays(units)
            allowed = self._allowed_matrix(units)
            chain = np.array([u.start != u.end and u.zone is None for u in units])
            if gaps:
                for sel in (np.flatnonzero(~chain), np.flatnonzero(chain)):
                    if sel.size:
                        out.append(self._relocate([units[k] for k in sel.tolist()],
                                                  [x[sel] for x in arrays], allowed[sel], gaps))
            out.append(self._swap(units, arrays, allowed))
        out.append(self._two_opt())
        out.append(self._two_opt_star())
        self._moves_cache = (key, out)
        return out

    def _route_prefix(self, route: list[int]) -> FloatArray:
        """Cumulative edge length (m) at each point of a route, 0 at its first point."""
        key = tuple(route)
        hit = self._prefix_cache.get(key)
        if hit is None:
            ra = np.asarray(route)
            hit = self._prefix_cache[key] = np.concatenate([[0.0],
                                                            np.cumsum(self.d[ra[:-1], ra[1:]])])
        return hit

    def _units(self) -> list[_Unit]:
        """:func:`_units` of the current routes, each route's part kept while it is unchanged."""
        r = self.r
        parts = []
        for h, route in enumerate(r.routes):
            key = (h, tuple(route))
            hit = self._unit_cache.get(key)
            if hit is None:
                hit = self._unit_cache[key] = _route_units(r, h, route)
            parts.append(hit)
        return [u for one, _ in parts for u in one] + [u for _, ch in parts for u in ch]

    def _unit_arrays(self, units: list[_Unit]) -> tuple[NDArray[np.intp], ...]:
        """Per unit: UAV, first and last point, the points before and after, and its own
        length (from per-route prefix sums), all as arrays."""
        r = self.r
        pref = self._prefix
        rts = r.routes
        uh = np.array([u.uav for u in units], dtype=np.intp)
        f = np.array([rts[u.uav][u.start] for u in units], dtype=np.intp)
        last = np.array([rts[u.uav][u.end] for u in units], dtype=np.intp)
        prv = np.array([rts[u.uav][u.start - 1] for u in units], dtype=np.intp)
        nxt = np.array([rts[u.uav][u.end + 1] for u in units], dtype=np.intp)
        inner = np.array([pref[u.uav][u.end] - pref[u.uav][u.start] for u in units])
        return uh, f, last, prv, nxt, inner

    def _allowed_matrix(self, units: list[_Unit]) -> NDArray[np.bool_]:
        roles = self.r.summary_roles()
        ok = np.ones((len(units), self.r.m), dtype=bool)
        for k, u in enumerate(units):
            if u.zone is not None:
                ok[k] = _allowed(self.r, u, roles)
        return ok

    def _relocate(self, units: list[_Unit], arrays: list[NDArray[Any]],
                  allowed: NDArray[np.bool_], gaps: list[tuple[int, int]]):
        r, d, L = self.r, self.d, self.r.lengths
        uh, f, last, prv, nxt, inner = arrays
        gain = d[prv, f] + d[last, nxt] - d[prv, nxt]
        gh = np.array([g[0] for g in gaps])
        gk = np.array([g[1] for g in gaps])
        b0 = np.array([r.routes[h][k - 1] for h, k in gaps])
        b1 = np.array([r.routes[h][k] for h, k in gaps])
        base = d[b0, b1]
        fwd = d[b0[None, :], f[:, None]] + d[last[:, None], b1[None, :]] - base[None, :]
        rev = d[b0[None, :], last[:, None]] + d[f[:, None], b1[None, :]] - base[None, :]
        flip = rev < fwd - 1e-12
        cost = np.where(flip, rev, fwd)
        ok = allowed[:, gh]  # (U, gaps)
        same = uh[:, None] == gh[None, :]
        start = np.array([u.start for u in units])
        end = np.array([u.end for u in units])
        adj = same & (gk[None, :] >= start[:, None]) & (gk[None, :] <= end[:, None] + 1)
        ok &= ~adj
        # a unit's own length (a chain or a son block) leaves its route with it
        keep_a = L[uh][:, None] - gain[:, None]
        la = np.where(same, keep_a + cost, keep_a - inner[:, None])
        lb = np.where(same, la, L[gh][None, :] + cost + inner[:, None])
        ui, gi = np.nonzero(ok)
        new_a, new_b = la[ui, gi], lb[ui, gi]
        rest = self._max_except(uh[ui], gh[gi])
        new_max = np.maximum(rest, np.maximum(new_a, new_b))
        new_sum = L.sum() - L[uh[ui]] - np.where(uh[ui] == gh[gi], 0.0, L[gh[gi]]) + new_a \
            + np.where(uh[ui] == gh[gi], 0.0, new_b)

        def make(k: int) -> _RelocateMaker:
            a, b = int(ui[k]), int(gi[k])
            return _RelocateMaker(units[a], gaps[b], bool(flip[a, b]))

        return new_max, new_sum, make

    def _swap(self, units: list[_Unit], arrays: tuple[NDArray[Any], ...],
              allowed: NDArray[np.bool_]):
        d, L = self.d, self.r.lengths
        uh, f, last, prv, nxt, inner = arrays
        out_edges = d[prv, f] + d[last, nxt]
        # unit b placed where unit a was
        put = d[prv[:, None], f[None, :]] + d[last[None, :], nxt[:, None]]
        da = put - out_edges[:, None] + inner[None, :] - inner[:, None]
        ok = (uh[:, None] < uh[None, :]) & allowed[:, uh].T & allowed[:, uh]
        ai, bi = np.nonzero(ok)
        new_a = L[uh[ai]] + da[ai, bi]
        new_b = L[uh[bi]] + da[bi, ai]
        rest = self._max_except(uh[ai], uh[bi])
        new_max = np.maximum(rest, np.maximum(new_a, new_b))
        new_sum = L.sum() + da[ai, bi] + da[bi, ai]

        def make(k: int) -> _SwapMaker:
            return _SwapMaker(units[int(ai[k])], units[int(bi[k])])

        return new_max, new_sum, make

    def _two_opt(self):
        r, d, L = self.r, self.d, self.r.lengths
        # every (route, i, j) reversing route[i..j] between two open gaps gi < gj - 1, route
        # by route and in (gi, gj) order
        cols: list[list[NDArray[np.intp]]] = [[] for _ in range(7)]
        for h, route in enumerate(r.routes):
            key = (h, tuple(route))
            if key in self._opt_cache:
                part = self._opt_cache[key]
            else:
                part = self._opt_cache[key] = self._two_opt_part(h, route)
            if part is not None:
                for col, x in zip(cols, part, strict=True):
                    col.append(x)
        if not cols[0]:
            return np.zeros(0), np.zeros(0), None
        h_arr, i_arr, j_arr, a, b, c, e = (np.concatenate(col) for col in cols)
        delta = d[a, c] + d[b, e] - d[a, b] - d[c, e]
        new = L[h_arr] + delta
        rest = self._max_except(h_arr, h_arr)

        def make(k: int) -> _TwoOptMaker:
            return _TwoOptMaker(int(h_arr[k]), int(i_arr[k]), int(j_arr[k]))

        return np.maximum(rest, new), L.sum() + delta, make

    def _two_opt_part(self, h: int, route: list[int]) -> tuple[NDArray[np.intp], ...] | None:
        """Route ``h``'s 2-opt columns: UAV, i, j and the points around both cuts."""
        gaps = self.r.open_gaps(route)
        if len(gaps) < 2:
            return None
        g = np.asarray(gaps, dtype=np.intp)
        gi, gj = np.nonzero(g[None, :] > g[:, None] + 1)
        if gi.size == 0:
            return None
        i, j = g[gi], g[gj] - 1
        ra = np.asarray(route, dtype=np.intp)
        return (np.full(i.size, h, dtype=np.intp), i, j, ra[i - 1], ra[i], ra[j], ra[j + 1])

    def _star_part(self, h: int, rt: list[int]) -> tuple[NDArray[Any], ...] | None:
        """Route ``h``'s 2-opt* columns, one row per open gap (see :meth:`_two_opt_star`)."""
        gaps = self.r.open_gaps(rt)
        if not gaps:
            return None
        g = np.asarray(gaps, dtype=np.intp)
        pref, ra = self._prefix[h], np.asarray(rt, dtype=np.intp)
        return (np.full(g.size, h, dtype=np.intp), g, pref[g - 1], pref[g], ra[g - 1], ra[g],
                np.full(g.size, len(rt) - 1, dtype=np.intp))

    def _two_opt_star(self):
        r, d, L = self.r, self.d, self.r.lengths
        # per open gap of every route, in route then gap order: its UAV, position, the
        # prefix lengths before and after it, the points around it, the route's last index
        cols: list[list[NDArray[Any]]] = [[] for _ in range(7)]
        for h, rt in enumerate(r.routes):
            key = (h, tuple(rt))
            if key in self._star_cache:
                part = self._star_cache[key]
            else:
                part = self._star_cache[key] = self._star_part(h, rt)
            if part is not None:
                for col, x in zip(cols, part, strict=True):
                    col.append(x)
        if not cols[0]:
            return np.zeros(0), np.zeros(0), None
        ow, gp, pb, pa, nb, na, ln = (np.concatenate(col) for col in cols)
        x, y = np.nonzero(ow[:, None] < ow[None, :])
        a, b = ow[x], ow[y]
        new_a = pb[x] + d[nb[x], na[y]] + (L[b] - pa[y])
        new_b = pb[y] + d[nb[y], na[x]] + (L[a] - pa[x])
        trivial = ((gp[x] == 1) & (gp[y] == 1)) | ((gp[x] == ln[x]) & (gp[y] == ln[y]))
        keep = ~trivial
        x, y, a, b, new_a, new_b = x[keep], y[keep], a[keep], b[keep], new_a[keep], new_b[keep]
        rest = self._max_except(a, b)
        new_max = np.maximum(rest, np.maximum(new_a, new_b))
        new_sum = L.sum() - L[a] - L[b] + new_a + new_b

        def make(k: int) -> _StarMaker:
            return _StarMaker(int(a[k]), int(b[k]), int(gp[x[k]]), int(gp[y[k]]))

        return new_max, new_sum, make

    # -------------------------------------------------------------- checks
    def feasible(self, new: dict[int, list[int]]) -> bool:
        """Whether a move keeps every son/father rule and adds no crossing. The verdict
        depends only on the current routes and the move, so it is kept for this search: a
        wider round draws again the moves a fruitless round refused."""
        r = self.r
        key = (len(r.table), tuple(tuple(rt) for rt in r.routes),
               tuple((h, tuple(rt)) for h, rt in new.items()))
        hit = self._verdicts.get(key)
        if hit is None:
            hit = self._verdicts[key] = self._rules_ok(new) and self._crossings_ok(new)
        return hit

    def _rules_ok(self, new: dict[int, list[int]]) -> bool:
        r = self.r
        for h, route in new.items():
            if not r.roles_ok(h, route):
                return False
        # every zone's targets in one route only
        seen: set[str] = set()
        for h in range(r.m):
            zones = self._target_zones(new.get(h, r.routes[h]))
            if not seen.isdisjoint(zones):
                return False
            seen |= zones
        return r.order_acyclic(tuple(r.zone_event_tuple(new.get(h, r.routes[h]))
                                     for h in range(r.m)))

    def _target_zones(self, route: list[int]) -> frozenset[str]:
        """The zones whose targets ``route`` visits (kept per route)."""
        key = tuple(route)
        hit = self._zones_cache.get(key)
        if hit is None:
            info = self.r.info
            hit = self._zones_cache[key] = frozenset(
                z for z in (info[p].zone for p in route if info[p].kind == "target")
                if z is not None
            )
        return hit

    def _pair_counts(self) -> NDArray[np.intp]:
        """(m, m) crossings between every two current routes (cached until a move)."""
        if self._pairs is None:
            every, owner = self.r.segment_set()
            ki, mi = crossing_pairs_of(every, every, self.r.vertical)
            c = np.zeros((self.r.m, self.r.m), dtype=np.intp)
            keep = owner[ki] < owner[mi]
            np.add.at(c, (owner[ki][keep], owner[mi][keep]), 1)
            self._pairs = c + c.T
        return self._pairs

    def _new_edges_clear(self, new: dict[int, list[int]]) -> bool:
        """Whether the legs a move adds cross no other route (their new or old segments)."""
        r = self.r
        keys: list[tuple[int, int]] = []
        key_owner: list[int] = []
        for h, route in new.items():
            old = set(itertools.pairwise(r.routes[h]))
            for leg in itertools.pairwise(route):
                if leg not in old:
                    keys.append(leg)
                    key_owner.append(h)
        sets: list[SegmentSet] = []
        owners: list[int] = []
        for seg, h in zip(r.leg_segment_sets(keys), key_owner, strict=True):
            if len(seg):
                sets.append(seg)
                owners.append(h)
        if not sets:
            return True
        # one test against every other route as it is and every moved route as it would be
        every, owner = r.segment_set()
        moved = np.zeros(r.m, dtype=bool)
        moved[list(new)] = True
        keep = ~moved[owner]
        if len(new) == 1:  # every segment tested belongs to another route
            ki, _ = crossing_pairs_of(SegmentSet.concat(sets), SegmentSet(every.rows[keep]),
                                      r.vertical)
            return ki.size == 0
        own = np.repeat(np.asarray(owners, dtype=np.intp), [len(x) for x in sets])
        parts, part_owner = [SegmentSet(every.rows[keep])], [owner[keep]]
        for h, route in new.items():
            seg = r.segments_of(route)
            parts.append(seg)
            part_owner.append(np.full(len(seg), h, dtype=np.intp))
        ki, mi = crossing_pairs_of(SegmentSet.concat(sets), SegmentSet.concat(parts),
                                   r.vertical)
        return not bool(np.any(own[ki] != np.concatenate(part_owner)[mi]))

    def _crossings_ok(self, new: dict[int, list[int]], strict: bool = False) -> bool:
        r = self.r
        hs = list(new)
        pairs = self._pair_counts().tolist()
        inside = np.zeros(r.m, dtype=bool)
        inside[hs] = True
        outside = [g for g in range(r.m) if g not in new]
        moved = sorted(hs)
        # crossings of the moved routes with the others and among themselves
        before = sum(pairs[h][g] for h in moved for g in outside)
        before += sum(pairs[h][g] for i, h in enumerate(moved) for g in moved[i + 1 :])
        quick = before == 0 and not strict
        if quick and not self._new_edges_clear(new):
            return False  # quick refusal: a new leg crosses another route
        if quick:
            # the moved routes crossed nothing and no new leg crosses anything: every
            # segment of the moved routes is an old one or a new leg, so none crosses now
            after = 0
        else:
            sets = [r.segments_of(new[h]) for h in hs]
            own = np.repeat(np.arange(len(hs)), [len(x) for x in sets])
            mine = SegmentSet.concat(sets)
            every, owner = r.segment_set()
            others = SegmentSet(every.rows[~inside[owner]])
            after = int(crossing_pairs_of(mine, others, r.vertical)[0].size)
            ki, mi = crossing_pairs_of(mine, mine, r.vertical)
            after += int(np.count_nonzero(own[ki] < own[mi]))

        out_b, in_b, live = r._route_bearings()
        fixed = [(float(out_b[g]), float(in_b[g])) for g in outside if live[g]]

        def interleave(rts: dict[int, list[int]]) -> int:
            n = 0
            angles = [r.depot_angles(rts[h]) for h in hs]
            for k, mine in enumerate(angles):
                if mine is None:
                    continue
                n += sum(1 for other in fixed if _interleave(mine, other))
                for other in angles[k + 1 :]:
                    if _interleave(mine, other):
                        n += 1
            return n

        before += interleave({h: r.routes[h] for h in hs})
        after += interleave(new)
        return after < before if strict else after <= before

    def untangle(self) -> int:
        """Remove crossings left by insertion: apply the best-objective move that lowers the
        number of crossings, until none are left or no move helps."""
        moves = 0
        for _ in range(4 * self.r.m + 20):
            if self.r.total_crossings() + self._interleavings() == 0:
                break
            applied = False
            for _nm, _ns, maker in self.candidates(improving=False, limit=400):
                new = maker.build(self.r)
                if new is None or not self._rules_ok(new):
                    continue
                if self._crossings_ok(new, strict=True):
                    for h, route in new.items():
                        self.r.set_route(h, route)
                    self._pairs = None
                    self._refresh_roles()
                    moves += 1
                    applied = True
                    break
            if not applied:
                break
        return moves

    def _interleavings(self) -> int:
        r = self.r
        out_b, in_b, live = r._route_bearings()
        n = 0
        for a in np.flatnonzero(live):
            hit = _interleave_many((float(out_b[a]), float(in_b[a])), out_b, in_b) & live
            n += int(hit[a + 1 :].sum())
        return n

    # -------------------------------------------------------------- loop
    def run(self) -> int:
        """Best-improvement rounds; in each round, after the best feasible move, further
        listed moves on untouched routes are applied while they still improve. A round
        that finds nothing within ``tries_per_iteration`` checks looks four times further
        (at most ``wider_rounds`` times in all) before the search stops."""
        moves = 0
        t_end = None if self.p.time_limit is None else time.perf_counter() + self.p.time_limit
        budget = self.p.tries_per_iteration
        wider = self.p.wider_rounds
        for _ in range(self.p.max_iterations):
            if t_end is not None and time.perf_counter() > t_end:
                break
            applied = self._round(budget)
            moves += applied
            if applied:
                budget = self.p.tries_per_iteration
            elif budget == self.p.tries_per_iteration and wider > 0:
                budget *= 4
                wider -= 1
            else:
                break
        return moves

    def _round(self, budget: int) -> int:
        applied = 0
        tries = 0
        touched: set[int] = set()
        for _nm, _ns, maker in self.candidates(limit=budget * 4):
            new = maker.build(self.r)
            if new is None or touched & set(new):
                continue
            if not self._still_better(new):  # predictions are checked on the real routes
                continue
            tries += 1
            if tries > budget:
                break
            if self.feasible(new):
                for h, route in new.items():
                    self.r.set_route(h, route)
                self._pairs = None
                self._refresh_roles()
                touched |= set(new)
                applied += 1
        return applied

    def _still_better(self, new: dict[int, list[int]]) -> bool:
        """Whether a move, re-evaluated on the current routes, improves the objective."""
        lengths = self.r.lengths.copy()
        for h, route in new.items():
            lengths[h] = self.r.route_length(route)
        cur_max, cur_sum = self._key(self.r.lengths)
        new_max, new_sum = float(lengths.max()), float(lengths.sum())
        return new_max < cur_max - _EPS or (abs(new_max - cur_max) <= _EPS
                                            and new_sum < cur_sum - _EPS)

    def _refresh_roles(self) -> None:
        r = self.r
        sons, fathers = r.summary_roles()
        r.sons = sons
        for z, slots in r.fathers.items():
            owner = {p: h for h, p in fathers.get(z, [])}
            r.fathers[z] = [(owner[s.point], FatherSlot(s.point, s.face, s.mode)) for _, s in slots]


@dataclass(frozen=True)
class _RelocateMaker:
    unit: _Unit
    gap: tuple[int, int]
    flip: bool

    def build(self, r: Routes) -> dict[int, list[int]] | None:
        u, (h, k) = self.unit, self.gap
        src = r.routes[u.uav]
        seg = src[u.start : u.end + 1]
        if self.flip:
            seg = seg[::-1]
        if h == u.uav:
            rest = src[: u.start] + src[u.end + 1 :]
            kk = k if k < u.start else k - len(seg)
            return {h: rest[:kk] + seg + rest[kk:]}
        dst = r.routes[h]
        return {u.uav: src[: u.start] + src[u.end + 1 :], h: dst[:k] + seg + dst[k:]}


@dataclass(frozen=True)
class _SwapMaker:
    a: _Unit
    b: _Unit

    def build(self, r: Routes) -> dict[int, list[int]] | None:
        ra, rb = r.routes[self.a.uav], r.routes[self.b.uav]
        sa, sb = ra[self.a.start : self.a.end + 1], rb[self.b.start : self.b.end + 1]
        return {
            self.a.uav: ra[: self.a.start] + sb + ra[self.a.end + 1 :],
            self.b.uav: rb[: self.b.start] + sa + rb[self.b.end + 1 :],
        }


@dataclass(frozen=True)
class _TwoOptMaker:
    uav: int
    i: int
    j: int

    def build(self, r: Routes) -> dict[int, list[int]] | None:
        rt = r.routes[self.uav]
        return {self.uav: rt[: self.i] + rt[self.i : self.j + 1][::-1] + rt[self.j + 1 :]}


@dataclass(frozen=True)
class _StarMaker:
    a: int
    b: int
    i: int
    j: int

    def build(self, r: Routes) -> dict[int, list[int]] | None:
        ra, rb = r.routes[self.a], r.routes[self.b]
        return {self.a: ra[: self.i] + rb[self.j :], self.b: rb[: self.j] + ra[self.i :]}


def improve_routes(routes: Routes, params: ImproveParams | None = None) -> dict[str, float]:
    """Improve ``routes`` in place.

    First removes crossings the insertion could not avoid (:func:`untangle_routes`),
    then runs the local search. Returns ``untangle_moves``, ``improve_moves`` and
    ``untangled_longest`` (m, the longest route before the local search).
    """
    search = _Search(routes, params or ImproveParams())
    untangle = search.untangle()
    longest = float(routes.lengths.max())
    return {
        "untangle_moves": untangle,
        "improve_moves": search.run(),
        "untangled_longest": longest,
    }


def untangle_routes(routes: Routes) -> int:
    """Only remove crossings (used when the improvement phase is off)."""
    return _Search(routes, ImproveParams()).untangle()
