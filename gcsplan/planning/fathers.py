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

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from .obstacles import ObstacleField

__all__ = ["FaceCandidate", "FatherChoice", "choose_fathers", "face_candidates"]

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


def _sides(poly: Polygon) -> list[tuple[int, FloatArray, FloatArray]]:
    """Faces of the footprint: (index, start, end), collinear edges merged, CCW order."""
    ring = np.asarray(orient(poly, 1.0).exterior.coords, dtype=float)[:-1, :2]
    n = ring.shape[0]
    keep = []
    for k in range(n):
        a, b, c = ring[k - 1], ring[k], ring[(k + 1) % n]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if abs(cross) > 1e-6 * np.linalg.norm(b - a) * np.linalg.norm(c - b):
            keep.append(k)
    corners = ring[keep]
    out = []
    for k in range(corners.shape[0]):
        a, b = corners[k], corners[(k + 1) % corners.shape[0]]
        if np.linalg.norm(b - a) >= 1.0:
            out.append((k, a, b))
    return out


def _free(field: ObstacleField, pts: FloatArray) -> bool:
    return not bool(field.inside(pts).any())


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
    """Open faces of a zone with their father points (see the module docstring)."""
    b = np.asarray(barycentre, dtype=float)
    z = float(np.clip(b[2], floor, ceiling))
    out: list[FaceCandidate] = []
    for k, p, q in _sides(footprint):
        d = q - p
        length = float(np.linalg.norm(d))
        tangent = d / length
        normal = np.array([tangent[1], -tangent[0]])  # outward for a CCW ring
        t = float(np.clip(np.dot(b[:2] - p, tangent), 0.1 * length, 0.9 * length))
        foot = p + t * tangent
        centre = foot + offset * normal
        inner = foot - 0.05 * normal
        sight = field.segments_clear(
            np.array([[centre[0], centre[1], z]]),
            np.array([[inner[0], inner[1], z]]),
            uav=-1,
            sons={zone_id: -1},
        )
        if not sight[0] or not _free(field, np.array([[centre[0], centre[1], z]])):
            continue
        pts = _spread(field, centre, tangent, z, needed, spacing, (p, q, normal, offset))
        if pts:
            out.append(FaceCandidate(zone_id, f"side-{k}", "hover", pts))
    # top face, flown over at ceiling + offset
    top = np.array([b[0], b[1], ceiling + offset])
    if footprint.contains(_pt(b)) and _free(field, top[None]):
        rise = field.segments_clear(np.array([[b[0], b[1], ceiling + 1e-3]]), top[None], uav=None)
        if rise[0]:
            axis = _long_axis(footprint)
            pts = _spread(field, top[:2], axis, top[2], needed, spacing, None)
            if pts:
                out.append(FaceCandidate(zone_id, "top", "flyover", pts))
    return out


def _pt(b: FloatArray):  # type: ignore[no-untyped-def]
    from shapely.geometry import Point

    return Point(float(b[0]), float(b[1]))


def _long_axis(poly: Polygon) -> FloatArray:
    rect = np.asarray(poly.minimum_rotated_rectangle.exterior.coords, dtype=float)[:3]
    e1, e2 = rect[1] - rect[0], rect[2] - rect[1]
    e = e1 if np.linalg.norm(e1) >= np.linalg.norm(e2) else e2
    n = float(np.linalg.norm(e))
    return e / n if n > 0 else np.array([1.0, 0.0])


def _spread(
    field: ObstacleField,
    centre: FloatArray,
    direction: FloatArray,
    z: float,
    needed: int,
    spacing: float,
    side: tuple[FloatArray, FloatArray, FloatArray, float] | None,
) -> tuple[tuple[tuple[float, float, float], ...], ...]:
    """Father points for 1..needed fathers sharing a face; stops at the first count not free."""
    groups = []
    for q in range(1, max(needed, 1) + 1):
        offs = (np.arange(q) - (q - 1) / 2.0) * spacing
        xy = centre[None, :] + offs[:, None] * direction[None, :]
        pts = np.c_[xy, np.full(q, z)]
        if side is not None:  # stay in front of the face
            p, qq, _normal, _off = side
            d = qq - p
            s = (xy - p) @ d / float(d @ d)
            if np.any((s < 0.0) | (s > 1.0)):
                break
        if not _free(field, pts):
            break
        groups.append(tuple((float(x), float(y), float(zz)) for x, y, zz in pts))
    return tuple(groups)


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
    crossings: Callable[[int, int, int], int] | None = None,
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
    crossings : ``(uav, position, point) -> int``, how many other paths the new legs
        would cross; a UAV's option that crosses ranks after every one that does not.

    Returns
    -------
    list of FatherChoice, best first; fewer than ``needed`` if not enough UAVs qualify.
    """
    options: list[tuple[int, float, int, int, int]] = []  # (crosses, cost, uav, face, pos)
    for h, route in enumerate(routes):
        if h == son or not gaps[h]:
            continue
        r = np.asarray(route)
        g = np.asarray(gaps[h])
        wa, wb = points[r[g - 1]], points[r[g]]
        base = np.linalg.norm(wb - wa, axis=1)
        for f in range(len(faces)):
            point = face_points[f][0][0]
            x = points[point]
            cost = np.linalg.norm(wb - x, axis=1) + np.linalg.norm(x - wa, axis=1) - base
            best: tuple[int, float, int, int, int] | None = None
            for k in np.argsort(cost, kind="stable"):
                pos = int(g[k])
                if not acyclic(h, pos):
                    continue
                n = crossings(h, pos, point) if crossings is not None else 0
                cand = (min(n, 1), float(cost[k]) + son_block_length, h, f, pos)
                if best is None or cand < best:
                    best = cand
                if n == 0:
                    break
            if best is not None:
                options.append(best)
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
