"""Keep hovering fathers off the ways of their son and of each other.

The paper puts a father point at the projection of the barycentre of the zone's
targets onto a face: exactly where a son flying straight at its targets crosses
that face. A father hovering there would have its son pass within a metre of it
(or through it) at the very moment it arrives; likewise a father whose way to
its own point runs past the point where another father of the zone already
hovers. Once the routes are final, each father point that lies closer than
``clearance`` (3D, default two safety margins or two separations) to its son's
path from the waypoint before the zone to the one after it, or to another
father's way to and from its point, slides along its face (a top point across
the zone) to the nearest position that keeps that clearance, stays in front of
the face, is free of obstacles, keeps ``spacing`` from the zone's other fathers
and does not make the father's path cross another route; if its own face has no
such position, the father may move to another open face of the zone (a top
point flies over). If no position keeps the clearance, the farthest admissible
one is taken. The new point gets its paths on the edge table
(:meth:`~gcsplan.planning.edges.EdgeTable.add_points`). Two fathers of one face
whose ways pass each other's points may also swap their points
(:func:`swap_crowding_fathers`).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from .obstacles import ObstacleField
from .routes import FatherSlot, PointInfo, Routes, _point_polyline_distances

__all__ = ["settle_fathers", "swap_crowding_fathers"]

FloatArray = NDArray[np.float64]


def _son_path(routes: Routes, zone: str) -> FloatArray | None:
    son = routes.sons.get(zone)
    if son is None:
        return None
    r = routes.routes[son]
    idx = [i for i, w in enumerate(r) if routes.block_zone(w) == zone]
    if not idx:
        return None
    return routes.path_of(r[idx[0] - 1 : idx[-1] + 2])


def _face_axis(footprint: Polygon, point: FloatArray, face: str) -> tuple[FloatArray, float, float]:
    """Unit direction along the face and the admissible offset range (m) from ``point``."""
    if face == "top":  # across the zone: flyover fathers keep parallel tracks
        rect = np.asarray(footprint.minimum_rotated_rectangle.exterior.coords, dtype=float)[:3]
        e1, e2 = rect[1] - rect[0], rect[2] - rect[1]
        e = e2 if np.linalg.norm(e1) >= np.linalg.norm(e2) else e1
        axis = e / max(float(np.linalg.norm(e)), 1e-12)
        c = np.asarray(footprint.exterior.coords, dtype=float)[:, :2]
        s = (c - point[:2]) @ axis
        return axis, float(s.min()), float(s.max())
    ring = np.asarray(footprint.exterior.coords, dtype=float)[:, :2]
    best: tuple[float, FloatArray, float, float] | None = None
    for a, b in itertools.pairwise(ring):
        d = b - a
        length = float(np.linalg.norm(d))
        if length < 1e-9:
            continue
        t = d / length
        along = float((point[:2] - a) @ t)
        off = abs(float((point[:2] - a) @ np.array([t[1], -t[0]])))
        if -1e-6 <= along <= length + 1e-6 and (best is None or off < best[0]):
            best = (off, t, -along, length - along)
    if best is None:
        return np.array([1.0, 0.0]), 0.0, 0.0
    return best[1], best[2], best[3]


def _slides(
    routes: Routes,
    field: ObstacleField,
    footprint: Polygon,
    point: FloatArray,
    face: str,
    others: FloatArray,
    spacing: float,
    step: float,
) -> FloatArray:
    """Free positions along a face (or over the top) keeping ``spacing`` from ``others``."""
    axis, lo, hi = _face_axis(footprint, point, face)
    margin = 0.5 if face != "top" else 0.0
    offs = np.arange(lo + margin, hi - margin + 1e-9, step)
    if offs.size == 0:
        return np.zeros((0, 3))
    cand = point[None, :] + offs[:, None] * np.r_[axis, 0.0][None, :]
    keep = ~field.inside(cand)
    if face == "top":  # over the zone, at least a metre in from its edge
        keep &= shapely.contains_xy(footprint.buffer(-1.0), cand[:, 0], cand[:, 1])
    if others.size:
        keep &= np.linalg.norm(cand[:, None] - others[None], axis=2).min(axis=1) >= spacing
    return np.asarray(cand[keep])


def settle_fathers(
    routes: Routes,
    zones: Mapping[str, tuple[Polygon, float, float]],
    field: ObstacleField,
    clearance: float,
    spacing: float,
    faces: Mapping[str, Sequence[tuple[str, str, tuple[float, float, float]]]] | None = None,
    step: float = 0.5,
) -> int:
    """Move father points that crowd their son's path (see the module docstring).

    ``zones`` maps zone id to (footprint, floor, ceiling); ``faces`` the zone's open
    faces as (face, mode, centre point) — when the father's own face has no room, it
    may move to another. Returns how many father points moved; ``routes`` and
    ``routes.fathers`` are updated in place.
    """
    moved = 0
    for zone, slots in list(routes.fathers.items()):
        son_path = _son_path(routes, zone)
        if son_path is None or son_path.shape[0] < 2:
            continue
        footprint = zones[zone][0]
        for k in range(len(slots)):
            h, slot = slots[k]
            p = routes.table.points[slot.point]
            # the son's way in and out, and the other fathers' ways to and from their points
            ways = [son_path] + [_way(routes, g, s.point) for g, s in slots if g != h]
            if float(_point_polyline_distances(p[None, :], ways).min()) >= clearance:
                continue
            others = np.array(
                [routes.table.points[s.point] for _, s in slots if s.point != slot.point]
            ).reshape(-1, 3)
            options: list[tuple[FloatArray, str, str]] = []
            same = _slides(routes, field, footprint, p, slot.face, others, spacing, step)
            options += [(c, slot.face, slot.mode) for c in same]
            for name, mode, centre in (faces or {}).get(zone, ()):
                if name == slot.face:
                    continue
                c0 = np.asarray(centre, dtype=float)
                alt = _slides(routes, field, footprint, c0, name, others, spacing, step)
                options += [(c, name, mode) for c in alt]
            if not options:
                continue
            pts = np.array([o[0] for o in options])
            dist = _point_polyline_distances(pts, ways).min(axis=1)
            r = routes.routes[h]
            pos = r.index(slot.point)
            a, b = routes.table.points[r[pos - 1]], routes.table.points[r[pos + 1]]
            detour = np.linalg.norm(pts - a, axis=1) + np.linalg.norm(pts - b, axis=1)
            ok = dist >= clearance
            order = np.lexsort((detour, ~ok)) if ok.any() else np.argsort(-dist)
            picks: list[tuple[FloatArray, str, str]] = []
            per_face: dict[str, int] = {}
            for i in order:  # the best few of every face, so one blocked face is not all
                name = options[i][1]
                if per_face.get(name, 0) < 3 and (ok[i] or not ok.any()):
                    per_face[name] = per_face.get(name, 0) + 1
                    picks.append(options[i])
                if len(picks) >= 12:
                    break
            new = _try_points(routes, h, slot, picks, zone)
            if new is not None:
                slots[k] = (h, new)
                moved += 1
    return moved


def _try_points(
    routes: Routes, h: int, slot: FatherSlot, picks: list[tuple[FloatArray, str, str]], zone: str
) -> FatherSlot | None:
    """Replace the father point by the first pick whose new legs cross nothing more."""
    table = routes.table
    route = routes.routes[h]
    pos = route.index(slot.point)
    prev, nxt = route[pos - 1], route[pos + 1]
    before = routes.crossings([(prev, slot.point), (slot.point, nxt)], h)
    for start in range(0, len(picks), 2):  # small batches: the first pick usually does
        batch = picks[start : start + 2]
        idx = table.add_points(np.array([c for c, _, _ in batch]), partners=[0, prev, nxt],
                               via=[False] * len(batch))
        routes.info.extend(PointInfo("father", zone, routes.info[slot.point].label) for _ in idx)
        for q, (_, face, mode) in zip(idx.tolist(), batch, strict=True):
            if not (np.isfinite(table.lengths[prev, q]) and np.isfinite(table.lengths[q, nxt])):
                continue
            if routes.crossings([(prev, q), (q, nxt)], h) > before:
                continue
            routes.set_route(h, [*route[:pos], q, *route[pos + 1 :]])
            new = FatherSlot(q, face, mode)
            routes.fathers[zone] = [(g, new if s.point == slot.point else s)
                                    for g, s in routes.fathers[zone]]
            return new
    return None


def _way(routes: Routes, h: int, point: int) -> FloatArray:
    """UAV ``h``'s polyline from the point before its father point to the one after it."""
    r = routes.routes[h]
    pos = r.index(point)
    return routes.path_of(r[pos - 1 : pos + 2])


def _passes(routes: Routes, h: int, point: int, others: FloatArray) -> float:
    """Closest distance (m) of UAV ``h``'s way to and from its father point to ``others``."""
    if others.shape[0] == 0:
        return np.inf
    return float(_point_polyline_distances(others, [_way(routes, h, point)]).min())


def swap_crowding_fathers(routes: Routes, clearance: float) -> int:
    """Swap the points of two fathers of one face where one flies past the other's point.

    Fathers sharing a face get evenly spaced points; a father that comes from (or
    leaves toward) the far side of the face flies past the point where another
    father hovers at that moment. Where a father's way to or from its point
    passes another father's point closer than ``clearance`` (m), and swapping the
    two points (same face and mode) keeps both ways farther from the other points
    without crossing more paths, the two swap. Returns how many pairs swapped.
    """
    swapped = 0
    for zone, slots in list(routes.fathers.items()):
        for a, b in itertools.combinations(range(len(slots)), 2):
            (ha, sa), (hb, sb) = slots[a], slots[b]
            if sa.face != sb.face or sa.mode != sb.mode or ha == hb:
                continue
            pa, pb = routes.table.points[sa.point], routes.table.points[sb.point]
            now = min(
                _passes(routes, ha, sa.point, pb[None]), _passes(routes, hb, sb.point, pa[None])
            )
            if now >= clearance:
                continue
            ra, rb = routes.routes[ha], routes.routes[hb]
            before = routes.crossings(_legs(ra, sa.point), ha) + routes.crossings(
                _legs(rb, sb.point), hb
            )
            new_a = [sb.point if w == sa.point else w for w in ra]
            new_b = [sa.point if w == sb.point else w for w in rb]
            routes.set_route(ha, new_a)
            routes.set_route(hb, new_b)
            after = min(
                _passes(routes, ha, sb.point, pa[None]), _passes(routes, hb, sa.point, pb[None])
            )
            crosses = routes.crossings(_legs(new_a, sb.point), ha) + routes.crossings(
                _legs(new_b, sa.point), hb
            )
            if after > now and crosses <= before:
                slots[a] = (ha, FatherSlot(sb.point, sb.face, sb.mode))
                slots[b] = (hb, FatherSlot(sa.point, sa.face, sa.mode))
                routes.fathers[zone] = slots
                swapped += 1
            else:
                routes.set_route(ha, ra)
                routes.set_route(hb, rb)
    return swapped


def _legs(route: Sequence[int], point: int) -> list[tuple[int, int]]:
    pos = list(route).index(point)
    return [(route[pos - 1], point), (point, route[pos + 1])]
