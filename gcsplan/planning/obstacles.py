"""Inflated obstacle geometry shared by planning, trajectory repair and simulation checks.

An :class:`ObstacleField` holds every volume a UAV must stay out of, as vertical
prisms in the local ENU frame (metres):

- buildings and no-fly zones, with footprints buffered by the safety margin
  (mitred corners, so the inflated footprint contains the round buffer), the
  ceiling raised by the margin and the floor lowered by it (clipped at 0);
- GNSS-challenging zones, *not* inflated: they are navigation volumes, not
  physical ones, and the paper's father points sit 3 m outside their faces.

A prism blocks a point where the point is strictly inside the footprint and
strictly between floor and ceiling; touching the inflated boundary is allowed
(a path that grazes an inflated corner keeps exactly the safety margin). The
zone rules of the paper (Section 2) are applied per query: a zone without
targets blocks every UAV, a zone with targets blocks every UAV but its son,
given as ``sons: Mapping[zone_id, uav_id]``. ``uav=None`` asks for a UAV that is
nobody's son, so every zone blocks it.

Every query is vectorised over points or segments (shapely 2 / GEOS predicates
behind an STRtree), so that a trajectory sampled every few centimetres can be
checked at once.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from .segment_polygon import PolygonEdges

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import Scenario
    from .model import ScenarioSummary

__all__ = [
    "TOL",
    "InflatedPrism",
    "ObstacleField",
    "SegmentIndex",
    "inflate_footprint",
    "inflate_footprints",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_DENSE_PAIRS = 1_000_000
"""Segment-polygon batches up to this many pairs find box candidates densely (numpy);
larger ones go through the STRtree."""

TOL = 1e-6
"""Metres: points closer than this to an inflated boundary count as outside (touching)."""

_SIMPLIFY = 0.05
"""Metres: footprints are simplified by this much before inflation (and the margin grows
by the same amount, so the inflated footprint still contains the exact buffer)."""


def inflate_footprint(footprint: Polygon | MultiPolygon, margin: float) -> list[Polygon]:
    """Footprint buffered by ``margin`` metres with mitred corners, as a list of polygons.

    The result contains the exact (round) buffer of the footprint: a footprint
    with near-collinear vertices is simplified by 5 cm first and the margin grown
    by as much, and a corner
    whose mitre would be cut by GEOS' mitre limit falls back to a circumscribed
    round buffer. ``margin = 0`` returns the (repaired) footprint itself.
    """
    return inflate_footprints([footprint], margin)[0]


def _repaired(footprint: Polygon | MultiPolygon) -> Polygon | MultiPolygon:
    geom = footprint if footprint.is_valid else shapely.make_valid(footprint)
    if not isinstance(geom, Polygon | MultiPolygon):  # a collection from make_valid
        polys = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon | MultiPolygon)]
        geom = shapely.union_all(polys) if polys else Polygon()
    return geom


def inflate_footprints(
    footprints: Sequence[Polygon | MultiPolygon], margin: float
) -> list[list[Polygon]]:
    """:func:`inflate_footprint` of many footprints, each GEOS step run once for all."""
    if not footprints:
        return []
    fps = np.array(list(footprints), dtype=object)
    valid = shapely.is_valid(fps)
    geoms = np.array([g if ok else _repaired(g) for g, ok in zip(fps, valid, strict=True)],
                     dtype=object)
    if margin > 0:
        simple = shapely.simplify(geoms, _SIMPLIFY, preserve_topology=True)
        changed = shapely.get_num_coordinates(simple) != shapely.get_num_coordinates(geoms)
        grow = margin + np.where(changed, _SIMPLIFY, 0.0)
        grown = shapely.buffer(simple, grow, join_style="mitre", mitre_limit=5.0)
        # only a corner sharper than ~60 degrees can have its mitre cut (the mitre of an
        # angle t reaches margin / sin(t / 2), under the limit of 5 margins for t >= 23
        # degrees): footprints without one contain the round buffer, no overlay needed
        bevelled = np.zeros(geoms.shape[0], dtype=bool)
        sharp = np.flatnonzero(_has_sharp_vertex(simple))
        if sharp.size:
            exact = shapely.buffer(geoms[sharp], margin, quad_segs=8)
            bevelled[sharp] = shapely.area(shapely.difference(exact, grown[sharp])) > 1e-9
        if bevelled.any():
            # A very sharp corner was bevelled: circumscribe the round buffer instead.
            grown[bevelled] = shapely.buffer(geoms[bevelled], margin / np.cos(np.pi / 16.0),
                                             quad_segs=4)
        geoms = grown
    out: list[list[Polygon]] = []
    for geom in geoms:
        parts = list(geom.geoms) if isinstance(geom, MultiPolygon) else [geom]
        out.append([orient(p, 1.0) for p in parts
                    if isinstance(p, Polygon) and not p.is_empty and p.area > 0])
    return out


def _has_sharp_vertex(geoms: NDArray[np.object_], cos_limit: float = 0.49) -> BoolArray:
    """Per geometry, whether a ring vertex turns by an angle under ~60 degrees (either way),
    or a ring has a zero-length edge."""
    out = np.zeros(geoms.shape[0], dtype=bool)
    parts, part_of = shapely.get_parts(geoms, return_index=True)
    if parts.size == 0:
        return out
    rings, ring_part = shapely.get_rings(parts, return_index=True)
    xy, ring_of = shapely.get_coordinates(rings, return_index=True)
    # closed rings: each vertex but the closing one, with its neighbours along the ring
    last = np.r_[ring_of[1:] != ring_of[:-1], True]
    keep = ~last
    size = np.bincount(ring_of[keep], minlength=rings.shape[0])
    v = xy[keep]
    start = np.repeat(np.cumsum(size) - size, size)
    pos = np.arange(v.shape[0]) - start
    span = np.repeat(size, size)
    d1 = v - v[start + (pos - 1) % span]
    d2 = v[start + (pos + 1) % span] - v
    n1, n2 = np.hypot(d1[:, 0], d1[:, 1]), np.hypot(d2[:, 0], d2[:, 1])
    back = -(d1[:, 0] * d2[:, 0] + d1[:, 1] * d2[:, 1])  # cos of the corner angle * n1 * n2
    bad = (n1 * n2 <= 1e-12) | (back > cos_limit * n1 * n2)
    geom_of_vertex = part_of[ring_part[ring_of[keep]]]
    out[geom_of_vertex[bad]] = True
    return out


@dataclass(frozen=True)
class InflatedPrism:
    """One blocking volume: inflated footprint (ENU m), floor and ceiling (m above ground).

    ``kind`` is ``"building"``, ``"no_fly"`` or ``"zone"``; for a zone, ``zone`` is its id
    and ``has_targets`` says whether a son may enter it. ``source`` is the id of the
    scenario obstacle or zone it comes from (``id`` may carry a ``#k`` suffix when an
    inflated footprint falls apart into several polygons).
    """

    id: str
    kind: Literal["building", "no_fly", "zone"]
    footprint: Polygon
    floor: float
    ceiling: float
    source: str
    zone: str | None = None
    has_targets: bool = False


def _meets_box(p0: FloatArray, p1: FloatArray, box: FloatArray) -> BoolArray:
    """Whether segments p0->p1 meet the closed rectangles (minx, miny, maxx, maxy)."""
    d = p1 - p0
    t0 = np.zeros(p0.shape[0])
    t1 = np.ones(p0.shape[0])
    ok = np.ones(p0.shape[0], dtype=bool)
    for axis in (0, 1):
        lo, hi = box[:, axis], box[:, axis + 2]
        dd = d[:, axis]
        flat = np.abs(dd) < 1e-15
        ok &= ~flat | ((p0[:, axis] >= lo) & (p0[:, axis] <= hi))
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo - p0[:, axis]) / dd
            tb = (hi - p0[:, axis]) / dd
        near = np.where(flat, -np.inf, np.minimum(ta, tb))
        far = np.where(flat, np.inf, np.maximum(ta, tb))
        t0 = np.maximum(t0, near)
        t1 = np.minimum(t1, far)
    return np.asarray(ok & (t0 <= t1 + 1e-12))


class SegmentIndex:
    """2D tests of many segments and points against many (closed) polygons at once.

    Pass polygons shrunk by :data:`TOL` where touching must not block.
    """

    def __init__(self, polygons: Sequence[Polygon]) -> None:
        self.polygons = np.array(list(polygons), dtype=object)
        self.poly_tree = shapely.STRtree(self.polygons)
        self.bounds = (
            shapely.bounds(self.polygons) if self.polygons.size else np.zeros((0, 4))
        )
        if self.polygons.size:
            shapely.prepare(self.polygons)
        self.edges = PolygonEdges(list(self.polygons))

    def points_inside(self, xy: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(point, polygon) pairs with the point inside the (closed) polygon."""
        empty = np.zeros(0, dtype=np.intp)
        if xy.shape[0] == 0 or self.polygons.size == 0:
            return empty, empty
        pi, ki = self.poly_tree.query(shapely.points(xy[:, 0], xy[:, 1]))
        if pi.size == 0:
            return empty, empty
        inside = shapely.intersects_xy(self.polygons[ki], xy[pi, 0], xy[pi, 1])
        return pi[inside].astype(np.intp), ki[inside].astype(np.intp)

    def segment_hits(
        self, p0: FloatArray, p1: FloatArray
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(segment, polygon) pairs, unique, where the closed 2D segment meets the polygon.

        Candidates come from the polygons' bounding boxes; the exact test is GEOS'
        ``intersects`` with the polygon prepared (an indexed test, not a scan of
        its vertices), and a point test for zero-length segments.
        """
        empty = np.zeros(0, dtype=np.intp)
        n = p0.shape[0]
        if n == 0 or self.polygons.size == 0:
            return empty, empty
        short = np.abs(p1 - p0).sum(axis=1) < 1e-12
        q1 = np.where(short[:, None], p1 + np.array([1e-9, 0.0]), p1) if short.any() else p1
        si, ki = self._box_candidates(p0, q1)
        if si.size == 0:
            return empty, empty
        keep = _meets_box(p0[si], q1[si], self.bounds[ki])
        si, ki = si[keep], ki[keep]
        pt = short[si]
        if not pt.any():  # the usual case: no zero-length segment
            hit = self.edges.meets(p0[si], q1[si], ki)
        else:
            hit = np.empty(si.size, dtype=bool)
            hit[pt] = shapely.intersects_xy(self.polygons[ki[pt]], p0[si[pt], 0],
                                            p0[si[pt], 1])
            ln = ~pt
            if ln.any():
                hit[ln] = self.edges.meets(p0[si[ln]], q1[si[ln]], ki[ln])
        return si[hit].astype(np.intp), ki[hit].astype(np.intp)

    def _box_candidates(
        self, p0: FloatArray, p1: FloatArray
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(segment, polygon) pairs whose bounding boxes meet, sorted by segment then polygon.

        A dense numpy comparison for small batches; the STRtree for large ones.
        """
        lo, hi = np.minimum(p0, p1), np.maximum(p0, p1)
        n, k = p0.shape[0], self.polygons.shape[0]
        if n * k > _DENSE_PAIRS:
            lines = shapely.linestrings(np.stack([p0, p1], axis=1))
            si, ki = self.poly_tree.query(lines)
            order = np.lexsort((ki, si))
            return si[order].astype(np.intp), ki[order].astype(np.intp)
        bx = self.bounds
        ov = (lo[:, None, 0] <= bx[None, :, 2]) & (hi[:, None, 0] >= bx[None, :, 0])
        ov &= (lo[:, None, 1] <= bx[None, :, 3]) & (hi[:, None, 1] >= bx[None, :, 1])
        si, ki = np.nonzero(ov)
        return si.astype(np.intp), ki.astype(np.intp)


class ObstacleField:
    """The inflated obstacles and challenging zones of a scenario, with vectorised queries.

    Build it with :meth:`from_scenario` or :meth:`from_summary` (the latter is what
    exporters and the simulator use: they only have the :class:`FleetPlan`).

    Parameters
    ----------
    prisms : sequence of InflatedPrism
        The blocking volumes, already inflated.
    margin : float
        The safety margin they were inflated by, metres (kept for reference).
    """

    def __init__(self, prisms: Sequence[InflatedPrism], margin: float) -> None:
        self.prisms: tuple[InflatedPrism, ...] = tuple(prisms)
        self.margin = float(margin)
        self.footprints = np.array([p.footprint for p in self.prisms], dtype=object)
        # Strict-interior tests run against footprints shrunk by TOL.
        self.shrunk = (
            shapely.buffer(self.footprints, -TOL, join_style="mitre")
            if self.prisms else np.zeros(0, dtype=object)
        )
        # A prism standing on the ground reaches below it: ground points inside count.
        floors = np.array([p.floor for p in self.prisms], dtype=float)
        self.floors = np.where(floors <= 0.0, -np.inf, floors)
        self.ceilings = np.array([p.ceiling for p in self.prisms], dtype=float)
        self.is_zone = np.array([p.kind == "zone" for p in self.prisms], dtype=bool)
        self.zone_ids: tuple[str | None, ...] = tuple(p.zone for p in self.prisms)
        self.ids: tuple[str, ...] = tuple(p.id for p in self.prisms)
        self.tree = shapely.STRtree(self.footprints)
        shapely.prepare(self.footprints)
        self.index = SegmentIndex(list(self.shrunk))
        # structures other modules derive from the field alone (the visibility graph of
        # its corners), built once per field: the field never changes
        self.derived: dict[object, object] = {}
        # the prisms a zone's son may enter (zones with targets), by zone id
        self._son_prisms: dict[str, list[int]] = {}
        for k, p in enumerate(self.prisms):
            if p.kind == "zone" and p.has_targets:
                self._son_prisms.setdefault(p.zone or "", []).append(k)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_scenario(cls, scenario: Scenario) -> ObstacleField:
        """Inflate the scenario's merged obstacles by its safety margin; add its zones."""
        margin = float(scenario.planning.safety_margin)
        prisms: list[InflatedPrism] = []
        grown = inflate_footprints([ob.footprint for ob in scenario.obstacles], margin)
        for ob, parts in zip(scenario.obstacles, grown, strict=True):
            prisms += _inflated(ob.id, ob.kind, parts, ob.floor, ob.ceiling, margin)
        for z in scenario.zones:
            targets = bool(z.target_ids) or any(t.zone == z.id for t in scenario.targets)
            prisms += _zone(z.id, z.footprint, z.floor, z.ceiling, targets)
        return cls(prisms, margin)

    @classmethod
    def from_summary(cls, summary: ScenarioSummary) -> ObstacleField:
        """The same field from a plan's :class:`ScenarioSummary` (no scenario files needed)."""
        margin = float(summary.safety_margin)
        prisms: list[InflatedPrism] = []
        polys = [Polygon(ob.footprint, [list(h) for h in ob.holes]) for ob in summary.obstacles]
        for ob, parts in zip(summary.obstacles, inflate_footprints(polys, margin), strict=True):
            prisms += _inflated(ob.id, ob.kind, parts, ob.floor, ob.ceiling, margin)
        for z in summary.zones:
            prisms += _zone(z.id, Polygon(z.footprint), z.floor, z.ceiling, bool(z.target_ids))
        return cls(prisms, margin)

    def __len__(self) -> int:
        return len(self.prisms)

    # ------------------------------------------------------------------ zone rules
    def active(self, uav: int | None = None, sons: Mapping[str, int] | None = None) -> BoolArray:
        """Which prisms block ``uav``: all obstacles, and every zone it is not the son of."""
        mask = np.ones(len(self.prisms), dtype=bool)
        if uav is not None and sons:
            for zone, son in sons.items():
                if son == uav:
                    mask[self._son_prisms.get(zone, [])] = False
        return mask

    # ------------------------------------------------------------------ point queries
    def _point_hits(self, pts: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(point index, prism index) of every strict containment, ignoring zone rules."""
        if len(self.prisms) == 0 or pts.shape[0] == 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty
        pi, ki = self.index.points_inside(pts[:, :2])
        z = pts[pi, 2]
        vert = (z > self.floors[ki] + TOL) & (z < self.ceilings[ki] - TOL)
        return pi[vert], ki[vert]

    def inside(
        self,
        points: ArrayLike,
        uav: int | None = None,
        sons: Mapping[str, int] | None = None,
    ) -> BoolArray:
        """True where a point (N, 3) ENU m is strictly inside a prism that blocks ``uav``."""
        pts = _as_points(points)
        act = self.active(uav, sons)
        out = np.zeros(pts.shape[0], dtype=bool)
        n, k = pts.shape[0], len(self.prisms)
        if n == 0 or k == 0:
            return out
        if n * k > _DENSE_PAIRS:
            pi, ki = self._point_hits(pts)
            out[pi[act[ki]]] = True
            return out
        # candidates: active prisms whose altitude band holds the point and whose (closed)
        # bounding box holds it, then the exact GEOS test: what _point_hits finds, in fewer
        # GEOS calls
        x, y, z = pts[:, 0:1], pts[:, 1:2], pts[:, 2:3]
        box = self.index.bounds
        cand = (z > self.floors + TOL) & (z < self.ceilings - TOL) & act
        cand &= (x >= box[:, 0]) & (x <= box[:, 2]) & (y >= box[:, 1]) & (y <= box[:, 3])
        pi, ki = np.nonzero(cand)
        if pi.size:
            hit = shapely.intersects_xy(self.shrunk[ki], pts[pi, 0], pts[pi, 1])
            out[pi[hit]] = True
        return out

    def which(
        self,
        points: ArrayLike,
        uav: int | None = None,
        sons: Mapping[str, int] | None = None,
    ) -> list[str | None]:
        """For each point, the id of a blocking prism containing it (lowest index), or None."""
        pts = _as_points(points)
        pi, ki = self._point_hits(pts)
        act = self.active(uav, sons)
        keep = act[ki]
        first = np.full(pts.shape[0], -1, dtype=np.intp)
        for p, k in zip(pi[keep][::-1], ki[keep][::-1], strict=True):
            first[p] = k
        return [self.ids[k] if k >= 0 else None for k in first]

    # ------------------------------------------------------------------ segment queries
    def segment_hits(
        self, a: ArrayLike, b: ArrayLike
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(segment index, prism index) of every prism a 3D segment enters, ignoring zone rules.

        Segment ``i`` runs from ``a[i]`` to ``b[i]`` (ENU m). A prism is entered when some
        point of the segment is strictly inside its footprint while strictly between its
        floor and ceiling (altitude varies linearly along the segment).
        """
        pa, pb = _as_points(a), _as_points(b)
        if pa.shape != pb.shape:
            raise ValueError(f"segment ends differ in shape: {pa.shape} and {pb.shape}")
        empty = np.zeros(0, dtype=np.intp)
        if len(self.prisms) == 0 or pa.shape[0] == 0:
            return empty, empty
        si, ki = self.index.segment_hits(pa[:, :2], pb[:, :2])
        return self.entered(pa, pb, si, ki)

    def entered(
        self, pa: FloatArray, pb: FloatArray, si: NDArray[np.intp], ki: NDArray[np.intp]
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Of the (segment, prism) pairs whose 2D segments meet, those the 3D segment enters.

        ``pa``/``pb`` are (N, 3) ENU m; ``si``/``ki`` are exactly the pairs that
        ``self.index.segment_hits(pa[:, :2], pb[:, :2])`` returns (callers that already
        know them skip the 2D test). The result is :meth:`segment_hits`'.
        """
        if si.size == 0:
            return si, ki
        za, zb = pa[si, 2], pb[si, 2]
        lo, hi = self.floors[ki] + TOL, self.ceilings[ki] - TOL
        dz = zb - za
        flat = np.abs(dz) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            t_lo = np.where(flat, 0.0, (lo - za) / np.where(flat, 1.0, dz))
            t_hi = np.where(flat, 1.0, (hi - za) / np.where(flat, 1.0, dz))
        t0 = np.clip(np.minimum(t_lo, t_hi), 0.0, 1.0)
        t1 = np.clip(np.maximum(t_lo, t_hi), 0.0, 1.0)
        in_band = flat & (za > lo) & (za < hi)
        overlap = np.where(flat, in_band, t1 > t0)
        si, ki, t0, t1 = si[overlap], ki[overlap], t0[overlap], t1[overlap]
        whole = (t0 <= 0.0) & (t1 >= 1.0)
        hit = whole.copy()
        part = np.flatnonzero(~whole)
        if part.size:
            s_, k_ = si[part], ki[part]
            d2 = pb[s_, :2] - pa[s_, :2]
            p0 = pa[s_, :2] + t0[part, None] * d2
            p1 = pa[s_, :2] + t1[part, None] * d2
            short = np.hypot(*(p1 - p0).T) < 1e-9
            sub = np.zeros(part.size, dtype=bool)
            if np.any(short):
                sub[short] = shapely.intersects_xy(
                    self.shrunk[k_[short]], p0[short, 0], p0[short, 1]
                )
            longer = ~short
            if np.any(longer):
                sub[longer] = self.index.edges.meets(p0[longer], p1[longer], k_[longer])
            hit[part] = sub
        return si[hit], ki[hit]

    def segments_clear(
        self,
        a: ArrayLike,
        b: ArrayLike,
        uav: int | None = None,
        sons: Mapping[str, int] | None = None,
    ) -> BoolArray:
        """True where the straight 3D segment ``a[i] -> b[i]`` enters no prism blocking ``uav``."""
        pa = _as_points(a)
        si, ki = self.segment_hits(pa, b)
        act = self.active(uav, sons)
        out = np.ones(pa.shape[0], dtype=bool)
        out[si[act[ki]]] = False
        return out

    def blocking(
        self,
        a: ArrayLike,
        b: ArrayLike,
        uav: int | None = None,
        sons: Mapping[str, int] | None = None,
    ) -> list[str | None]:
        """For each segment, the id of a prism blocking it (lowest index), or None."""
        pa = _as_points(a)
        si, ki = self.segment_hits(pa, b)
        act = self.active(uav, sons)
        keep = act[ki]
        first = np.full(pa.shape[0], -1, dtype=np.intp)
        for s, k in zip(si[keep][::-1], ki[keep][::-1], strict=True):
            first[s] = k
        return [self.ids[k] if k >= 0 else None for k in first]

    def polyline_clear(
        self,
        polyline: ArrayLike,
        uav: int | None = None,
        sons: Mapping[str, int] | None = None,
    ) -> bool:
        """True if no leg of the (K, 3) polyline enters a prism blocking ``uav``."""
        p = _as_points(polyline)
        if p.shape[0] < 2:
            return not bool(self.inside(p, uav, sons).any())
        return bool(self.segments_clear(p[:-1], p[1:], uav, sons).all())

    # ------------------------------------------------------------------ distances
    def clearance(
        self,
        points: ArrayLike,
        uav: int | None = None,
        sons: Mapping[str, int] | None = None,
        max_distance: float = 50.0,
    ) -> FloatArray:
        """Signed 3D distance (m) from each point to the nearest prism blocking ``uav``.

        Positive outside (distance to the inflated prism), negative inside (minus the
        depth of penetration), capped at ``max_distance`` for points with no prism
        within that horizontal range.
        """
        pts = _as_points(points)
        out = np.full(pts.shape[0], float(max_distance))
        if len(self.prisms) == 0 or pts.shape[0] == 0:
            return out
        act = self.active(uav, sons)
        geoms = shapely.points(pts[:, 0], pts[:, 1])
        pi, ki = self.tree.query(geoms, predicate="dwithin", distance=max_distance)
        keep = act[ki]
        pi, ki = pi[keep], ki[keep]
        if pi.size == 0:
            return out
        x, y, z = pts[pi, 0], pts[pi, 1], pts[pi, 2]
        fp = self.footprints[ki]
        dh = shapely.distance(fp, geoms[pi])
        inside2d = shapely.contains_xy(fp, x, y)
        lo, hi = self.floors[ki], self.ceilings[ki]
        dv = np.maximum.reduce([np.zeros_like(z), lo - z, z - hi])
        outside = np.hypot(np.where(inside2d, 0.0, dh), dv)
        depth_h = shapely.distance(shapely.boundary(fp), geoms[pi])
        depth = np.minimum.reduce([depth_h, z - lo, hi - z])
        signed = np.where(inside2d & (dv <= 0), -depth, outside)
        np.minimum.at(out, pi, signed)
        return out


def _as_points(points: ArrayLike) -> FloatArray:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"expected points of shape (N, 3), got {p.shape}")
    return p


def _inflated(
    ident: str,
    kind: str,
    parts: list[Polygon],
    floor: float,
    ceiling: float,
    margin: float,
) -> list[InflatedPrism]:
    lo = max(0.0, float(floor) - margin)
    hi = float(ceiling) + margin
    k = "no_fly" if kind == "no_fly" else "building"
    return [
        InflatedPrism(
            id=ident if len(parts) == 1 else f"{ident}#{i}",
            kind=k,  # type: ignore[arg-type]
            footprint=p,
            floor=lo,
            ceiling=hi,
            source=ident,
        )
        for i, p in enumerate(parts)
    ]


def _zone(
    ident: str, footprint: Polygon, floor: float, ceiling: float, has_targets: bool
) -> list[InflatedPrism]:
    parts = inflate_footprint(footprint, 0.0)
    return [
        InflatedPrism(
            id=ident if len(parts) == 1 else f"{ident}#{i}",
            kind="zone",
            footprint=p,
            floor=float(floor),
            ceiling=float(ceiling),
            source=ident,
            zone=ident,
            has_targets=has_targets,
        )
        for i, p in enumerate(parts)
    ]
