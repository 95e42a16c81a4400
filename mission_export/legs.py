"""Straight legs from a polynomial trajectory: where to place the pass-through points.

:func:`split_legs` places pass-through points on a trajectory so that every straight chord
between consecutive points stays within a tolerance of the polynomial. The speed model of a
multicopter flying those legs (:func:`leg_time`, :func:`speed_for_time`, :func:`corner_speed`)
lives in :mod:`mission_export.speed_model` and is re-exported here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from gcsplan.planning.model import Trajectory

from .poly_bounds import acceleration_bounds
from .speed_model import corner_speed, leg_time, speed_for_time

__all__ = [
    "corner_speed",
    "deviation_allowance",
    "leg_time",
    "linspaces",
    "speed_for_time",
    "split_chords",
    "split_legs",
]

FloatArray = NDArray[np.float64]


def deviation_allowance(tolerance: float) -> float:
    """How far (m) the polynomial may stray from the straight line between two chord samples.

    Samples are placed so that the curve between consecutive ones is within this distance of
    their connecting segment; a chord within ``tolerance`` minus this of every sample is then
    within ``tolerance`` of the continuous polynomial.
    """
    return min(0.125, tolerance / 16.0)


def split_chords(trajectory: Trajectory, t0: float, t1: float, tolerance: float) -> FloatArray:
    """Times in ``[t0, t1]`` (both included) whose chords follow the trajectory within tolerance.

    One leg of :func:`split_legs`; see there.
    """
    return split_legs(trajectory, [(t0, t1)], tolerance)[0]


def split_legs(
    trajectory: Trajectory, spans: Sequence[tuple[float, float]], tolerance: float
) -> list[FloatArray]:
    """For each time span, the times whose straight chords follow the trajectory within tolerance.

    Parameters
    ----------
    trajectory : Trajectory
        The planned trajectory (ENU metres, seconds from mission start).
    spans : sequence of (t0, t1)
        The legs between points that must be kept (seconds); each is split on its own.
    tolerance : float
        Largest distance (m) between a chord and the polynomial.

    Returns
    -------
    list of numpy.ndarray
        Per span, increasing times, first ``t0`` and last ``t1``.

    Notes
    -----
    Each span is sampled at every segment boundary inside it and, within a segment whose
    acceleration is bounded by ``A`` (:func:`~mission_export.poly_bounds.acceleration_bounds`),
    every ``dt = sqrt(8 delta / A)`` seconds, ``delta`` the :func:`deviation_allowance`: the
    curve between two consecutive samples is within ``A dt**2 / 8 <= delta`` of the segment
    joining them, and the distance to a chord is convex along that segment, so a chord within
    ``tolerance - delta`` of every sample is within ``tolerance`` of the whole curve. Chords
    are split Douglas-Peucker style at the sample farthest from them until that holds; all
    chords of all spans are refined together, breadth first, one vectorised pass per round.
    Because each chord's ends lie on the trajectory, the trajectory's projection onto the
    chord covers the whole chord, so the bound also holds from every chord point to the
    trajectory: the two-way (Hausdorff) distance is at most ``tolerance``.
    """
    delta = deviation_allowance(tolerance)
    t, starts, ends = _chord_samples(trajectory, spans, delta)
    p = trajectory.evaluate(t)
    cols = (p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy())
    limit = tolerance - delta
    keep = np.unique(np.r_[starts, ends - 1])
    active = np.arange(len(p))
    while True:
        worst, chord, seg = _violations(cols, keep, limit, active)
        if len(worst) == 0:
            break
        # Only the chords just split can still be too far: recheck their samples only (a
        # sample on a kept point is 0 from its chords and never chosen, wherever it counts).
        split = np.zeros(len(keep), dtype=bool)
        split[chord] = True
        active = active[split[seg]]
        # One new point inside each split chord, in chord order: keep stays sorted.
        keep = np.insert(keep, chord + 1, worst)
    # (keep is sorted: each span's kept samples are one slice of it)
    cut = np.searchsorted(keep, np.r_[starts, ends]).reshape(2, -1).T.tolist()
    return [t[keep[a:b]] for a, b in cut]


def _chord_samples(
    trajectory: Trajectory, spans: Sequence[tuple[float, float]], delta: float
) -> tuple[FloatArray, np.ndarray, np.ndarray]:
    """The sample times of :func:`split_legs` (see there), all spans concatenated, and the first
    and one-past-last sample index of each span."""
    knots = trajectory.knots
    n_seg = len(knots) - 1
    t0 = np.array([a for a, _ in spans], dtype=float)
    t1 = np.array([b for _, b in spans], dtype=float)
    lo = np.searchsorted(knots, t0, side="right")  # first knot after t0
    hi = np.maximum(np.searchsorted(knots, t1, side="left"), lo)  # first knot at or after t1
    pieces = hi - lo + 1  # each span cut at the knots strictly inside it
    owner = np.repeat(np.arange(len(spans)), pieces)
    j = np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    first, last = j == 0, j == pieces[owner] - 1
    at = np.clip(lo[owner] + j - 1, 0, n_seg)
    a = np.where(first, t0[owner], knots[at])
    b = np.where(last, t1[owner], knots[np.minimum(at + 1, n_seg)])
    seg = np.clip(lo[owner] + j - 1, 0, n_seg - 1)
    accel = acceleration_bounds(trajectory)[seg]
    with np.errstate(divide="ignore"):
        dt = np.sqrt(8.0 * delta / accel)  # inf where the segment is a straight line
    counts = np.maximum(2, np.ceil((b - a) / dt) + 1).astype(int)
    t = linspaces(list(zip(a.tolist(), b.tolist(), strict=True)), counts)
    # A piece's first sample repeats its predecessor's last, except in a span's first piece.
    piece_end = np.cumsum(counts)
    drop = (piece_end - counts)[~first]
    t = np.delete(t, drop)
    per_span = np.bincount(owner, weights=counts, minlength=len(spans)).astype(int) - (pieces - 1)
    span_end = np.cumsum(per_span)
    return t, span_end - per_span, span_end


def linspaces(spans: Sequence[tuple[float, float]], counts: np.ndarray) -> FloatArray:
    """``np.linspace(t0, t1, c)`` of every span, concatenated, computed for all spans at once.

    The arithmetic is linspace's own (``i * ((t1 - t0) / (c - 1)) + t0``, the last sample set
    to ``t1``), so the times are exactly the ones it gives; every count must be >= 2.
    """
    ends = np.cumsum(counts)
    starts = ends - counts
    t0 = np.array([a for a, _ in spans], dtype=float)
    t1 = np.array([b for _, b in spans], dtype=float)
    step = (t1 - t0) / (counts - 1)
    i = (np.arange(int(ends[-1]) if len(ends) else 0) - np.repeat(starts, counts)).astype(float)
    # (linspace divides by the count first where the step underflows to 0: for spans of time
    # that happens only when t0 == t1, where both give t0.)
    step_i = i * np.repeat(step, counts)
    t = step_i + np.repeat(t0, counts)
    t[ends - 1] = t1
    return t


def _violations(
    cols: tuple[FloatArray, FloatArray, FloatArray],
    keep: np.ndarray,
    limit: float,
    idx: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each chord between consecutive ``keep`` indices farther than ``limit`` from one of its
    samples ``idx``, the index of its farthest sample (vectorised over all chords), in chord
    order; also those chords (their index in ``keep``) and every sample's chord.

    ``idx`` must be increasing (each chord's samples are then one run of it). ``cols`` are the
    sample coordinates as three contiguous columns (x, y, z). The distance is
    the one from the sample ``q`` to its nearest chord point ``a + s (b - a)``, with the dot
    products summed as ``(x + z) + y`` and the squares as ``(x + y) + z``: the order numpy's
    ``einsum`` and ``norm`` use on rows of three on x86-64 (numpy 2), so that the chords
    chosen are the ones the row-wise form chose, at a fraction of the cost of gathering
    (N, 3) rows. (Elsewhere a last-bit difference can at most move a split point by one
    sample; every chord is still checked against the same limit.)
    """
    px, py, pz = cols
    seg = np.searchsorted(keep, idx, side="right")
    seg -= 1
    np.maximum(seg, 0, out=seg)
    np.minimum(seg, len(keep) - 2, out=seg)
    # Per chord first (far fewer than samples), then gathered per sample.
    ia, ib = keep[:-1], keep[1:]
    cax, cay, caz = px[ia], py[ia], pz[ia]
    cbx, cby, cbz = px[ib] - cax, py[ib] - cay, pz[ib] - caz
    cden = (cbx * cbx + cbz * cbz) + cby * cby
    cden = np.where(cden > 0, cden, 1.0)
    ax, ay, az = cax.take(seg), cay.take(seg), caz.take(seg)
    abx, aby, abz = cbx.take(seg), cby.take(seg), cbz.take(seg)
    qx, qy, qz = px.take(idx), py.take(idx), pz.take(idx)
    dot = ((qx - ax) * abx + (qz - az) * abz) + (qy - ay) * aby
    s = np.clip(dot / cden.take(seg), 0.0, 1.0)
    dx, dy, dz = qx - (ax + s * abx), qy - (ay + s * aby), qz - (az + s * abz)
    d = np.sqrt((dx * dx + dy * dy) + dz * dz)
    bad = np.flatnonzero(d > limit)
    if len(bad) == 0:
        return np.empty(0, dtype=int), np.empty(0, dtype=int), seg
    # Farthest sample per violating chord (the last of equals, as a stable sort by (chord,
    # distance) would give): the samples are in time order, so each chord's are one run.
    chord = seg.take(bad)
    far = d.take(bad)
    run = np.flatnonzero(np.r_[True, chord[1:] != chord[:-1]])
    top = np.maximum.reduceat(far, run)
    size = np.diff(np.r_[run, len(bad)])
    at = np.where(far == np.repeat(top, size), np.arange(len(bad)), -1)
    pick = bad.take(np.maximum.reduceat(at, run))
    return idx.take(pick), seg.take(pick), seg
