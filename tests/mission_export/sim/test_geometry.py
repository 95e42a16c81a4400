"""Crossing times and approaches on sampled tracks, against analytic and dense references."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from mission_export.sim.geometry import (
    first_approach,
    inside_intervals,
    matching,
    prism_signed,
    ring_signed,
)

SQUARE = Polygon([(0, 0), (20, 0), (20, 20), (0, 20)])


def _samples(rng: np.random.Generator, t0: float, t1: float, max_gap: float) -> np.ndarray:
    """Irregular increasing sample times covering [t0, t1] with gaps up to ``max_gap``."""
    gaps = rng.uniform(0.05 * max_gap, max_gap, size=int((t1 - t0) / (0.05 * max_gap)) + 2)
    t = t0 + np.concatenate([[0.0], np.cumsum(gaps)])
    return t[t <= t1]


@pytest.mark.parametrize("seed", range(8))
def test_crossing_times_of_a_straight_pass(seed: int) -> None:
    """A straight pass through a square at constant speed: crossings at the analytic times."""
    rng = np.random.default_rng(seed)
    speed = rng.uniform(0.5, 8.0)
    y = rng.uniform(3.0, 17.0)  # crosses the left and right edges away from the corners
    t = _samples(rng, 0.0, 60.0 / speed, max_gap=rng.uniform(0.1, 1.5))
    x = -20.0 + speed * t
    p = np.column_stack([x, np.full_like(x, y), np.full_like(x, 5.0)])
    spans = inside_intervals(t, p, lambda q: prism_signed(SQUARE, 0.0, 10.0, q))
    assert len(spans) == 1
    t_in, t_out = spans[0]
    assert t_in == pytest.approx(20.0 / speed, abs=1e-8)
    assert t_out == pytest.approx(40.0 / speed, abs=1e-8)


@pytest.mark.parametrize("seed", range(5))
def test_exit_through_the_ceiling(seed: int) -> None:
    """A vertical climb out of a prism leaves it when it passes the ceiling."""
    rng = np.random.default_rng(100 + seed)
    rate = rng.uniform(0.5, 3.0)
    t = _samples(rng, 0.0, 30.0 / rate, max_gap=0.7)
    p = np.column_stack([np.full_like(t, 10.0), np.full_like(t, 10.0), 2.0 + rate * t])
    spans = inside_intervals(t, p, lambda q: prism_signed(SQUARE, 0.0, 15.0, q))
    assert spans[0][0] == t[0]  # inside from the first sample
    assert spans[0][1] == pytest.approx(13.0 / rate, abs=1e-8)


@pytest.mark.parametrize("seed", range(5))
def test_crossing_of_a_concave_footprint(seed: int) -> None:
    """Crossings of an L-shaped footprint on a diagonal pass: where the chord meets its edges."""
    rng = np.random.default_rng(300 + seed)
    ell = Polygon([(0, 0), (30, 0), (30, 10), (10, 10), (10, 30), (0, 30)])
    a, b = np.array([-10.0, 5.0 + rng.uniform(-3, 3), 0.0]), np.array([40.0, 20.0, 0.0])
    t = _samples(rng, 0.0, 50.0, max_gap=rng.uniform(1.0, 6.0))
    t = np.append(t, 50.0) if t[-1] < 50.0 else t
    p = a + (t / 50.0)[:, None] * (b - a)
    spans = inside_intervals(t, p, lambda q: ring_signed(ell, q[:, :2]))
    # Reference: shapely's intersection of the whole chord with the footprint.
    from shapely.geometry import LineString

    hit = LineString([a[:2], b[:2]]).intersection(ell)
    parts = list(getattr(hit, "geoms", [hit]))
    length = float(np.linalg.norm(b[:2] - a[:2]))
    expected = sorted(
        tuple(sorted(50.0 * np.linalg.norm(np.array(c) - a[:2]) / length for c in g.coords))
        for g in parts
    )
    np.testing.assert_allclose(spans, expected, atol=1e-6)


def test_ring_signed_sign_and_distance() -> None:
    """Negative inside with the distance to the nearest edge, positive outside."""
    xy = np.array([[10.0, 10.0], [1.0, 10.0], [25.0, 10.0], [23.0, 24.0]])
    d = ring_signed(SQUARE, xy)
    np.testing.assert_allclose(d, [-10.0, -1.0, 5.0, 5.0])


def test_intervals_track_inside_at_both_ends_and_several_visits() -> None:
    """Visits are separate intervals; a track inside at its ends is open there."""
    t = np.arange(0.0, 10.0, 1.0)
    x = np.array([-1, -1, 1, 1, -1, -1, 1, -1, -1, -1], dtype=float)  # inside where x < 0
    p = np.column_stack([x, np.zeros(10), np.zeros(10)])
    spans = inside_intervals(t, p, lambda q: q[:, 0])
    np.testing.assert_allclose(spans, [(0.0, 1.5), (3.5, 5.5), (6.5, 9.0)], atol=1e-9)
    assert matching(spans, 4.0, 5.0, 0.5) == pytest.approx((3.5, 5.5))
    assert matching(spans, 1.0, 4.0, 0.0) == pytest.approx((0.0, 5.5))
    assert matching(spans, 20.0, 30.0, 5.0) is None


@pytest.mark.parametrize("seed", range(10))
def test_first_approach_matches_dense_search(seed: int) -> None:
    """First entry into a sphere around a point, found on the chords, as a dense search finds it."""
    rng = np.random.default_rng(200 + seed)
    t = np.sort(rng.uniform(0.0, 50.0, 40))
    p = np.cumsum(rng.normal(0.0, 3.0, (40, 3)), axis=0)
    k = int(rng.integers(10, 30))
    centre = p[k] + rng.normal(0.0, 0.5, 3)
    radius = float(rng.uniform(1.0, 3.0))
    after = float(t[int(rng.integers(0, 8))])
    when, miss = first_approach(t, p, centre, radius, after)
    # Dense reference: the linear interpolation between samples at 1e-4 of each gap.
    keep = t >= after
    tt, pp = t[keep], p[keep]
    s = np.linspace(0.0, 1.0, 10001)
    dense_t = (tt[:-1, None] + s * np.diff(tt)[:, None]).ravel()
    dense_p = (pp[:-1, None, :] + s[None, :, None] * np.diff(pp, axis=0)[:, None, :]).reshape(-1, 3)
    d = np.linalg.norm(dense_p - centre, axis=1)
    inside = np.flatnonzero(d <= radius)
    if inside.size == 0:
        assert when is None
        assert miss == pytest.approx(d.min(), abs=1e-3)
        return
    assert when is not None
    gap = float(np.max(np.diff(tt)))
    assert when == pytest.approx(dense_t[inside[0]], abs=gap * 2e-4)
    assert miss <= radius
