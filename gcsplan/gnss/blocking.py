"""Which grid points see a satellite: exact ray/prism blocking by wall-shadow rasterisation.

A building is a vertical prism (footprint F, base b, top H). The ray from a grid
point (q, z) toward a satellite at elevation el and horizontal direction h rises
``tan(el)`` metres per metre travelled horizontally. Coming from outside, it
enters the prism either through a wall that faces it (outward normal n with
n . h < 0) at a height in [b, H], or through the bottom face when z < b.

For one wall from a to a + w, the points whose ray crosses it lie in the
parallelogram ``q = a + alpha w - t h`` (alpha in [0, 1], t > 0 the horizontal
distance to the wall); the crossing height is ``z + t tan(el)``. So the blocking
test for all points and all levels at once is: rasterise each facing wall's
parallelogram (t up to ``(H - z_min) / tan(el)``) onto the grid rows, then keep
the candidates whose exact crossing height lies in [b, H]. Work grows with the
shadowed area, not with points x walls. Bottom faces (building parts on stilts,
bridges) are the footprint shifted by ``-(b - z) / tan(el) h``, rasterised with
shapely. The result is exact up to floating-point ties on walls and corners.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from ..scenario.model import Building
from .grid import Grid

__all__ = ["Walls", "inside_buildings", "shadow", "walls_of"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_EPS = 1e-9


@dataclass(frozen=True)
class Walls:
    """Every wall of every building: start ``a`` (E, 2), vector ``w`` (E, 2), base and top (E,).

    Rings are oriented so that the solid lies left of ``w``; the outward normal
    is then ``(w_y, -w_x) / |w|``. ``footprints``, ``bases`` and ``tops`` keep the
    buildings themselves (for bottom faces and inside tests).
    """

    a: FloatArray
    w: FloatArray
    base: FloatArray
    top: FloatArray
    footprints: tuple[Polygon, ...]
    bases: FloatArray
    tops: FloatArray

    def __len__(self) -> int:
        return len(self.base)


def _polygons(geom: Polygon | MultiPolygon) -> list[Polygon]:
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [geom] if isinstance(geom, Polygon) and not geom.is_empty else []


def walls_of(buildings: Sequence[Building]) -> Walls:
    """Collect the walls of all buildings with a top above their base."""
    starts, vecs, bases, tops = [], [], [], []
    feet: list[Polygon] = []
    b_list: list[float] = []
    t_list: list[float] = []
    for b in buildings:
        if b.height <= b.base:
            continue
        for poly in _polygons(b.footprint):
            poly = orient(poly, sign=1.0)
            feet.append(poly)
            b_list.append(float(b.base))
            t_list.append(float(b.height))
            for ring in [poly.exterior, *poly.interiors]:
                c = np.asarray(ring.coords, dtype=float)[:, :2]
                w = c[1:] - c[:-1]
                keep = np.hypot(w[:, 0], w[:, 1]) > 1e-9
                starts.append(c[:-1][keep])
                vecs.append(w[keep])
                bases.append(np.full(int(keep.sum()), float(b.base)))
                tops.append(np.full(int(keep.sum()), float(b.height)))
    if not starts:
        empty2, empty1 = np.zeros((0, 2)), np.zeros(0)
        return Walls(empty2, empty2, empty1, empty1, (), empty1, empty1)
    return Walls(
        a=np.concatenate(starts),
        w=np.concatenate(vecs),
        base=np.concatenate(bases),
        top=np.concatenate(tops),
        footprints=tuple(feet),
        bases=np.array(b_list),
        tops=np.array(t_list),
    )


def _expand(starts: NDArray[np.int64], counts: NDArray[np.int64]) -> tuple[NDArray[np.int64], ...]:
    """For ranges [start, start + count): (owner index, value) of every element."""
    counts = np.maximum(counts, 0)
    owner = np.repeat(np.arange(len(counts)), counts)
    offsets = np.cumsum(counts) - counts
    values = starts[owner] + (np.arange(int(counts.sum())) - offsets[owner])
    return owner, values


def _rasterise_quads(quads: FloatArray, grid: Grid) -> tuple[NDArray[np.int64], ...]:
    """Candidate (quad, row, column) triples for convex quads (Q, 4, 2): a superset of the
    grid points inside each quad (rows and columns widened by a hair, exact test later)."""
    d, x0, y0 = grid.spacing, grid.x[0], grid.y[0]
    ny, nx = len(grid.y), len(grid.x)
    ys = quads[..., 1]
    j0 = np.clip(np.ceil((ys.min(axis=1) - y0) / d - 1e-6), 0, ny).astype(np.int64)
    j1 = np.clip(np.floor((ys.max(axis=1) - y0) / d + 1e-6), -1, ny - 1).astype(np.int64)
    q_idx, rows = _expand(j0, j1 - j0 + 1)
    if rows.size == 0:
        return q_idx, rows, rows
    yr = y0 + rows * d
    p = quads[q_idx]  # (R, 4, 2)
    pn = np.roll(p, -1, axis=1)
    ya, yb = p[..., 1], pn[..., 1]
    dy = yb - ya
    lo, hi = np.minimum(ya, yb), np.maximum(ya, yb)
    tol = 1e-6 * d
    valid = (yr[:, None] >= lo - tol) & (yr[:, None] <= hi + tol) & (np.abs(dy) > 1e-12)
    frac = np.clip((yr[:, None] - ya) / np.where(valid, dy, 1.0), 0.0, 1.0)
    xs = p[..., 0] + frac * (pn[..., 0] - p[..., 0])
    xlo = np.where(valid, xs, np.inf).min(axis=1)
    xhi = np.where(valid, xs, -np.inf).max(axis=1)
    ok = np.isfinite(xlo)
    i0 = np.clip(np.ceil((xlo[ok] - x0) / d - 1e-6), 0, nx).astype(np.int64)
    i1 = np.clip(np.floor((xhi[ok] - x0) / d + 1e-6), -1, nx - 1).astype(np.int64)
    r_idx, cols = _expand(i0, i1 - i0 + 1)
    return q_idx[ok][r_idx], rows[ok][r_idx], cols


def shadow(grid: Grid, walls: Walls, direction: FloatArray) -> BoolArray:
    """Grid points whose ray toward ``direction`` (unit ENU, up > 0) a building blocks.

    Returns a boolean array ``(L, ny, nx)``. Points inside buildings are not
    treated specially here (see :func:`inside_buildings`).
    """
    n_l, _ny, nx = grid.shape
    out = np.zeros(grid.shape, dtype=bool)
    up = float(direction[2])
    horiz = float(np.hypot(direction[0], direction[1]))
    if len(walls) == 0 or up <= 0.0:
        return out
    if horiz < 1e-12:  # satellite at the zenith: only bottom faces can block
        _bottom_faces(grid, walls, direction, out)
        return out
    h = np.asarray(direction[:2], dtype=float) / horiz
    tan_el = up / horiz
    cot_el = horiz / up
    zmin, zmax = float(grid.levels[0]), float(grid.levels[-1])
    cross_wh = walls.w[:, 0] * h[1] - walls.w[:, 1] * h[0]
    t_hi = (walls.top - zmin) * cot_el
    t_lo = np.maximum(0.0, (walls.base - zmax) * cot_el)
    use = np.flatnonzero((cross_wh > _EPS) & (t_hi > t_lo))
    if use.size:
        a, w = walls.a[use], walls.w[use]
        lo, hi = (t_lo[use, None] * h)[:, None, :], (t_hi[use, None] * h)[:, None, :]
        corners = np.stack([a, a + w, a + w, a], axis=1)
        quads = corners - np.concatenate([lo, lo, hi, hi], axis=1)
        q_idx, rows, cols = _rasterise_quads(quads, grid)
        if q_idx.size:
            rx = grid.x[cols] - a[q_idx, 0]
            ry = grid.y[rows] - a[q_idx, 1]
            wx, wy = w[q_idx, 0], w[q_idx, 1]
            t = (rx * wy - ry * wx) / cross_wh[use][q_idx]
            alpha = ((rx + t * h[0]) * wx + (ry + t * h[1]) * wy) / (wx * wx + wy * wy)
            hit = (t > _EPS) & (alpha >= -_EPS) & (alpha <= 1.0 + _EPS)
            flat = rows * nx + cols
            base, top = walls.base[use][q_idx], walls.top[use][q_idx]
            for li, z in enumerate(grid.levels):
                height = z + t * tan_el
                sel = hit & (height >= base) & (height <= top)
                out.reshape(n_l, -1)[li, flat[sel]] = True
    _bottom_faces(grid, walls, direction, out)
    return out


def _bottom_faces(grid: Grid, walls: Walls, direction: FloatArray, out: BoolArray) -> None:
    """Mark points whose ray enters a raised building part through its bottom face."""
    raised = np.flatnonzero(walls.bases > grid.levels[0])
    if raised.size == 0:
        return
    up = float(direction[2])
    for k in raised:
        for li, z in enumerate(grid.levels):
            if z >= walls.bases[k]:
                continue
            shift = (walls.bases[k] - z) / up  # ray length to reach the base
            dx, dy = -direction[0] * shift, -direction[1] * shift
            poly = affinity.translate(walls.footprints[k], dx, dy)
            _mark_inside(grid, poly, out[li])


def _mark_inside(grid: Grid, poly: Polygon, target: BoolArray, boundary: bool = False) -> None:
    """Set ``target[j, i]`` where the point is inside ``poly`` (or on it, if ``boundary``)."""
    d = grid.spacing
    x0, y0, x1, y1 = poly.bounds
    i0 = max(int(np.ceil((x0 - grid.x[0]) / d - 1e-6)), 0)
    i1 = min(int(np.floor((x1 - grid.x[0]) / d + 1e-6)), len(grid.x) - 1)
    j0 = max(int(np.ceil((y0 - grid.y[0]) / d - 1e-6)), 0)
    j1 = min(int(np.floor((y1 - grid.y[0]) / d + 1e-6)), len(grid.y) - 1)
    if i1 < i0 or j1 < j0:
        return
    xx, yy = np.meshgrid(grid.x[i0 : i1 + 1], grid.y[j0 : j1 + 1])
    test = shapely.intersects_xy if boundary else shapely.contains_xy
    target[j0 : j1 + 1, i0 : i1 + 1] |= test(poly, xx, yy)


def inside_buildings(grid: Grid, walls: Walls) -> BoolArray:
    """Grid points inside (or on the boundary of) a building at their level, ``(L, ny, nx)``."""
    out = np.zeros(grid.shape, dtype=bool)
    for k, poly in enumerate(walls.footprints):
        levels = np.flatnonzero((grid.levels >= walls.bases[k]) & (grid.levels <= walls.tops[k]))
        if levels.size == 0:
            continue
        plane = np.zeros(grid.shape[1:], dtype=bool)
        _mark_inside(grid, poly, plane, boundary=True)
        out[levels] |= plane
    return out
