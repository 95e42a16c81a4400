"""Exact, vectorised tests of closed 2D segments against closed polygons.

The obstacle and visibility queries ask, for thousands of (segment, polygon)
pairs at once, whether the closed segment meets the closed polygon. GEOS answers
that exactly (robust orientation predicates), but one call per batch still costs
a linestring per segment and a prepared-geometry walk per pair. Here the same
question is answered with numpy over every ring edge of the pair's polygon:

- the segment meets the polygon if it meets one of its ring edges (two closed
  segments meet when each one's ends lie on opposite sides of the other's line),
  or if it lies wholly inside, which a crossing-number test of its first end
  decides (holes count as rings, so even-odd parity handles them);
- every orientation is a 2x2 determinant in floating point, whose rounding error
  is far below ``1e-12 * s**2`` (``s`` the largest coordinate magnitude in the
  batch, metres, plus one). Only signs beyond that bound are trusted; a pair with any decisive
  determinant inside the bound (a touching, collinear or grazing configuration)
  is *undecided* and goes back to GEOS.

The answers are therefore exactly those of ``shapely.intersects``, only faster
where the configuration is not degenerate, which is nearly always. Polygons with
many edges (OSM footprints) go to GEOS directly: its prepared-geometry index beats
testing every edge.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import NDArray

__all__ = ["PolygonEdges"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

_REL = 1e-12
"""Determinants within ``_REL * s**2`` of zero are undecided (see the module docstring)."""

_MAX_EDGES = 8
"""Polygons with more ring edges than this are tested by GEOS directly."""


class PolygonEdges:
    """Every ring edge of a list of polygons, packed for vectorised segment tests.

    Parameters
    ----------
    polygons : sequence of shapely geometries
        Polygons or multipolygons (ENU m); ``None`` or empty ones have no edges and
        are never met.
    """

    def __init__(self, polygons: Sequence[object]) -> None:
        self.polygons = np.array(list(polygons), dtype=object)
        count = np.zeros(len(self.polygons), dtype=np.intp)
        self.e0 = self.e1 = np.zeros((0, 2))
        # every ring of every part, in order, in three GEOS calls; a ring's edges join
        # consecutive coordinates (``None`` and empty geometries have no parts)
        parts, part_of = shapely.get_parts(self.polygons, return_index=True)
        if parts.size:
            rings, ring_part = shapely.get_rings(parts, return_index=True)
            xy, ring_of = shapely.get_coordinates(rings, return_index=True)
            if xy.shape[0] > 1:
                same = ring_of[1:] == ring_of[:-1]
                self.e0, self.e1 = xy[:-1][same], xy[1:][same]
                np.add.at(count, part_of[ring_part[ring_of[1:][same]]], 1)
        self.count = count
        self.scale = float(max(np.abs(self.e0).max(initial=0.0), np.abs(self.e1).max(initial=0.0)))
        self.first = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.intp)
        # the edges of the small polygons again, one row per polygon padded with NaN to a
        # common width: every comparison with a padded edge is False, so a pair's edges
        # are tested as one (pairs, width) block with no per-edge index arrays
        small = count <= _MAX_EDGES
        widest = int(count[small].max(initial=0))
        # 4 or 8 slots: a row of 4 (8) booleans is read as one uint32 (uint64)
        self.width = 0 if widest == 0 else 4 if widest <= 4 else 8
        pad = np.full((len(self.polygons), self.width, 4), np.nan)
        if self.width:
            rows = np.flatnonzero(small & (count > 0))
            slot = np.arange(self.width)[None, :]
            fill = slot < count[rows, None]
            edge = (self.first[rows, None] + slot)[fill]
            pad[np.repeat(rows, count[rows]), np.broadcast_to(slot, fill.shape)[fill]] = (
                np.c_[self.e0[edge], self.e1[edge]]
            )
        self._cx, self._cy, self._dx, self._dy = (np.ascontiguousarray(pad[:, :, q])
                                                  for q in range(4))

    def meets(self, a: FloatArray, b: FloatArray, k: IntArray) -> BoolArray:
        """Whether the closed segment ``a[i] -> b[i]`` meets the closed polygon ``k[i]``.

        Exactly ``shapely.intersects(polygons[k], LineString([a, b]))``: decided with
        numpy where the configuration is clear, by GEOS where it is not.
        """
        n = int(k.shape[0])
        out = np.zeros(n, dtype=bool)
        if n == 0:
            return out
        # polygons with many edges: GEOS' indexed test of a prepared polygon is cheaper
        is_small = self.count[k] <= _MAX_EDGES
        if is_small.all():  # the usual case: no gathering
            out, unsure = self._decide(a, b, k)
        else:
            small = np.flatnonzero(is_small)
            unsure = np.ones(n, dtype=bool)
            if small.size:
                hit, doubt = self._decide(a[small], b[small], k[small])
                out[small[hit]] = True
                unsure[small[~doubt]] = False
        if unsure.any():
            u = np.flatnonzero(unsure)
            lines = shapely.linestrings(np.stack([a[u], b[u]], axis=1))
            out[u] = shapely.intersects(self.polygons[k[u]], lines)
        return out

    def _decide(self, a: FloatArray, b: FloatArray, k: IntArray) -> tuple[BoolArray, BoolArray]:
        """(certainly meets, undecided) per pair; every ``k`` has at most ``_MAX_EDGES`` edges."""
        n = int(k.shape[0])
        if n == 0 or self.width == 0:
            return np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        # (pairs, width) blocks: the segment's ends broadcast along the polygon's edges
        ax, ay = a[:, 0:1], a[:, 1:2]
        bx, by = b[:, 0:1], b[:, 1:2]
        cx, cy, dx, dy = self._cx[k], self._cy[k], self._dx[k], self._dy[k]
        # one bound for the batch: the largest coordinate magnitude of any pair
        s = max(float(np.abs(a).max()), float(np.abs(b).max()), self.scale) + 1.0
        tol = _REL * s * s
        ux, uy = bx - ax, by - ay
        vx, vy = dx - cx, dy - cy
        o1 = ux * (cy - ay) - uy * (cx - ax)
        o2 = ux * (dy - ay) - uy * (dx - ax)
        o3 = vx * (ay - cy) - vy * (ax - cx)
        o4 = vx * (by - cy) - vy * (bx - cx)
        small = (np.abs(o1) <= tol) | (np.abs(o2) <= tol) | (np.abs(o3) <= tol) | (
            np.abs(o4) <= tol
        )
        # signs beyond the bound are exact, so a proper crossing needs no box test; only an
        # undecided determinant is checked against the boxes (strictly disjoint boxes cannot
        # meet; never true for padding), and it is rare
        cross = ~small & ((o1 > 0) != (o2 > 0)) & ((o3 > 0) != (o4 > 0))
        if small.any():
            near = small & (
                (np.maximum(ax, bx) >= np.minimum(cx, dx))
                & (np.maximum(cx, dx) >= np.minimum(ax, bx))
                & (np.maximum(ay, by) >= np.minimum(cy, dy))
                & (np.maximum(cy, dy) >= np.minimum(ay, by))
            )
        else:
            near = small
        # crossing number of the first end (ray towards +x, half-open in y)
        straddle = (cy > ay) != (dy > ay)
        unsure_pip = straddle & (np.abs(o3) <= tol)
        flip = straddle & ((o3 > 0) == (dy > cy))
        # per-pair reductions over the width: each row's booleans as one unsigned word
        word = np.uint32 if self.width == 4 else np.uint64
        hit = cross.view(word)[:, 0] != 0
        unsure = (near | unsure_pip).view(word)[:, 0] != 0
        par = flip.view(word)[:, 0]
        if self.width == 8:
            par = par ^ (par >> np.uint64(32))
        par = par ^ (par >> word(16))
        par = par ^ (par >> word(8))
        odd = (par & word(1)) == 1
        certain_hit = hit | (~unsure & odd)
        return certain_hit, ~hit & unsure
