"""Measurements on a sampled track: when it is inside a region, when it comes near a point.

The track is known only at its samples; between two samples the vehicle is taken to move in a
straight line at constant speed. Region membership is a signed function of position (negative
inside, zero on the boundary, positive outside); each boundary crossing is located on the
straight path between the two samples around it by bisection, so the crossing times do not
depend on where the samples happen to fall.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

__all__ = [
    "Interval",
    "first_approach",
    "inside_intervals",
    "matching",
    "prism_signed",
    "ring_signed",
]

FloatArray = NDArray[np.float64]
Interval = tuple[float, float]


def ring_signed(footprint: Polygon, xy: FloatArray) -> FloatArray:
    """Signed horizontal distance (m) of points (N, 2) to a footprint: negative inside."""
    if xy.shape[0] == 0:
        return np.zeros(0)
    pts = shapely.points(xy[:, 0], xy[:, 1])
    d = shapely.distance(footprint.boundary, pts)
    inside = shapely.contains_xy(footprint, xy[:, 0], xy[:, 1])
    return np.where(inside, -d, d)


def prism_signed(footprint: Polygon, floor: float, ceiling: float, p: FloatArray) -> FloatArray:
    """Signed distance-like function of points (N, 3) to a vertical prism: negative inside.

    ``max(horizontal signed distance, floor - z, z - ceiling)``: exact inside, a lower bound
    outside, zero exactly on the prism's boundary (which is what crossing times need).
    """
    sd = ring_signed(footprint, p[:, :2])
    return np.maximum.reduce([sd, floor - p[:, 2], p[:, 2] - ceiling])


def inside_intervals(
    t: FloatArray,
    p: FloatArray,
    signed: Callable[[FloatArray], FloatArray],
    iterations: int = 40,
) -> list[Interval]:
    """Time intervals where the track is inside a region (``signed(points) < 0``).

    Each crossing is found on the straight path between the two samples around it by
    bisection on ``signed`` (``iterations`` halvings, all crossings at once), so it is exact
    for a vehicle moving in a straight line between samples whatever the shape of the region.
    A track that starts (ends) inside gives an interval starting (ending) at its first (last)
    sample time.
    """
    if t.shape[0] == 0:
        return []
    inside = signed(p) < 0
    change = np.flatnonzero(inside[1:] != inside[:-1])
    lo = np.zeros(change.size)
    hi = np.ones(change.size)
    a, b = p[change], p[change + 1]
    was_inside = inside[change]
    for _ in range(iterations if change.size else 0):
        mid = 0.5 * (lo + hi)
        now_inside = signed(a + mid[:, None] * (b - a)) < 0
        same = now_inside == was_inside
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    tc = t[change] + 0.5 * (lo + hi) * (t[change + 1] - t[change])
    edges = [float(x) for x in tc]
    if inside[0]:
        edges.insert(0, float(t[0]))
    if inside[-1]:
        edges.append(float(t[-1]))
    return [(edges[i], edges[i + 1]) for i in range(0, len(edges) - 1, 2)]


def matching(intervals: list[Interval], lo: float, hi: float, slack: float) -> Interval | None:
    """The span of the intervals that overlap ``[lo - slack, hi + slack]``, or None."""
    hits = [(a, b) for a, b in intervals if b >= lo - slack and a <= hi + slack]
    if not hits:
        return None
    return (min(a for a, _ in hits), max(b for _, b in hits))


def first_approach(
    t: FloatArray, p: FloatArray, centre: FloatArray, radius: float, after: float
) -> tuple[float | None, float]:
    """When the track first comes within ``radius`` of ``centre`` after time ``after``.

    Returns ``(time, miss)``: the interpolated time at which the straight path between two
    samples first reaches the sphere (None if it never does after ``after``), and the closest
    distance (m) of that approach (of the whole track after ``after`` when there is none).
    """
    keep = t >= after
    if np.count_nonzero(keep) < 1:
        return None, float("inf")
    tt, pp = t[keep], p[keep]
    if tt.shape[0] == 1:
        d = float(np.linalg.norm(pp[0] - centre))
        return (float(tt[0]) if d <= radius else None), d
    a, b = pp[:-1], pp[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    s = np.clip(
        np.einsum("ij,ij->i", centre - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0
    )
    closest = np.linalg.norm(a + s[:, None] * ab - centre, axis=1)
    near = np.flatnonzero(closest <= radius)
    if near.size == 0:
        return None, float(closest.min())
    k = int(near[0])
    # Smallest s in [0, 1] with |a + s ab - c| = radius (the segment's entry into the sphere).
    w = a[k] - centre
    qa, qb, qc = float(length2[k]), 2.0 * float(w @ ab[k]), float(w @ w) - radius * radius
    if qc <= 0 or qa == 0:
        s_in = 0.0
    else:
        s_in = (-qb - np.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
    when = float(tt[k] + np.clip(s_in, 0.0, 1.0) * (tt[k + 1] - tt[k]))
    run_end = k
    while run_end + 1 < closest.size and closest[run_end + 1] <= radius:
        run_end += 1
    return when, float(closest[k : run_end + 1].min())
