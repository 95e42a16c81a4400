"""Smallest distance between any two UAVs over the mission, from their trajectories.

Every trajectory is sampled on one common clock (step <= 0.1 s by default, from
the mission start to the last landing; before take-off and after landing a UAV
sits at its first or last point). The closest sampled approach of each pair is
then refined on finer and finer grids around it, so the reported minimum is the
true one to well under a millimetre even between samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .model import Trajectory

__all__ = ["PairSeparation", "pair_separations"]

_CHUNK = 4_000_000
"""Largest number of (pair, time) distances computed at once (memory bound)."""


@dataclass(frozen=True)
class PairSeparation:
    """Closest approach of two UAVs: ids, distance (m) and when (s from mission start)."""

    uav_a: int
    uav_b: int
    distance: float
    time: float


def pair_separations(
    ids: Sequence[int],
    trajectories: Sequence[Trajectory],
    step: float = 0.1,
    refine_below: float = 0.0,
    sampled: tuple[np.ndarray, np.ndarray] | None = None,
) -> list[PairSeparation]:
    """Closest approach of every pair of UAVs, sorted from closest to farthest.

    Parameters
    ----------
    ids : sequence of int
        UAV ids, one per trajectory.
    trajectories : sequence of Trajectory
        ENU metres, seconds from mission start.
    step : float
        Sampling step, s (> 0).
    refine_below : float
        Pairs whose sampled closest approach is below this (m), and every pair that
        could hold the overall minimum, are refined around their closest sample
        (grids of ``step / 50``, then 50 times finer twice); the others keep their
        sampled value.
    sampled : (times (T,), positions (U, T, 3)), optional
        The trajectories already sampled on a clock of at most ``step`` from the
        mission start to (at least) the last landing; used instead of sampling again.
    """
    if step <= 0:
        raise ValueError(f"step: expected > 0 s, got {step!r}")
    n = len(trajectories)
    if n < 2:
        return []
    t0 = min(0.0, *(tr.start_time for tr in trajectories))
    t1 = max(tr.end_time for tr in trajectories)
    if sampled is not None:
        t, pos = sampled
        t0, t1 = float(t[0]), float(t[-1])
        n_t = t.size
    else:
        n_t = max(2, int(np.ceil((t1 - t0) / step)) + 1)
        t = np.linspace(t0, t1, n_t)
        pos = np.stack([tr.evaluate(t) for tr in trajectories])  # (U, T, 3)
    dt = float(t[1] - t[0])
    steps = np.diff(pos, axis=1)
    # two UAVs close in by at most this between samples
    slack = 2.0 * math.sqrt(float(np.max(np.einsum("utk,utk->ut", steps, steps))))
    ia, ib = np.triu_indices(n, k=1)
    best_d = np.empty(ia.size)
    best_k = np.empty(ia.size, dtype=np.intp)
    per = max(1, _CHUNK // n_t)
    for lo in range(0, ia.size, per):
        sl = slice(lo, lo + per)
        diff = pos[ia[sl]] - pos[ib[sl]]
        d2 = np.einsum("ptk,ptk->pt", diff, diff)
        k = np.argmin(d2, axis=1)
        best_k[sl] = k
        best_d[sl] = np.sqrt(d2[np.arange(k.size), k])
    refine = (best_d <= best_d.min() + slack) | (best_d < refine_below)
    best_t = t[best_k]
    offsets = np.arange(-50, 51) / 50.0
    for p in np.flatnonzero(refine):
        a, b = ia[p], ib[p]
        width = dt
        for _ in range(3):  # zoom in 50-fold per round around the closest time found
            tf = np.clip(best_t[p] + offsets * width, t0, t1)
            d = np.linalg.norm(trajectories[a].evaluate(tf) - trajectories[b].evaluate(tf), axis=1)
            j = int(np.argmin(d))
            if d[j] < best_d[p]:
                best_d[p], best_t[p] = d[j], tf[j]
            width /= 50.0
    out = [
        PairSeparation(int(ids[int(a)]), int(ids[int(b)]), float(d), float(tt))
        for a, b, d, tt in zip(ia, ib, best_d, best_t, strict=True)
    ]
    out.sort(key=lambda s: s.distance)
    return out
