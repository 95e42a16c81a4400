"""Edge costs: the shortest obstacle-free path between every pair of mission points (Section 3).

The paper grows detours around corners; here the paths come from an exact
visibility graph over the inflated obstacle corners (:mod:`.visibility`) searched
with :func:`scipy.sparse.csgraph.dijkstra`, so they are the shortest paths of
the model below, not a heuristic.

Model of a path between points ``i`` and ``j`` (ENU m), the shortest of:

1. the straight 3D segment, if it enters no blocking prism (a prism blocks only
   where the segment is below its raised ceiling);
2. a *gradient* path: a 2D path around every prism whose altitude band meets
   ``[min(z_i, z_j), max(z_i, z_j)]``, climbing linearly with horizontal distance;
   length ``hypot(L, dz)``;
3. a *climb-first* path: a vertical leg at the lower point up to
   ``z* = max(z_i, z_j)``, then a 2D path at ``z*`` around the prisms that reach it;
   length ``L + dz`` (how rooftop targets are reached);
4. a concatenation of such paths through other mission points outside zones
   (metric closure), so lengths obey the triangle inequality there. Points added
   with ``via=False`` (father points: a father hovers there while others pass)
   are never passed through on the way between two other points.

Paths to and from the depot (index 0) climb or descend vertically there (take-off
and landing), so for them only the climb-first path counts when the altitudes differ.

Zone rules (Sections 2, 3): a zone is an obstacle for a pair unless ``i`` or
``j`` lies in it; for a pair inside the same non-convex zone, the outside of the
zone is an obstacle (the son stays inside). Corner points of a path become
pass-through waypoints. New points (fathers, Section 4.2(c)) are added with
:meth:`EdgeTable.add_points`, which reuses the corner graph.

Cost: the corner graph is built once per :class:`ObstacleField` (:meth:`Visibility.of`);
each batch of points adds its candidate edges, whose footprint tests also decide
the straight segments between the points. All graph searches of a batch run in one
Dijkstra call (one source per distinct point on the smaller side of each set of
pairs with the same active blockers); their predecessor rows are stored by number
and polylines are built from them on first request, then kept.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .obstacles import ObstacleField
from .visibility import BLOCK_COMPLEMENT, BLOCK_ZONE, EdgeSet, Visibility

__all__ = ["EdgeTable"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

_DIRECT, _GRADIENT, _CLIMB, _VIA = 0, 1, 2, 3


class EdgeTable:
    """Obstacle-free path lengths (m) and polylines between mission points.

    Parameters
    ----------
    field : ObstacleField
        Inflated obstacles and zones.
    points : (N, 3) array
        Mission points, ENU m (the depot first, then targets, by convention).
    zones : sequence of str or None
        The challenging zone each point lies in (targets of a zone), else None.
    via : sequence of bool, optional
        Per point, whether paths between two other points may pass through it
        (default: every point outside a zone may).

    Attributes
    ----------
    points : (N, 3) array
    lengths : (N, N) array
        Path lengths, metres; ``inf`` where no path exists; symmetric, zero diagonal.
    """

    def __init__(
        self,
        field: ObstacleField,
        points: FloatArray,
        zones: Sequence[str | None],
        via: Sequence[bool] | None = None,
    ) -> None:
        self.field = field
        self.zone_ids: tuple[str, ...] = tuple(
            dict.fromkeys(z for z in field.zone_ids if z is not None)
        )
        self._zone_index = {z: i for i, z in enumerate(self.zone_ids)}
        self.vis = Visibility.of(field, self.zone_ids)
        b = self.vis.blockers
        self._solid_or_zone = b.kind != BLOCK_COMPLEMENT
        self._is_zone = b.kind == BLOCK_ZONE
        self._is_comp = b.kind == BLOCK_COMPLEMENT
        self.points = np.zeros((0, 3))
        self.zone_of = np.zeros(0, dtype=np.intp)
        self.via = np.zeros(0, dtype=bool)
        self.lengths = np.zeros((0, 0))
        self._recipe: dict[tuple[int, int], tuple[int, int, int]] = {}
        self._pred_rows: list[IntArray] = []  # graph-search predecessor rows, by row number
        self._dist_rows: dict[int, FloatArray] = {}  # their distances, for the current graph
        self._point_edges: list[EdgeSet] = []
        self._cache: dict[tuple[int, int], FloatArray] = {}
        self._row_cache: dict[tuple[int, int], list[list[float]]] = {}
        self._searches: tuple[tuple[int, int], dict[bytes, dict[int, int]]] | None = None
        self._xy_cache: FloatArray | None = None
        self._xy_rows: list[list[float]] | None = None
        self._rows_cache: list[list[float]] | None = None
        self._pred_lists: dict[int, list[int]] = {}
        self._inside: BoolArray | None = None
        self._structure: tuple[tuple[int, int], tuple[Any, ...]] | None = None
        self._fresh: tuple[int, IntArray, EdgeSet] | None = None  # during add_points
        self.add_points(points, zones, via=via)

    # ------------------------------------------------------------------ public
    def __len__(self) -> int:
        return int(self.points.shape[0])

    def path(self, i: int, j: int) -> FloatArray:
        """The polyline from point ``i`` to point ``j``, (K, 3) ENU m, endpoints included."""
        if i == j:
            return self.points[i][None, :].copy()
        a, b = (i, j) if i < j else (j, i)
        poly = self._cache.get((a, b))
        if poly is None:
            poly = self._cache[(a, b)] = np.array(self._rows(a, b))
        return poly if i < j else poly[::-1]

    def paths(self, keys: Sequence[tuple[int, int]]) -> tuple[FloatArray, list[int]]:
        """The polylines of many point pairs end to end, (sum K, 3) ENU m, and their
        sizes: ``path(i, j)`` for each ``(i, j)`` of ``keys`` in turn. Polylines not yet
        built are converted to arrays together."""
        parts = self.polylines(keys)
        return np.concatenate(parts), [p.shape[0] for p in parts]

    def polylines(self, keys: Sequence[tuple[int, int]]) -> list[FloatArray]:
        """``path(i, j)`` for each ``(i, j)`` of ``keys``; the polylines not yet built are
        converted to arrays together (one conversion of their floats)."""
        cache = self._cache
        missing: dict[tuple[int, int], None] = {}
        for i, j in keys:
            if i != j:
                low = (i, j) if i < j else (j, i)
                if low not in cache:
                    missing[low] = None
        if len(missing) > 1:
            built = [self._rows(a, b) for a, b in missing]
            n = sum(len(rows) for rows in built)
            flat = np.fromiter(itertools.chain.from_iterable(itertools.chain.from_iterable(built)),
                               dtype=float, count=3 * n).reshape(n, 3)
            lo = 0
            for key, rows in zip(missing, built, strict=True):
                cache[key] = flat[lo : lo + len(rows)]
                lo += len(rows)
        return [self.path(i, j) for i, j in keys]

    def add_points(
        self,
        points: FloatArray,
        zones: Sequence[str | None] | None = None,
        partners: Sequence[int] | None = None,
        via: Sequence[bool] | None = None,
    ) -> IntArray:
        """Append mission points and compute their paths; returns their indices.

        Paths go to every point, or only to ``partners`` (earlier point indices) when
        given, plus what the metric closure finds through them: the other lengths of
        the new points then stay ``inf``. ``via`` says per new point whether paths
        between other points may pass through it (default True).
        """
        new = np.asarray(points, dtype=float).reshape(-1, 3)
        n_old, n_new = len(self), new.shape[0]
        zlist = list(zones) if zones is not None else [None] * n_new
        zcode = np.array(
            [self._zone_index.get(z, -1) if z is not None else -1 for z in zlist], dtype=np.intp
        )
        idx = np.arange(n_old, n_old + n_new)
        if n_new == 0:
            return idx
        c = self.vis.n_corners
        fresh, where = self.vis.point_edges_indexed(new[:, :2], c + n_old, self.points[:, :2], c)
        self._point_edges.append(fresh)
        self._fresh = (n_old, where, fresh)
        self.points = np.vstack([self.points, new])
        self.zone_of = np.concatenate([self.zone_of, zcode])
        vmask = np.ones(n_new, dtype=bool) if via is None else np.asarray(via, dtype=bool)
        if vmask.shape != (n_new,):
            raise ValueError(f"via: expected {n_new} flags, got {vmask.shape}")
        self.via = np.concatenate([self.via, vmask])
        grown = np.full((n_old + n_new, n_old + n_new), np.inf)
        grown[:n_old, :n_old] = self.lengths
        np.fill_diagonal(grown, 0.0)
        self.lengths = grown
        # pairs (i new, j any earlier or new with j < i), or (i new, j partner)
        others = np.arange(n_old + n_new) if partners is None else np.asarray(partners)
        ii, jj = np.meshgrid(idx, others, indexing="ij")
        keep = jj < ii
        self._solve_pairs(ii[keep].astype(np.intp), jj[keep].astype(np.intp))
        self._fresh = None
        self._close(idx)
        return idx

    # ------------------------------------------------------------------ pair solving
    def _rule_hits(self, i: IntArray, j: IntArray, seg: IntArray, blk: IntArray) -> BoolArray:
        """Which (segment, field prism) hits count for pairs (i, j) under the zone rules."""
        zi, zj = self.zone_of[i[seg]], self.zone_of[j[seg]]
        bz = self.vis.blockers.zone[blk]
        return np.asarray(~self._is_zone[blk] | ((bz != zi) & (bz != zj)))

    def _pair_blockers(self, i: IntArray, j: IntArray) -> tuple[IntArray, IntArray]:
        """(pair, blocker) hits of the straight 2D segments between points ``i`` (new) and
        ``j``, read from the candidate edges just built for the new points (sorted by pair,
        then blocker, as :meth:`Blockers.hits` and the field's 2D test give them)."""
        n_old, where, fresh = self._fresh  # type: ignore[misc]
        e = where[i - n_old, j]
        lo = fresh.block_ptr[e]
        cnt = fresh.block_ptr[e + 1] - lo
        seg = np.repeat(np.arange(e.shape[0]), cnt)
        pos = np.arange(seg.shape[0]) - np.repeat(np.cumsum(cnt) - cnt - lo, cnt)
        return seg, fresh.block_idx[pos]

    def _blocked_3d(self, i: IntArray, j: IntArray, a: FloatArray, b: FloatArray,
                    hits: tuple[IntArray, IntArray]) -> BoolArray:
        """Pairs whose 3D segment ``a -> b`` enters a prism that blocks them, given the
        segments' 2D (segment, field prism) hits."""
        seg, blk = self.field.entered(a, b, *hits)
        out = np.zeros(i.shape[0], dtype=bool)
        if seg.size:
            out[seg[self._rule_hits(i, j, seg, blk)]] = True
        return out

    def _complement_hit(self, i: IntArray, j: IntArray, seg: IntArray, blk: IntArray
                        ) -> BoolArray:
        """Same-zone pairs whose straight 2D segment leaves the (non-convex) zone, given the
        pairs' 2D (pair, blocker) hits."""
        out = np.zeros(i.shape[0], dtype=bool)
        if not np.any(self._is_comp):
            return out
        zi = self.zone_of[i[seg]]
        hit = (self._is_comp[blk] & (self.vis.blockers.zone[blk] == zi) & (zi >= 0)
               & (zi == self.zone_of[j[seg]]))
        out[seg[hit]] = True
        return out

    def _active(self, i: IntArray, j: IntArray, zlo: FloatArray, zhi: FloatArray) -> BoolArray:
        """(pairs, blockers) mask of the blockers active for each pair's altitude band."""
        b = self.vis.blockers
        band = (zlo[:, None] < b.hi[None, :]) & (zhi[:, None] > b.lo[None, :])
        zi, zj = self.zone_of[i][:, None], self.zone_of[j][:, None]
        bz = b.zone[None, :]
        own = (bz == zi) | (bz == zj)
        act = band & self._solid_or_zone[None, :] & ~(self._is_zone[None, :] & own)
        inside = (bz == zi) & (bz == zj)
        return np.asarray(act | (self._is_comp[None, :] & inside))

    def _solve_pairs(self, i: IntArray, j: IntArray) -> None:
        p = self.points
        seg, blk = self._pair_blockers(i, j)
        solid = blk < len(self.field)  # the field's prisms come first among the blockers
        direct_ok = ~self._blocked_3d(i, j, p[i], p[j], (seg[solid], blk[solid]))
        direct_ok &= ~self._complement_hit(i, j, seg, blk)
        # the depot is left and reached vertically (take-off and landing): no slanted legs
        dz_all = np.abs(p[i, 2] - p[j, 2])
        vertical_only = ((i == 0) | (j == 0)) & (dz_all > 1e-9)
        direct_ok &= ~vertical_only
        d3 = np.linalg.norm(p[i] - p[j], axis=1)
        best = np.where(direct_ok, d3, np.inf)
        method = np.full(i.shape[0], _DIRECT)
        group_of = np.full(i.shape[0], -1)
        source = i.copy()
        rest = np.flatnonzero(~direct_ok)
        if rest.size:
            ri, rj = i[rest], j[rest]
            zi, zj = p[ri, 2], p[rj, 2]
            zlo, zhi = np.minimum(zi, zj), np.maximum(zi, zj)
            dz = zhi - zlo
            # climb-first paths, only where the endpoints differ in altitude
            cand_c = np.full(rest.size, np.inf)
            gc = np.full(rest.size, -1)
            sc = np.full(rest.size, -1)
            climb = np.flatnonzero(dz > 1e-9)
            if climb.size:
                ci, cj = ri[climb], rj[climb]
                low = np.where(zi[climb] < zj[climb], ci, cj)
                top = zhi[climb]
                leg_a = p[low]
                leg_b = np.c_[p[low, :2], top]
                # a vertical leg meets in 2D the footprints its foot is inside
                foot_p, foot_k = np.nonzero(self._point_inside()[low, : len(self.field)])
                leg_ok = ~self._blocked_3d(ci, cj, leg_a, leg_b,
                                           (foot_p.astype(np.intp), foot_k.astype(np.intp)))
                act = self._active(ci, cj, top, top)
                lc, gcc, scc = self._graph_lengths(ci, cj, act)
                cand_c[climb] = np.where(leg_ok, lc + dz[climb], np.inf)
                gc[climb] = gcc
                sc[climb] = scc
            # gradient paths, where they could still be shorter: never below the straight
            # line, so a climb-first path within that bound needs no second search
            straight = np.hypot(np.linalg.norm(p[ri, :2] - p[rj, :2], axis=1), dz)
            need = np.flatnonzero((straight < cand_c - 1e-9) & ~vertical_only[rest])
            cand_g = np.full(rest.size, np.inf)
            gg = np.full(rest.size, -1)
            sg = np.full(rest.size, -1)
            if need.size:
                gi_, gj_ = ri[need], rj[need]
                lg, g1, s1 = self._graph_lengths(gi_, gj_, self._active(gi_, gj_, zlo[need],
                                                                          zhi[need]))
                cand_g[need] = np.hypot(lg, dz[need])
                gg[need] = g1
                sg[need] = s1
            use_c = cand_c < cand_g
            best[rest] = np.where(use_c, cand_c, cand_g)
            method[rest] = np.where(use_c, _CLIMB, _GRADIENT)
            group_of[rest] = np.where(use_c, gc, gg)
            source[rest] = np.where(use_c, sc, sg)
        self.lengths[i, j] = best
        self.lengths[j, i] = best
        # key (low, high) = (j, i); ``src`` started the search (pairs built in C by zip)
        keys = zip(j.tolist(), i.tolist(), strict=True)
        vals = zip(method.tolist(), group_of.tolist(), source.tolist(), strict=True)
        self._recipe.update(zip(keys, vals, strict=True))

    def _graph_lengths(
        self, i: IntArray, j: IntArray, active: BoolArray
    ) -> tuple[FloatArray, IntArray, IntArray]:
        """2D shortest path lengths for pairs (i, j), one graph search per active set.

        Pairs with the same active set form a group; its searches start from the side
        with fewer distinct points. Returns lengths, the stored search (predecessor row)
        of each pair, and which endpoint was the source.
        """
        out = np.full(i.shape[0], np.inf)
        row = np.full(i.shape[0], -1)
        srcs = i.copy()
        if i.shape[0] == 0:
            return out, row, srcs
        # a pair with an end inside an active blocker has no path: skip its search
        inside = self._point_inside()
        dead = np.any((inside[i] | inside[j]) & active, axis=1)
        if dead.all():
            return out, row, srcs
        if dead.any():
            live = np.flatnonzero(~dead)
            o2, r2, s2 = self._graph_lengths(i[live], j[live], active[live])
            out[live], row[live], srcs[live] = o2, r2, s2
            return out, row, srcs
        words = _bit_words(active)
        if words.shape[1] == 1:  # up to 64 blockers: one integer key per active set
            _, first, inverse = np.unique(words[:, 0], return_index=True, return_inverse=True)
        else:
            _, first, inverse = np.unique(words, axis=0, return_index=True, return_inverse=True)
        inverse = inverse.ravel()
        n_g, n = first.shape[0], len(self)
        # distinct points on each side of each group; the smaller side starts the searches
        count_i = np.bincount(np.unique(inverse * n + i) // n, minlength=n_g)
        count_j = np.bincount(np.unique(inverse * n + j) // n, minlength=n_g)
        swap = (count_j < count_i)[inverse]
        src = np.where(swap, j, i)
        dst = np.where(swap, i, j)
        c = self.vis.n_corners
        n_nodes = c + n
        w, edge_of, indptr, indices, edge_words = self._graph_structure()
        # which edges each group blocks: any active blocker among the edge's blockers
        # (both as bit sets over the blockers, 64 to a word)
        group_words = words[first]
        blocked = np.zeros((n_g, w.shape[0]), dtype=bool)
        for q in range(edge_words.shape[1]):
            blocked |= (group_words[:, q, None] & edge_words[None, :, q]) != 0
        # searches are cached per graph (blocked-edge mask) and source until points are
        # added: two active sets often block the same edges, and climb-first and gradient
        # paths share sources (each source's search is independent of the others')
        skey = (n_nodes, len(self._point_edges))
        if self._searches is None or self._searches[0] != skey:
            self._searches = (skey, {})
            self._dist_rows = {}
        done = self._searches[1]
        gkeys = [r.tobytes() for r in np.packbits(blocked, axis=1)]
        combo, where = np.unique(inverse * n + src, return_inverse=True)
        combo_row = np.empty(combo.shape[0], dtype=np.intp)
        jobs: dict[bytes, tuple[int, list[int], list[int]]] = {}  # key -> group, sources, slots
        for k, (g, s_) in enumerate(zip((combo // n).tolist(), (combo % n).tolist(),
                                        strict=True)):
            gkey = gkeys[g]
            rows = done.setdefault(gkey, {})
            r = rows.get(s_, -1)
            if r < 0:
                job = jobs.setdefault(gkey, (g, [], []))
                if s_ not in job[1]:
                    job[1].append(s_)
                job[2].append(k)
            combo_row[k] = r
        if jobs:
            self._search(jobs, blocked, w, edge_of, indptr, indices, n_nodes, c, done)
            for gkey, (_, _, slots) in jobs.items():
                rows = done[gkey]
                for k in slots:
                    combo_row[k] = rows[int(combo[k] % n)]
        dist = np.stack([self._dist_rows[r] for r in combo_row.tolist()])
        out[:] = dist[where.ravel(), dst + c]
        row[:] = combo_row[where.ravel()]
        srcs[:] = src
        return out, row, srcs

    def _search(
        self,
        jobs: dict[bytes, tuple[int, list[int], list[int]]],
        blocked: BoolArray,
        w: FloatArray,
        edge_of: IntArray,
        indptr: NDArray[np.int32],
        indices: NDArray[np.int32],
        n_nodes: int,
        c: int,
        done: dict[bytes, dict[int, int]],
    ) -> None:
        """Run every pending search in one Dijkstra call and store its rows.

        The graphs of all pending groups are stacked as disjoint copies (copy ``q`` numbers
        its nodes from ``q * n_nodes``), so each source's search runs exactly as it would
        on its own graph (blocked edges keep an infinite weight, as in a single search),
        but the per-call overhead is paid once. Each source's distances go to
        ``_dist_rows`` and its predecessors to ``_pred_rows`` under one new row number,
        recorded in ``done[graph key][source]``.
        """
        keys = list(jobs)
        q = len(keys)
        nnz = indices.shape[0]
        data = np.where(blocked[[jobs[k][0] for k in keys]], np.inf, w[None, :])[:, edge_of]
        offs = (np.arange(q) * n_nodes)[:, None]
        big_indices = (indices[None, :] + offs).astype(np.int32).ravel()
        big_ptr = np.concatenate([
            (indptr[None, :-1] + (np.arange(q) * nnz)[:, None]).ravel(), [q * nnz]
        ]).astype(np.int32)
        graph = csr_matrix((data.ravel(), big_indices, big_ptr),
                           shape=(q * n_nodes, q * n_nodes))
        copy = np.concatenate([np.full(len(jobs[k][1]), x) for x, k in enumerate(keys)])
        srcs = np.concatenate([np.asarray(jobs[k][1]) for k in keys]) + c + copy * n_nodes
        dist, pred = dijkstra(graph, directed=True, indices=srcs, return_predecessors=True)
        # each row's own copy of the graph, renumbered from 0
        r_ = np.arange(srcs.shape[0])
        dist = dist.reshape(-1, q, n_nodes)[r_, copy]
        pred = pred.reshape(-1, q, n_nodes)[r_, copy]
        pred = np.where(pred >= 0, pred - (copy * n_nodes)[:, None], pred).astype(pred.dtype)
        first = len(self._pred_rows)
        self._pred_rows.extend(pred)
        r = first
        for k in keys:
            rows = done[k]
            for s_ in jobs[k][1]:
                self._dist_rows[r] = dist[r - first]
                rows[s_] = r
                r += 1

    def _point_inside(self) -> BoolArray:
        """(points, blockers): which blockers contain each mission point in 2D (cached; points
        are only ever appended, so only the rows of new points are computed)."""
        n = len(self)
        cached = self._inside
        done = 0 if cached is None else cached.shape[0]
        if cached is None or done != n:
            b = self.vis.blockers
            mat = np.zeros((n, len(b)), dtype=bool)
            if done:
                mat[:done] = cached
            xy = self.points[done:, :2]
            pi, ki = b.hits(xy, xy)
            mat[pi + done, ki] = True
            self._inside = cached = mat
        return cached

    def _graph_structure(
        self,
    ) -> tuple[FloatArray, IntArray, NDArray[np.int32], NDArray[np.int32],
               NDArray[np.uint64]]:
        """One CSR structure (both directions) of every candidate edge, whose weights are
        masked per group, with each edge's blockers as a bit set (see :func:`_bit_words`);
        cached until points are added."""
        key = (len(self), len(self._point_edges))
        if self._structure is not None and self._structure[0] == key:
            return self._structure[1]  # type: ignore[no-any-return,unused-ignore]
        n_nodes = self.vis.n_corners + len(self)
        sets = [self.vis.corner_edges, *self._point_edges]
        u = np.concatenate([e.u for e in sets])
        v = np.concatenate([e.v for e in sets])
        w = np.maximum(np.concatenate([e.length for e in sets]), 1e-12)
        n_e = u.shape[0]
        rows = np.concatenate([u, v])
        cols = np.concatenate([v, u])
        order = np.argsort(rows * n_nodes + cols, kind="stable")  # by row, then column
        rows, cols = rows[order], cols[order]
        edge_of = np.concatenate([np.arange(n_e), np.arange(n_e)])[order]
        counts = np.bincount(rows, minlength=n_nodes)
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        indices = cols.astype(np.int32)
        # each edge's blockers as a bit set, 64 blockers to a word (kept per edge set)
        n_words = max(1, -(-len(self.vis.blockers) // 64))
        edge_words = np.concatenate([e.blocker_words(n_words) for e in sets])
        value = (w, edge_of, indptr, indices, edge_words)
        self._structure = (key, value)
        return value

    def _close(self, new: IntArray) -> None:
        """Metric closure through points outside zones that may be passed through (``via``),
        for pairs involving a new point."""
        n = len(self)
        d = self.lengths
        same = (self.zone_of[:, None] == self.zone_of[None, :]) & (self.zone_of[:, None] >= 0)
        if 2 * new.shape[0] < n:
            self._close_few(new, same)
            return
        allowed = np.zeros((n, n), dtype=bool)
        allowed[new, :] = True
        allowed[:, new] = True
        allowed &= ~same
        for k in np.flatnonzero((self.zone_of < 0) & self.via):
            cand = d[:, k, None] + d[None, k, :]
            better = allowed & (cand < d - 1e-9)
            if not better.any():
                continue
            d[better] = cand[better]
            for a, b in zip(*np.nonzero(np.triu(better, 1)), strict=True):
                self._recipe[(int(a), int(b))] = (_VIA, int(k), -1)
                self._cache.pop((int(a), int(b)), None)
                self._row_cache.pop((int(a), int(b)), None)

    def _close_few(self, new: IntArray, same: BoolArray) -> None:
        """:meth:`_close` for a few new points: the same updates, computed only in the rows
        and columns of the new points (the only entries it may change)."""
        d = self.lengths
        allowed_r, allowed_c = ~same[new, :], ~same[:, new]
        for k in np.flatnonzero((self.zone_of < 0) & self.via).tolist():
            cand_r = d[new, k][:, None] + d[k, :][None, :]
            cand_c = d[:, k][:, None] + d[k, new][None, :]
            better_r = allowed_r & (cand_r < d[new, :] - 1e-9)
            better_c = allowed_c & (cand_c < d[:, new] - 1e-9)
            if not (better_r.any() or better_c.any()):
                continue
            ri, cj = np.nonzero(better_r)
            ci, rj = np.nonzero(better_c)
            rows = d[new, :]
            rows[better_r] = cand_r[better_r]
            d[new, :] = rows
            cols = d[:, new]
            cols[better_c] = cand_c[better_c]
            d[:, new] = cols
            pairs = {(a, b) for a, b in zip(new[ri].tolist(), cj.tolist(), strict=True) if a < b}
            pairs |= {(a, b) for a, b in zip(ci.tolist(), new[rj].tolist(), strict=True) if a < b}
            for a, b in pairs:
                self._recipe[(a, b)] = (_VIA, k, -1)
                self._cache.pop((a, b), None)
                self._row_cache.pop((a, b), None)

    # ------------------------------------------------------------------ polylines
    def _rows(self, a: int, b: int) -> list[list[float]]:
        """The polyline of pair ``a < b`` as rows of floats (kept: a path between two
        points never changes once built, see :meth:`_close`)."""
        rows = self._row_cache.get((a, b))
        if rows is None:
            rows = self._row_cache[(a, b)] = self._build(a, b)
        return rows

    def _rows_from(self, i: int, j: int) -> list[list[float]]:
        """The rows of the polyline from ``i`` to ``j`` (either order)."""
        if i == j:
            return [self.points[i].tolist()]
        return self._rows(i, j) if i < j else self._rows(j, i)[::-1]

    def _build(self, a: int, b: int) -> list[list[float]]:
        """The polyline of pair ``a < b`` from its recipe, built in plain floats (it is short):
        a gradient path's altitude is ``za + (zb - za) * s / s_total`` with ``s`` the running
        plan length."""
        method, g, src = self._recipe[(a, b)]
        if not math.isfinite(float(self.lengths[a, b])):
            raise ValueError(f"no path between points {a} and {b}")
        n = self.points.shape[0]
        pts = self._rows_cache
        if pts is None or len(pts) != n:
            pts = self._rows_cache = self.points.tolist()
        if method == _DIRECT:
            return [pts[a], pts[b]]
        if method == _VIA:
            return _dedupe_rows(self._rows_from(a, g) + self._rows_from(g, b)[1:])
        dst = b if src == a else a
        c = self.vis.n_corners
        row = self._pred_lists.get(g)
        if row is None:
            row = self._pred_lists[g] = self._pred_rows[g].tolist()
        node, stop = dst + c, src + c
        nodes = [node]
        while node != stop:
            node = row[node]
            if node < 0:
                raise ValueError(f"broken predecessor chain between {a} and {b}")
            nodes.append(node)
        nodes.reverse()
        xy_all = self._xy_rows
        if xy_all is None or len(xy_all) != c + n:
            xy_all = self._xy_rows = self._nodes_xy().tolist()
        xy = [xy_all[k] for k in nodes]
        ps, pd = pts[src], pts[dst]
        za, zb = ps[2], pd[2]
        if method == _GRADIENT:
            run = [0.0]
            for (x0, y0), (x1, y1) in itertools.pairwise(xy):
                run.append(run[-1] + math.hypot(x1 - x0, y1 - y0))
            total = run[-1]
            rise = zb - za
            frac = [r / total for r in run] if total > 0 else [0.0] * len(run)
            rows = [[x, y, za + rise * f] for (x, y), f in zip(xy, frac, strict=True)]
        else:
            top = max(za, zb)
            rows = [ps, *([x, y, top] for x, y in xy), pd]
        rows[0], rows[-1] = ps, pd
        out = _dedupe_rows(rows)
        return out if src == a else out[::-1]

    def _node_xy(self, node: int) -> FloatArray:
        c = self.vis.n_corners
        return self.vis.corners[node] if node < c else self.points[node - c, :2]

    def _nodes_xy(self) -> FloatArray:
        """(corners + points, 2) plan positions of every graph node, cached per point count."""
        cached = self._xy_cache
        if cached is None or cached.shape[0] != self.vis.n_corners + len(self):
            cached = np.vstack([self.vis.corners.reshape(-1, 2), self.points[:, :2]])
            self._xy_cache = cached
        return cached


def _bit_words(mask: BoolArray) -> NDArray[np.uint64]:
    """(rows, blockers) booleans as bit sets: bit ``b % 64`` of word ``b // 64`` per row."""
    rows, n = mask.shape
    n_words = max(1, -(-n // 64))
    padded = np.zeros((rows, n_words * 64), dtype=bool)
    padded[:, :n] = mask
    packed = np.packbits(padded, axis=1, bitorder="little")
    return packed.view("<u8").astype(np.uint64, copy=False)


def _dedupe_rows(rows: list[list[float]], tol: float = 1e-9) -> list[list[float]]:
    """Drop consecutive duplicate points (zero-length legs) of a polyline given as rows; the
    last point stays the polyline's end."""
    if len(rows) < 2:
        return rows
    # leg lengths as np.linalg.norm computes them ((dx*dx + dy*dy) + dz*dz, then the root)
    out = [rows[0]]
    moved = True
    for (x0, y0, z0), row in itertools.pairwise(rows):
        x1, y1, z1 = row
        moved = math.sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0)
                          + (z1 - z0) * (z1 - z0)) > tol
        if moved:
            out.append(row)
    if not moved:
        out[-1] = rows[-1]
    return out
