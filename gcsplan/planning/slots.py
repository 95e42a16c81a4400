"""Launch and landing slots around the depot (one per UAV; real aircraft cannot share a point).

Slots lie on a square lattice of pitch ``slot_spacing`` centred on the depot,
taken in order of distance from it (then by bearing, counter-clockwise from
east), so the layout is deterministic and any two slots are at least one pitch
apart. A lattice point is usable when the UAV can stand there (outside every
inflated obstacle and zone), climb vertically to the depot's altitude, and fly
level from there to the depot. UAVs are matched to slots so that the slot
offsets add as little path as possible (Hungarian method).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from functools import cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

from ..errors import PlanningError
from .obstacles import ObstacleField

__all__ = ["assign_slots", "slot_positions"]

FloatArray = NDArray[np.float64]


def slot_positions(
    depot: ArrayLike,
    count: int,
    spacing: float,
    field: ObstacleField,
    rings: int = 12,
    extra: int = 0,
) -> FloatArray:
    """Usable slot positions (x, y), metres ENU, nearest to the depot first.

    Returns ``count`` positions plus up to ``extra`` more (spare choices for the
    assignment); :class:`PlanningError` if fewer than ``count`` fit.
    """
    d = np.asarray(depot, dtype=float)
    r = int(np.ceil(np.sqrt(count))) + rings
    xy = d[:2] + _lattice(r, float(spacing))
    n = xy.shape[0]
    ground = np.c_[xy, np.zeros(n)]
    air = np.c_[xy, np.full(n, d[2])]
    # Nearest lattice points first: the obstacle tests stop once enough slots are found
    # (the tests are per point, so the slots found are the same as testing them all).
    need = count + extra
    ok = np.zeros(n, dtype=bool)
    done = 0
    for stop in (min(n, max(16, 2 * need)), min(n, max(64, 8 * need)), n):
        if stop <= done:
            continue
        g, a = ground[done:stop], air[done:stop]
        good = ~field.inside(g)
        good &= field.segments_clear(g, a)
        good &= field.segments_clear(a, np.repeat(d[None, :], stop - done, axis=0))
        ok[done:stop] = good
        done = stop
        if np.count_nonzero(ok) >= need:
            break
    found = xy[ok]
    if found.shape[0] < count:
        raise PlanningError(
            f"depot: only {found.shape[0]} launch slot(s) spaced {spacing:g} m apart fit within "
            f"{r * spacing:g} m of the depot, {count} needed"
        )
    return found[: count + extra]


@cache
def _lattice(r: int, spacing: float) -> FloatArray:
    """Offsets (m) of the square lattice of half-width ``r`` pitches, nearest first (then
    by bearing, counter-clockwise from east); read-only, shared by every plan."""
    ix, iy = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
    off = np.c_[ix.ravel(), iy.ravel()].astype(float) * spacing
    dist = np.round(np.hypot(off[:, 0], off[:, 1]), 9)
    bearing = np.mod(np.arctan2(off[:, 1], off[:, 0]), 2 * np.pi)
    out = off[np.lexsort((np.round(bearing, 12), dist))]
    out.flags.writeable = False
    return out


@cache
def _permutations(k: int, m: int) -> NDArray[np.intp]:
    """Every ordered choice of ``m`` of ``k`` slots, one per row (read-only)."""
    out = np.array(list(itertools.permutations(range(k), m)), dtype=np.intp).reshape(-1, m)
    out.flags.writeable = False
    return out


def _legs_from(
    poly: FloatArray, depot: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
    """(first point off the depot, altitude before it, last point off it, altitude after)."""
    off = np.flatnonzero(np.hypot(*(poly[:, :2] - depot[:2]).T) > 1e-9)
    if off.size == 0:
        return None
    i, j = int(off[0]), int(off[-1])
    return poly[i], poly[i - 1, 2:3], poly[j], poly[j + 1, 2:3]


def assign_slots(
    slots: FloatArray,
    polylines: Sequence[FloatArray],
    depot: ArrayLike,
    vertical: float,
) -> NDArray[np.intp]:
    """Slot index per UAV: fewest crossings of the slot legs, then the shortest offsets.

    ``polylines[h]`` is UAV ``h``'s depot-to-depot path. Its first and last legs are
    re-drawn from each candidate slot; the assignment minimises the number of
    crossings of those legs with each other and with the rest of the routes, then
    the summed 2D offsets (Hungarian start, then pairwise swaps).
    """
    from .routes import crossing_mask, crossing_pairs  # local: routes imports nothing here

    d = np.asarray(depot, dtype=float)
    m, k = len(polylines), slots.shape[0]
    legs = [_legs_from(np.asarray(p, dtype=float), d) for p in polylines]
    # proxy legs per (uav, slot): out and in segments, (m, k, 2, 2, 3)
    seg = np.zeros((m, k, 2, 2, 3))
    live = np.array([lg is not None for lg in legs])
    offset = np.zeros((m, k))
    inner0, inner1, owner = [], [], []
    for h, lg in enumerate(legs):
        if lg is None:
            continue
        first, z0, last, z1 = lg
        seg[h, :, 0, 0] = np.c_[slots, np.full(k, z0[0])]
        seg[h, :, 0, 1] = first
        seg[h, :, 1, 0] = last
        seg[h, :, 1, 1] = np.c_[slots, np.full(k, z1[0])]
        offset[h] = np.linalg.norm(slots - first[:2], axis=1) + np.linalg.norm(slots - last[:2],
                                                                                axis=1)
        p = np.asarray(polylines[h], dtype=float)
        off = np.flatnonzero(np.hypot(*(p[:, :2] - d[:2]).T) > 1e-9)
        i, j = int(off[0]), int(off[-1])
        if j > i:
            inner0.append(p[i:j])
            inner1.append(p[i + 1 : j + 1])
            owner.append(np.full(j - i, h))
    flat0 = seg[:, :, :, 0].reshape(-1, 3)
    flat1 = seg[:, :, :, 1].reshape(-1, 3)
    fixed = np.zeros((m, k))
    if inner0:
        a0, a1, own = np.vstack(inner0), np.vstack(inner1), np.concatenate(owner)
        ki, mi = crossing_pairs(flat0, flat1, a0, a1, vertical)
        uav_of = np.repeat(np.arange(m), 2 * k)
        keep = own[mi] != uav_of[ki]
        fixed = np.bincount(ki[keep] // 2, minlength=m * k).reshape(m, k).astype(float)
    mutual = crossing_mask(flat0, flat1, flat0, flat1, vertical).reshape(m, k, 2, m, k, 2)
    mutual = mutual.sum(axis=(2, 5)).astype(float)  # (m, k, m, k)
    for h in range(m):
        mutual[h, :, h, :] = 0.0
    mutual[~live] = 0.0
    mutual[:, :, ~live] = 0.0
    scale = 1e-4 / max(1.0, float(offset.max()))
    base = fixed + scale * offset
    if math.perm(k, m) <= _EXHAUSTIVE:
        return _exhaustive(base, mutual)
    rows, cols = linear_sum_assignment(base)
    sigma = np.empty(m, dtype=np.intp)
    sigma[rows] = cols
    best = _local_search(sigma, base, mutual)
    best_cost = _total(best, base, mutual)
    rng = np.random.default_rng(0)  # fixed seed: restarts are part of a deterministic plan
    for _ in range(_RESTARTS):
        start = rng.permutation(k)[:m]
        trial = _local_search(start.astype(np.intp), base, mutual)
        cost = _total(trial, base, mutual)
        if cost < best_cost - 1e-12:
            best, best_cost = trial, cost
    return best


_EXHAUSTIVE = 150_000
"""Slot assignments tried exhaustively up to this many (else local search with restarts)."""
_RESTARTS = 6


def _total(sigma: NDArray[np.intp], base: FloatArray, mutual: FloatArray) -> float:
    hh = np.arange(sigma.size)
    pair = mutual[hh[:, None], sigma[:, None], hh[None, :], sigma[None, :]].sum()
    return float(base[hh, sigma].sum() + 0.5 * pair)


def _exhaustive(base: FloatArray, mutual: FloatArray) -> NDArray[np.intp]:
    """The best assignment of m UAVs to k slots by enumeration (small fleets)."""
    m, k = base.shape
    perms = _permutations(k, m)
    cost = base[np.arange(m)[None, :], perms].sum(axis=1)
    for a in range(m):
        for b in range(a + 1, m):
            cost = cost + mutual[a, perms[:, a], b, perms[:, b]]
    return perms[int(np.argmin(cost))].copy()


def _local_search(sigma: NDArray[np.intp], base: FloatArray, mutual: FloatArray
                  ) -> NDArray[np.intp]:
    """Best-improvement moves (one UAV to a free slot, or two UAVs swap) until none helps."""
    m, k = base.shape
    hh = np.arange(m)
    while True:
        used = np.zeros(k, dtype=bool)
        used[sigma] = True
        # cost of UAV a on slot s given everyone else where they are: (m, k)
        here = base + mutual[:, :, hh, sigma].sum(axis=2)
        cur = here[hh, sigma]
        move = here - cur[:, None]
        move[:, used] = np.inf
        a, s_ = np.unravel_index(int(np.argmin(move)), move.shape)
        best_gain, best_move = float(move[a, s_]), ("move", int(a), int(s_))
        # swaps: exchange slots of a and b
        for a2 in range(m):
            for b2 in range(a2 + 1, m):
                sa, sb = sigma[a2], sigma[b2]
                delta = (here[a2, sb] - cur[a2]) + (here[b2, sa] - cur[b2])
                # the pair's own interaction was counted against the old slots on both sides
                delta += (mutual[a2, sb, b2, sa] - mutual[a2, sb, b2, sb]
                          - mutual[a2, sa, b2, sa] + mutual[a2, sa, b2, sb])
                if delta < best_gain:
                    best_gain, best_move = float(delta), ("swap", a2, b2)
        if best_gain >= -1e-12:
            return sigma
        sigma = sigma.copy()
        if best_move[0] == "move":
            sigma[best_move[1]] = best_move[2]
        else:
            x, y = best_move[1], best_move[2]
            sigma[x], sigma[y] = sigma[y], sigma[x]
