"""legs._violations: each split chord's farthest sample, as a sort by (chord, distance) picks it."""

from __future__ import annotations

import platform

import numpy as np
import pytest

from mission_export.legs import _violations


def _by_sorting(cols, keep, limit, idx):
    """The farthest sample of every chord too far from one of its samples, by a stable sort of
    (chord, distance) and each chord's last, with the distances computed row by row."""
    p = np.stack(cols, axis=1)
    seg = np.clip(np.searchsorted(keep, idx, side="right") - 1, 0, len(keep) - 2)
    a, b = p[keep[seg]], p[keep[seg + 1]]
    q = p[idx]
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    s = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    d = np.linalg.norm(q - (a + s[:, None] * ab), axis=1)
    bad = np.flatnonzero(d > limit)
    order = bad[np.lexsort((d[bad], seg[bad]))]
    last = np.r_[seg[order][1:] != seg[order][:-1], True]
    return idx[order[last]], seg[order[last]], seg


@pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64"),
    reason="the row-wise reference adds in einsum's x86-64 order",
)
@pytest.mark.parametrize("seed", range(12))
def test_farthest_samples_match_a_sort(seed):
    """Random polylines with repeated distances (mirrored samples, points on the chords): the
    same samples and chords, in chord order, the last of equally far ones."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 400))
    p = np.cumsum(rng.normal(0.0, 1.0, (n, 3)), axis=0)
    p[rng.random(n) < 0.1] = 0.0  # coincident samples: equal distances to their chord
    p = np.round(p, int(rng.integers(0, 3)))  # coarse values make ties common
    cols = (p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy())
    keep = np.unique(np.r_[0, n - 1, rng.choice(n, int(rng.integers(0, n // 3 + 1)))])
    idx = np.flatnonzero(rng.random(n) < 0.8) if seed % 3 else np.arange(n)
    limit = float(rng.uniform(0.0, 2.0))
    got = _violations(cols, keep, limit, idx)
    ref = _by_sorting(cols, keep, limit, idx)
    for g, r in zip(got, ref, strict=True):
        assert np.array_equal(g, r)
