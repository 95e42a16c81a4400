"""The 2D visibility structure behind the edge costs: corners, candidate edges, blockers.

Shortest obstacle-free paths in the plane bend only at convex corners of the
obstacles, and only along edges that are tangent to the obstacle at each corner
they touch (bitangents). This module collects those corners from the inflated
footprints, enumerates the tangent candidate edges between corners and mission
points with numpy, and records for every candidate edge *which* blockers it
crosses (GEOS predicates behind an STRtree). A blocker is a footprint shrunk by
:data:`~gcsplan.planning.obstacles.TOL` so that an edge grazing an inflated
boundary stays visible.

Which blockers are active depends on the pair of mission points (their
altitudes and zones), so edges are never dropped here: :meth:`Visibility.usable`
masks them per set of active blockers, and the graph search runs once per set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from .obstacles import TOL, ObstacleField, SegmentIndex

__all__ = ["BLOCK_COMPLEMENT", "BLOCK_SOLID", "BLOCK_ZONE", "Blockers", "EdgeSet", "Visibility"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

BLOCK_SOLID, BLOCK_ZONE, BLOCK_COMPLEMENT = 0, 1, 2
"""Blocker kinds: a building or no-fly prism, a challenging zone, or the outside of a zone
(which keeps a son's path between two targets of the same zone inside that zone)."""


@dataclass
class Blockers:
    """Blocking footprints for the 2D tests, with their vertical extents.

    ``lo``/``hi`` are the strict altitude band (m) in which each blocks; ``kind`` one of
    the ``BLOCK_*`` codes; ``zone`` the index of the zone (in ``zone_ids``) for zones and
    complements, -1 otherwise.
    """

    polygons: NDArray[np.object_]
    lo: FloatArray
    hi: FloatArray
    kind: NDArray[np.int8]
    zone: IntArray
    zone_ids: tuple[str, ...]
    index: SegmentIndex

    @classmethod
    def from_field(cls, field: ObstacleField, zone_ids: tuple[str, ...]) -> Blockers:
        """Blockers of every prism of ``field``, plus the outside of each non-convex zone."""
        polys = list(field.shrunk)
        lo = list(field.floors + TOL)
        hi = list(field.ceilings - TOL)
        kind = [BLOCK_ZONE if z else BLOCK_SOLID for z in field.is_zone]
        zindex = {z: i for i, z in enumerate(zone_ids)}
        zone = [zindex.get(z, -1) if z is not None else -1 for z in field.zone_ids]
        inner: list[Polygon] = []
        for p, zid in zip(field.prisms, field.zone_ids, strict=True):
            if zid is None or not p.has_targets:
                continue
            fp = p.footprint
            if fp.convex_hull.area - fp.area <= 1e-9 * max(fp.area, 1.0):
                continue  # a straight path between two points of a convex zone stays inside
            grown = fp.buffer(TOL, join_style="mitre")
            shapely.prepare(grown)
            inner.append(grown)
            polys.append(grown)  # stands for its outside; tested by ``_outside_hits``
            lo.append(-np.inf)
            hi.append(np.inf)
            kind.append(BLOCK_COMPLEMENT)
            zone.append(zindex[zid])
        arr = np.array(polys, dtype=object)
        return cls(
            polygons=arr,
            lo=np.array(lo, dtype=float),
            hi=np.array(hi, dtype=float),
            kind=np.array(kind, dtype=np.int8),
            zone=np.array(zone, dtype=np.intp),
            zone_ids=zone_ids,
            index=field.index,  # the same shrunk footprints: share the field's index
        )

    def __len__(self) -> int:
        return int(self.lo.shape[0])

    def hits(self, a: FloatArray, b: FloatArray) -> tuple[IntArray, IntArray]:
        """(segment, blocker) pairs where the 2D segment ``a[i] -> b[i]`` meets a blocker.

        For the outside of a zone the test is the converse: the segment is blocked
        unless it lies within the (closed) zone footprint.
        """
        if len(self) == 0 or a.shape[0] == 0:
            e = np.zeros(0, dtype=np.intp)
            return e, e
        si, ki = self.index.segment_hits(a, b)
        comp = np.flatnonzero(self.kind == BLOCK_COMPLEMENT)
        if comp.size == 0:
            return si, ki
        extra_s, extra_k = [si], [ki]
        for k in comp:
            zone = self.polygons[k]
            ina = shapely.intersects_xy(zone, a[:, 0], a[:, 1])
            inb = shapely.intersects_xy(zone, b[:, 0], b[:, 1])
            out = ~(ina & inb)
            both = np.flatnonzero(ina & inb)
            if both.size:
                q = np.where((np.abs(b[both] - a[both]).sum(axis=1) < 1e-12)[:, None],
                             b[both] + np.array([1e-9, 0.0]), b[both])
                lines = shapely.linestrings(np.stack([a[both], q], axis=1))
                out[both] = ~shapely.covered_by(lines, zone)
            sel = np.flatnonzero(out)
            extra_s.append(sel.astype(np.intp))
            extra_k.append(np.full(sel.size, k, dtype=np.intp))
        return np.concatenate(extra_s), np.concatenate(extra_k)


@dataclass
class EdgeSet:
    """Candidate 2D edges ``(u, v)`` between graph nodes with lengths and blocker lists.

    ``block_ptr``/``block_idx`` is a CSR list: the blockers of edge ``e`` are
    ``block_idx[block_ptr[e]:block_ptr[e+1]]``.
    """

    u: IntArray
    v: IntArray
    length: FloatArray
    block_ptr: IntArray
    block_idx: IntArray

    @classmethod
    def empty(cls) -> EdgeSet:
        """No edges."""
        z = np.zeros(0, dtype=np.intp)
        return cls(z, z, np.zeros(0), np.zeros(1, dtype=np.intp), z)

    def blocker_words(self, n_words: int) -> NDArray[np.uint64]:
        """(edges, n_words) bit sets of each edge's blockers: bit ``b % 64`` of word
        ``b // 64`` is set when blocker ``b`` blocks the edge (computed once per width)."""
        cached: NDArray[np.uint64] | None = self.__dict__.get("_words")
        if cached is not None and cached.shape[1] == n_words:
            return cached
        n_e = self.u.shape[0]
        out = np.zeros((n_e, n_words), dtype=np.uint64)
        if self.block_idx.size:
            owner = np.repeat(np.arange(n_e), np.diff(self.block_ptr))
            key = owner * n_words + self.block_idx // 64  # sorted: blockers sorted per edge
            bit = np.left_shift(np.uint64(1), (self.block_idx % 64).astype(np.uint64))
            first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
            out.reshape(-1)[key[first]] = np.bitwise_or.reduceat(bit, first)
        self.__dict__["_words"] = out
        return out

    def usable(self, active: BoolArray) -> BoolArray:
        """Edges none of whose blockers is active."""
        if self.u.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        owner = np.repeat(np.arange(self.u.shape[0]), np.diff(self.block_ptr))
        hit = active[self.block_idx]
        count = np.bincount(owner[hit], minlength=self.u.shape[0])
        return np.asarray(count == 0)


def _csr(n_edges: int, seg: IntArray, blk: IntArray) -> tuple[IntArray, IntArray]:
    order = np.lexsort((blk, seg))
    seg, blk = seg[order], blk[order]
    ptr = np.zeros(n_edges + 1, dtype=np.intp)
    ptr[1:] = np.cumsum(np.bincount(seg, minlength=n_edges))
    return ptr, blk


def _ring_corners(rings: list[FloatArray], convex: BoolArray
                  ) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """Corners of closed rings (no repeated last points), with their neighbours, in ring order,
    and which vertices of the concatenated rings they are.

    Where ``convex`` the left turns of a ring that has the obstacle on its left;
    elsewhere the right turns (reflex corners of a counter-clockwise zone ring).
    """
    ring = np.concatenate(rings)
    size = np.array([r.shape[0] for r in rings])
    start = np.repeat(np.cumsum(size) - size, size)
    pos = np.arange(ring.shape[0]) - start
    span = np.repeat(size, size)
    prev = ring[start + (pos - 1) % span]
    nxt = ring[start + (pos + 1) % span]
    d1 = ring - prev
    d2 = nxt - ring
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    scale = np.hypot(*d1.T) * np.hypot(*d2.T)
    keep = np.where(np.repeat(convex, size), cross > 1e-9 * scale, cross < -1e-9 * scale)
    return ring[keep], prev[keep], nxt[keep], keep


def _corners(blockers: Blockers, field: ObstacleField) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Convex corners of every footprint (and reflex corners of zones with an outside
    blocker), in prism order, exterior then holes; corners covered by a solid dropped."""
    rings: list[FloatArray] = []
    convex: list[bool] = []
    owners: list[int] = []
    polys = [p.footprint for p in field.prisms]  # oriented: exterior CCW, holes CW
    if polys:
        all_rings, which = shapely.get_rings(np.array(polys, dtype=object), return_index=True)
        coords, ring_of = shapely.get_coordinates(all_rings, return_index=True)
        cut = np.searchsorted(ring_of, np.arange(all_rings.shape[0] + 1))
        by_prism: list[list[FloatArray]] = [[] for _ in polys]
        for r, k in enumerate(which.tolist()):
            by_prism[k].append(coords[cut[r] : cut[r + 1] - 1])  # drop the closing point
        for k, prism_rings in enumerate(by_prism):
            for ring in prism_rings:
                if ring.shape[0] >= 3:
                    rings.append(ring)
                    convex.append(True)
                    owners.append(k)
            if blockers.kind[k] == BLOCK_ZONE and np.any(
                (blockers.kind == BLOCK_COMPLEMENT) & (blockers.zone == blockers.zone[k])
            ):
                rings.append(prism_rings[0])
                convex.append(False)
                owners.append(k)
    if not rings:
        e = np.zeros((0, 2))
        return e, e, e
    c, a, b, kept = _ring_corners(rings, np.array(convex))
    owner = np.repeat(np.array(owners), [r.shape[0] for r in rings])[kept]
    # a corner strictly inside a solid that blocks whenever its own prism does is never on
    # a free path: drop it
    pi, ki = blockers.index.points_inside(c)
    solid = blockers.kind[ki] == BLOCK_SOLID
    cover = (
        solid
        & (ki != owner[pi])
        & (blockers.lo[ki] <= blockers.lo[owner[pi]])
        & (blockers.hi[ki] >= blockers.hi[owner[pi]])
    )
    keep = np.ones(c.shape[0], dtype=bool)
    keep[pi[cover]] = False
    return c[keep], a[keep], b[keep]


def _tangent(c: FloatArray, a: FloatArray, b: FloatArray, d: FloatArray) -> BoolArray:
    """True where the line through corner ``c`` along ``d`` keeps both neighbours on one side."""
    s1 = d[:, 0] * (a[:, 1] - c[:, 1]) - d[:, 1] * (a[:, 0] - c[:, 0])
    s2 = d[:, 0] * (b[:, 1] - c[:, 1]) - d[:, 1] * (b[:, 0] - c[:, 0])
    scale = np.hypot(*d.T) * 1e-9
    return np.asarray((s1 * s2 >= 0) | (np.abs(s1) <= scale) | (np.abs(s2) <= scale))


class Visibility:
    """Corners and corner-to-corner candidate edges of a field, built once.

    Graph node ``k < n_corners`` is a corner; mission points are numbered after
    them by the caller. :meth:`point_edges` adds the candidate edges of new points.
    """

    @classmethod
    def of(cls, field: ObstacleField, zone_ids: tuple[str, ...]) -> Visibility:
        """The visibility structure of ``field`` and ``zone_ids``, built on first use and
        kept on the field (in ``field.derived``) for every later edge table."""
        key = ("visibility", zone_ids)
        got = field.derived.get(key)
        if not isinstance(got, Visibility):
            got = field.derived[key] = cls(field, zone_ids)
        return got

    def __init__(self, field: ObstacleField, zone_ids: tuple[str, ...]) -> None:
        self.blockers = Blockers.from_field(field, zone_ids)
        self.corners, self._prev, self._next = _corners(self.blockers, field)
        self.n_corners = int(self.corners.shape[0])
        self.corner_edges = self._corner_corner()

    def _corner_corner(self) -> EdgeSet:
        c = self.n_corners
        if c < 2:
            return EdgeSet.empty()
        iu, ju = np.triu_indices(c, k=1)
        d = self.corners[ju] - self.corners[iu]
        ok = _tangent(self.corners[iu], self._prev[iu], self._next[iu], d)
        ok &= _tangent(self.corners[ju], self._prev[ju], self._next[ju], d)
        iu, ju = iu[ok], ju[ok]
        return self._edge_set(iu, ju, self.corners[iu], self.corners[ju])

    def _edge_set(self, u: IntArray, v: IntArray, a: FloatArray, b: FloatArray) -> EdgeSet:
        seg, blk = self.blockers.hits(a, b)
        ptr, idx = _csr(u.shape[0], seg, blk)
        return EdgeSet(u.astype(np.intp), v.astype(np.intp), np.hypot(*(b - a).T), ptr, idx)

    def point_edges(self, xy: FloatArray, first_node: int, others: FloatArray | None = None,
                    others_first: int = 0) -> EdgeSet:
        """Candidate edges of the points ``xy`` (nodes ``first_node, ...``).

        Edges go to every corner (tangent at the corner), among the new points, and
        to the earlier points ``others`` (nodes ``others_first, ...``) if given.
        """
        return self.point_edges_indexed(xy, first_node, others, others_first)[0]

    def point_edges_indexed(
        self, xy: FloatArray, first_node: int, others: FloatArray | None = None,
        others_first: int = 0,
    ) -> tuple[EdgeSet, IntArray]:
        """:meth:`point_edges`, and where each point-to-point edge is in it.

        The index is ``(n_new, n_others + n_new)``: entry ``[p, q]`` is the edge between
        new point ``p`` and earlier point ``q`` (``q < n_others``) or new point
        ``q - n_others``; -1 on the diagonal. The edge runs from the new point ``p``
        to an earlier point, and from the lower to the higher of two new points.
        """
        n = xy.shape[0]
        n_o = 0 if others is None else others.shape[0]
        where = np.full((n, n_o + n), -1, dtype=np.intp)
        parts_u: list[IntArray] = []
        parts_v: list[IntArray] = []
        parts_a: list[FloatArray] = []
        parts_b: list[FloatArray] = []
        count = 0
        if self.n_corners and n:
            gi, gc = np.meshgrid(np.arange(n), np.arange(self.n_corners), indexing="ij")
            pi, ci = gi.ravel(), gc.ravel()
            d = xy[pi] - self.corners[ci]
            ok = _tangent(self.corners[ci], self._prev[ci], self._next[ci], d)
            pi, ci = pi[ok], ci[ok]
            parts_u.append(pi + first_node)
            parts_v.append(ci)
            parts_a.append(xy[pi])
            parts_b.append(self.corners[ci])
            count += pi.shape[0]
        if n > 1:
            i, j = np.triu_indices(n, k=1)
            parts_u.append(i + first_node)
            parts_v.append(j + first_node)
            parts_a.append(xy[i])
            parts_b.append(xy[j])
            e = count + np.arange(i.shape[0])
            where[i, n_o + j] = e
            where[j, n_o + i] = e
            count += i.shape[0]
        if others is not None and n_o and n:
            gi, gj = np.meshgrid(np.arange(n), np.arange(n_o), indexing="ij")
            i, j = gi.ravel(), gj.ravel()
            parts_u.append(i + first_node)
            parts_v.append(j + others_first)
            parts_a.append(xy[i])
            parts_b.append(others[j])
            where[i, j] = count + np.arange(i.shape[0])
        if not parts_u:
            return EdgeSet.empty(), where
        return self._edge_set(
            np.concatenate(parts_u),
            np.concatenate(parts_v),
            np.concatenate(parts_a),
            np.concatenate(parts_b),
        ), where
