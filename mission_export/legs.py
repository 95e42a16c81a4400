"""Straight legs from a polynomial trajectory: where to place the pass-through points.

:func:`split_legs` places pass-through points on a trajectory so that every straight chord
between consecutive points stays within a tolerance of the polynomial. The speed model of a
multicopter flying those legs (:func:`leg_time`, :func:`speed_for_time`, :func:`corner_speed`)
lives in :mod:`mission_export.speed_model` and is re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from gcsplan.planning.model import Trajectory

from .speed_model import corner_speed, leg_time, speed_for_time

__all__ = [
    "corner_speed",
    "leg_time",
    "linspaces",
    "sample_spacing",
    "speed_for_time",
    "split_chords",
    "split_legs",
]

FloatArray = NDArray[np.float64]


def sample_spacing(tolerance: float) -> float:
    """Largest distance (m) between the trajectory samples used to check a chord.

    With samples this close, a chord that is within ``tolerance - spacing/2`` of every sample is
    within ``tolerance`` of the continuous polynomial.
    """
    return min(0.25, tolerance / 8.0)


def split_chords(
    trajectory: Trajectory, t0: float, t1: float, tolerance: float, speed_bound: float
) -> FloatArray:
    """Times in ``[t0, t1]`` (both included) whose chords follow the trajectory within tolerance.

    One leg of :func:`split_legs`; see there.
    """
    return split_legs(trajectory, [(t0, t1)], tolerance, speed_bound)[0]


def split_legs(
    trajectory: Trajectory,
    spans: Sequence[tuple[float, float]],
    tolerance: float,
    speed_bound: float,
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
    speed_bound : float
        An upper bound of the speed (m/s): the sample step never needs to be finer than it gives.

    Returns
    -------
    list of numpy.ndarray
        Per span, increasing times, first ``t0`` and last ``t1``.

    Notes
    -----
    Each span is sampled so that consecutive samples are at most :func:`sample_spacing` apart
    (the step is chosen from a coarse pass, then checked). Chords are split Douglas-Peucker
    style at the sample farthest from them until every sample is within ``tolerance -
    spacing/2``; all chords of all spans are refined together, breadth first, one vectorised
    pass per round. Because each chord's ends lie on the trajectory, the trajectory's
    projection onto the chord covers the whole chord, so the bound also holds from every chord
    point to the trajectory: the two-way (Hausdorff) distance is at most ``tolerance``.
    """
    spacing = sample_spacing(tolerance)
    counts = _sample_counts(trajectory, spans, spacing, speed_bound)
    while True:
        t = linspaces(spans, counts)
        p = trajectory.evaluate(t)
        ends = np.cumsum(counts)
        starts = ends - counts
        cols = (p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy())
        # The step norms as norm(diff(p), axis=1) adds the squares, (x + y) + z, by columns.
        dx, dy, dz = (np.diff(c) for c in cols)
        step = np.sqrt((dx * dx + dy * dy) + dz * dz)
        step[ends[:-1] - 1] = 0.0  # between two spans: not a sample step
        gaps = np.maximum.reduceat(np.r_[step, 0.0], starts)
        if np.all(gaps <= spacing * 1.0001):
            break
        counts = np.where(gaps > spacing, np.ceil((counts - 1) * gaps / spacing) + 1, counts)
        counts = counts.astype(int)
    limit = tolerance - 0.5 * float(gaps.max(initial=0.0))
    keep = np.unique(np.r_[starts, ends - 1])
    size = len(p) + 1
    # First on every 8th sample (cheap rounds while chords are long), then on all of them.
    for stride in (8, 1):
        active = np.arange(0, len(p), stride)
        while True:
            worst = _violations(cols, keep, limit, active)
            if len(worst) == 0:
                break
            # Only the chords just split can still be too far: recheck their samples only.
            c = np.searchsorted(keep, worst, side="right") - 1
            marks = np.bincount(keep[c], minlength=size) - np.bincount(
                keep[c + 1] + 1, minlength=size
            )
            inside = np.cumsum(marks[:-1]) > 0
            active = active[inside[active]]
            keep = np.union1d(keep, worst)
    return [t[keep[(keep >= a) & (keep < b)]] for a, b in zip(starts, ends, strict=True)]


def _sample_counts(
    trajectory: Trajectory, spans: Sequence[tuple[float, float]], spacing: float, bound: float
) -> np.ndarray:
    """Samples per span for a step of about ``spacing``, from a coarse pass every 0.5 s."""
    counts = np.empty(len(spans), dtype=int)
    for i, (t0, t1) in enumerate(spans):
        m = max(2, math.ceil((t1 - t0) / 0.5) + 1)
        counts[i] = m
    t = linspaces(spans, counts)
    p = trajectory.evaluate(t)
    ends = np.cumsum(counts)
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    step[ends[:-1] - 1] = 0.0
    coarse = np.maximum.reduceat(np.r_[step, 0.0], ends - counts)
    dt = np.array([(b - a) / (c - 1) for (a, b), c in zip(spans, counts, strict=True)])
    # The coarse step bounds the local speed; the margin covers its change between samples.
    fine = np.minimum(1.25 * coarse + 0.5 * dt, bound * dt)
    return np.maximum(2, np.ceil((counts - 1) * np.maximum(fine, 1e-9) / spacing) + 1).astype(int)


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
) -> np.ndarray:
    """For each chord between consecutive ``keep`` indices farther than ``limit`` from one of its
    samples ``idx``, the index of its farthest sample (vectorised over all chords).

    ``cols`` are the sample coordinates as three contiguous columns (x, y, z). The distance is
    the one from the sample ``q`` to its nearest chord point ``a + s (b - a)``, with the dot
    products summed as ``(x + z) + y`` and the squares as ``(x + y) + z``: the order numpy's
    ``einsum`` and ``norm`` use on rows of three on x86-64 (numpy 2), so that the chords
    chosen are the ones the row-wise form chose, at a fraction of the cost of gathering
    (N, 3) rows. (Elsewhere a last-bit difference can at most move a split point by one
    sample; every chord is still checked against the same limit.)
    """
    px, py, pz = cols
    seg = np.clip(np.searchsorted(keep, idx, side="right") - 1, 0, len(keep) - 2)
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
        return np.empty(0, dtype=int)
    # Farthest sample per violating chord: sort by (chord, distance) and take each chord's last.
    order = bad[np.lexsort((d[bad], seg[bad]))]
    last = np.r_[seg[order][1:] != seg[order][:-1], True]
    return idx[order[last]]
