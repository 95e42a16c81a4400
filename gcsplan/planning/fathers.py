"""Father points of a challenging zone and the choice of its fathers (paper Section 4.2).

Candidate father points lie ``offset`` metres (3 m in the paper) outside each
*open* face of the zone prism, at the projection of the barycentre of the zone's
targets: a side face is open when that point and the line of sight from it to
the face are free of obstacles and other zones (a face against a building is
not); the top face is open unless something overhangs it. Several fathers on one
face get evenly spaced points along the face (``spacing`` apart). A father on a
side face hovers at its point for the son's whole time in the zone; a father on
the top face flies over the zone through its point.

Fathers are chosen by eq. 3: for every UAV but the son, the cheapest Euclidean
insertion of any candidate point into its route, plus Δv_c (the son's path
between the zone's targets); the r_c UAVs with the smallest cost become
fathers, subject to face capacity and to the zone order staying acyclic.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from .obstacles import ObstacleField

__all__ = [
    "FaceCandidate",
    "FatherChoice",
    "ZoneGeometry",
    "all_face_candidates",
    "choose_fathers",
    "face_candidates",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FaceCandidate:
    """An open face of a zone and its father points for 1, 2, ... fathers.

    ``points[q - 1]`` holds the ``q`` points (ENU m) used when ``q`` fathers share
    the face; it is shorter than r_c when spaced points would not be free.
    """

    zone: str
    face: str
    mode: str
    points: tuple[tuple[tuple[float, float, float], ...], ...]

    @property
    def capacity(self) -> int:
        """How many fathers this face can host."""
        return len(self.points)


@dataclass(frozen=True)
class FatherChoice:
    """One chosen father: UAV index, face, its point (table index) and insertion position."""

    uav: int
    face: FaceCandidate
    point: int
    position: int
    cost: float


def _sides(poly: Polygon) -> list[tuple[int, tuple[float, float], tuple[float, float]]]:
    """Faces of the footprint: (index, start, end) in plain floats (ENU m), collinear edges
    merged, CCW order."""
    ring = [(float(x), float(y)) for x, y in orient(poly, 1.0).exterior.coords[:-1]]
    n = len(ring)
    corners = []
    for k in range(n):
        (ax, ay), (bx, by), (cx, cy) = ring[k - 1], ring[k], ring[(k + 1) % n]
        cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
        if abs(cross) > 1e-6 * math.hypot(bx - ax, by - ay) * math.hypot(cx - bx, cy - by):
            corners.append(ring[k])
    out = []
    for k, a in enumerate(corners):
        b = corners[(k + 1) % len(corners)]
        if math.hypot(b[0] - a[0], b[1] - a[1]) >= 1.0:
            out.append((k, a, b))
    return out


@dataclass(frozen=True)
class ZoneGeometry:
    """What father placement needs of a zone: footprint (ENU m), floor and ceiling (m),
    the barycentre of its targets (ENU m) and r_c."""

    id: str
    footprint: Polygon
    floor: float
    ceiling: float
    barycentre: tuple[float, float, float]
    needed: int


def face_candidates(
    zone_id: str,
    footprint: Polygon,
    floor: float,
    ceiling: float,
    barycentre: Sequence[float],
    needed: int,
    field: ObstacleField,
    *,
    offset: float = 3.0,
    spacing: float = 5.0,
) -> list[FaceCandidate]:
    """Open faces of one zone with their father points (see the module docstring)."""
    zone = ZoneGeometry(zone_id, footprint, floor, ceiling,
                        tuple(float(c) for c in barycentre), needed)  # type: ignore[arg-type]
    return all_face_candidates([zone], field, offset=offset, spacing=spacing)[zone_id]


def all_face_candidates(
    zones: Sequence[ZoneGeometry],
    field: ObstacleField,
    *,
    offset: float = 3.0,
    spacing: float = 5.0,
) -> dict[str, list[FaceCandidate]]:
    """Open faces of several zones at once: one segment query for every line of sight,
    one point query for every father point of every face and father count."""
    # per face: zone, name, mode, centre (x, y, z), direction (x, y) along which several
    # fathers spread, the side's ends (None for the top) and r_c, all in plain floats
    faces: list[tuple[str, str, str, tuple[float, float, float], tuple[float, float],
                      tuple[float, float] | None, tuple[float, float] | None, int]] = []
    sight_a: list[tuple[float, float, float]] = []
    sight_b: list[tuple[float, float, float]] = []
    for zone in zones:
        bx, by, bz = (float(c) for c in zone.barycentre)
        z = min(max(bz, zone.floor), zone.ceiling)
        for k, p, q in _sides(zone.footprint):
            length = math.hypot(q[0] - p[0], q[1] - p[1])
            tx, ty = (q[0] - p[0]) / length, (q[1] - p[1]) / length
            nx, ny = ty, -tx  # outward for a CCW ring
            t = min(max((bx - p[0]) * tx + (by - p[1]) * ty, 0.1 * length), 0.9 * length)
            fx, fy = p[0] + t * tx, p[1] + t * ty
            centre = (fx + offset * nx, fy + offset * ny, z)
            faces.append((zone.id, f"side-{k}", "hover", centre, (tx, ty), p, q, zone.needed))
            sight_a.append(centre)
            sight_b.append((fx - 0.05 * nx, fy - 0.05 * ny, z))
        if bool(shapely.contains_xy(zone.footprint, bx, by)):  # Point.within
            top = (bx, by, zone.ceiling + offset)
            # several flyover fathers fly parallel tracks: spread them across the zone
            along = _long_axis(zone.footprint)
            across = (-float(along[1]), float(along[0]))
            faces.append((zone.id, "top", "flyover", top, across, None, None, zone.needed))
            sight_a.append((bx, by, zone.ceiling + 1e-3))
            sight_b.append(top)
    out: dict[str, list[FaceCandidate]] = {zone.id: [] for zone in zones}
    if not faces:
        return out
    # a line of sight is blocked by any prism but the zone it looks into
    si, ki = field.segment_hits(np.array(sight_a), np.array(sight_b))
    clear = np.ones(len(faces), dtype=bool)
    own = np.array([field.zone_ids[k] == faces[f][0] for f, k in zip(si, ki, strict=True)],
                   dtype=bool)
    clear[si[~own]] = False
    pts: list[tuple[float, float, float]] = []
    owner: list[int] = []
    count: list[int] = []
    footprints = {z.id: z.footprint for z in zones}
    shrunk: dict[str, object] = {}  # the footprints a metre in, for top faces only
    for f, (_, _, _, centre, (ux, uy), fa, fb, needed) in enumerate(faces):
        cx, cy, cz = centre
        if fa is not None and fb is not None:
            ddx, ddy = fb[0] - fa[0], fb[1] - fa[1]
            dd2 = ddx * ddx + ddy * ddy
        for c in range(1, max(needed, 1) + 1):
            offs = [(i - (c - 1) / 2.0) * spacing for i in range(c)]  # along the face, m
            xy = [(cx + o * ux, cy + o * uy) for o in offs]
            if fa is not None and fb is not None:
                if not all(0.0 <= ((x - fa[0]) * ddx + (y - fa[1]) * ddy) / dd2 <= 1.0
                           for x, y in xy):
                    break
            else:  # over the top: every point at least a metre inside the footprint
                zid = faces[f][0]
                inner = shrunk.get(zid)
                if inner is None:
                    inner = shrunk[zid] = footprints[zid].buffer(-1.0)
                if not bool(shapely.contains_xy(inner, [x for x, _ in xy],
                                                [y for _, y in xy]).all()):
                    break
            pts.extend((x, y, cz) for x, y in xy)
            owner += [f] * c
            count += [c] * c
    allp = np.array(pts, dtype=np.float64).reshape(-1, 3)
    free = ~field.inside(allp)
    owner_a, count_a = np.array(owner), np.array(count)
    for f, (zid, name, mode, _, _, _, _, needed) in enumerate(faces):
        if not clear[f]:
            continue
        groups = []
        for c in range(1, max(needed, 1) + 1):
            sel = (owner_a == f) & (count_a == c)
            if not sel.any() or not free[sel].all():
                break
            groups.append(tuple((float(x), float(y), float(zz)) for x, y, zz in allp[sel]))
        if groups:
            out[zid].append(FaceCandidate(zid, name, mode, tuple(groups)))
    return out


def _long_axis(poly: Polygon) -> FloatArray:
    rect = np.asarray(poly.minimum_rotated_rectangle.exterior.coords, dtype=float)[:3]
    e1, e2 = rect[1] - rect[0], rect[2] - rect[1]
    e = e1 if np.linalg.norm(e1) >= np.linalg.norm(e2) else e2
    n = float(np.linalg.norm(e))
    return e / n if n > 0 else np.array([1.0, 0.0])


def _lazy_counts(
    cands: Sequence[tuple[float, int, int, int, int]],
    crossings: Callable[[list[tuple[int, int, int]]], object] | None,
) -> list[int]:
    """Crossing counts of the options ``(cost, uav, face, position, point)``, -1 where an
    option need not be counted.

    Per (UAV, face) the best option is the crossing-free one of least cost (then position),
    else the least cost one: the cheapest option of each pair is counted first, and the
    others only for pairs whose cheapest one crosses.
    """
    if crossings is None or not cands:
        return [0] * len(cands)
    groups: dict[tuple[int, int], list[int]] = {}
    for i, (_, h, f, _, _) in enumerate(cands):
        groups.setdefault((h, f), []).append(i)
    if any(c[0] != c[0] for c in cands):  # a NaN cost: no order to rely on, count all
        firsts = list(range(len(cands)))
    else:
        for idx in groups.values():
            idx.sort(key=lambda i: (cands[i][0], cands[i][3]))
        firsts = [idx[0] for idx in groups.values()]

    def count(which: list[int]) -> None:
        got = crossings([(cands[i][1], cands[i][3], cands[i][4]) for i in which])
        for i, n in zip(which, np.asarray(got).tolist(), strict=True):
            out[i] = int(n)

    out = [-1] * len(cands)
    count(firsts)
    rest = [i for idx in groups.values() if out[idx[0]] != 0 for i in idx if out[i] < 0]
    if rest:
        count(rest)
    return out


def choose_fathers(
    routes: Sequence[Sequence[int]],
    points: FloatArray,
    gaps: Sequence[Sequence[int]],
    son: int,
    needed: int,
    faces: Sequence[FaceCandidate],
    face_points: Sequence[Sequence[Sequence[int]]],
    son_block_length: float,
    acyclic: Callable[[int, int], bool],
    crossings: Callable[[list[tuple[int, int, int]]], object] | None = None,
    crowded: Sequence[bool] | None = None,
) -> list[FatherChoice]:
    """The r_c fathers of a zone by eq. 3 (Euclidean insertion cost + Δv_c).

    Parameters
    ----------
    routes : per-UAV point sequences (indices into ``points``).
    points : (N, 3) ENU m, every table point.
    gaps : per UAV, the insertion positions allowed (outside son blocks).
    son : the son's UAV index (excluded).
    needed : r_c.
    faces, face_points : open faces and, per face and father count, the table
        indices of their points.
    son_block_length : Δv_c, metres.
    acyclic : ``(uav, position) -> bool``, whether inserting the zone there keeps the
        zone order acyclic.
    crossings : ``[(uav, position, point), ...] -> counts``, how many other paths the new
        legs of each option would cross; an option that crosses ranks after every one that
        does not.
    crowded : per face, whether its father points lie close to the son's own path in
        and out of the zone (the son would pass the hovering father); such faces rank
        after the others.

    Returns
    -------
    list of FatherChoice, best first; fewer than ``needed`` if not enough UAVs qualify.
    """
    cands: list[tuple[float, int, int, int, int]] = []  # (cost, uav, face, pos, point)
    for h, route in enumerate(routes):
        if h == son or not gaps[h]:
            continue
        r = np.asarray(route)
        g = np.asarray(gaps[h])
        ok = np.array([acyclic(h, int(k)) for k in g], dtype=bool)
        if not ok.any():
            continue
        g = g[ok]
        wa, wb = points[r[g - 1]], points[r[g]]
        base = np.linalg.norm(wb - wa, axis=1)
        for f in range(len(faces)):
            point = face_points[f][0][0]
            x = points[point]
            cost = np.linalg.norm(wb - x, axis=1) + np.linalg.norm(x - wa, axis=1) - base
            for k in range(g.size):
                cands.append((float(cost[k]) + son_block_length, h, f, int(g[k]), point))
    counts = _lazy_counts(cands, crossings)
    best: dict[tuple[int, int], tuple[int, float, int, int, int]] = {}
    busy = list(crowded) if crowded is not None else [False] * len(faces)
    for (cost, h, f, pos, _), n in zip(cands, counts, strict=True):
        if n < 0:
            continue  # not counted: it cannot beat its (UAV, face)'s best
        key = (min(n, 1) + 2 * int(busy[f]), cost, h, f, pos)
        if (h, f) not in best or key < best[(h, f)]:
            best[(h, f)] = key
    options = list(best.values())
    options.sort()
    chosen: list[tuple[int, float, int, int, int]] = []
    used: set[int] = set()
    load = [0] * len(faces)
    for opt in options:
        _, _, h, f, _ = opt
        if h in used or load[f] >= faces[f].capacity:
            continue
        chosen.append(opt)
        used.add(h)
        load[f] += 1
        if len(chosen) == needed:
            break
    out: list[FatherChoice] = []
    taken = [0] * len(faces)
    for _, cost, h, f, pos in chosen:
        pts = face_points[f][load[f] - 1]
        out.append(FatherChoice(h, faces[f], int(pts[taken[f]]), pos, cost))
        taken[f] += 1
    return out
