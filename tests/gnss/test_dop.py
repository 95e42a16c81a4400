"""DOP: hand-computed geometry, an explicit per-point reference, clocks per constellation."""

from __future__ import annotations

import numpy as np
import pytest

from gcsplan.gnss.dop import dop


def _los(el_deg, az_deg) -> np.ndarray:
    el, az = np.radians(np.asarray(el_deg)), np.radians(np.asarray(az_deg))
    return np.column_stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)])


def _reference(los, systems, visible):
    """Build G for the visible satellites only, one clock column per system present."""
    idx = np.flatnonzero(visible)
    present = sorted({systems[i] for i in idx})
    if len(idx) < 3 + len(present):
        return np.inf, np.inf, np.inf
    g = np.zeros((len(idx), 3 + len(present)))
    g[:, :3] = -los[idx]
    for r, i in enumerate(idx):
        g[r, 3 + present.index(systems[i])] = 1.0
    q = np.linalg.inv(g.T @ g)
    return np.sqrt(q[0, 0] + q[1, 1] + q[2, 2]), np.sqrt(q[0, 0] + q[1, 1]), np.sqrt(q[2, 2])


def test_zenith_plus_three_on_the_horizon():
    """Zenith + 3 horizon satellites 120 deg apart: HDOP = VDOP = sqrt(4/3), PDOP = sqrt(8/3)."""
    los = _los([90.0, 0.0, 0.0, 0.0], [0.0, 0.0, 120.0, 240.0])
    r = dop(los, ["gps"] * 4, np.ones(4, bool))
    assert r.hdop == pytest.approx(np.sqrt(4 / 3), rel=1e-9)
    assert r.vdop == pytest.approx(np.sqrt(4 / 3), rel=1e-9)
    assert r.pdop == pytest.approx(np.sqrt(8 / 3), rel=1e-9)
    assert r.n_visible == 4 and r.clocks == 1


@pytest.mark.parametrize("seed", range(5))
def test_patterns_equal_the_explicit_reference(seed):
    """Random skies and visibility patterns over two systems match per-point least squares."""
    rng = np.random.default_rng(seed)
    n = 14
    los = _los(rng.uniform(10, 90, n), rng.uniform(0, 360, n))
    systems = ["gps"] * 8 + ["galileo"] * 6
    visible = rng.random((40, 7, n)) < rng.uniform(0.2, 0.9)
    r = dop(los, systems, visible)
    for idx in np.ndindex(visible.shape[:-1]):
        ref = _reference(los, systems, visible[idx])
        assert r.n_visible[idx] == visible[idx].sum()
        got = (r.pdop[idx], r.hdop[idx], r.vdop[idx])
        if np.isinf(ref[0]):
            assert np.all(np.isinf(got))
        else:
            assert np.allclose(got, ref, rtol=1e-8)


def test_an_absent_constellation_adds_no_unknown():
    """With no Galileo satellite in view, DOP is the GPS-only DOP (no extra clock)."""
    rng = np.random.default_rng(3)
    los = _los(rng.uniform(15, 85, 9), rng.uniform(0, 360, 9))
    vis = np.array([True] * 6 + [False] * 3)
    both = dop(los, ["gps"] * 6 + ["galileo"] * 3, vis)
    alone = dop(los[:6], ["gps"] * 6, np.ones(6, bool))
    assert both.pdop == pytest.approx(float(alone.pdop), rel=1e-12)
    assert both.clocks == 1


def test_too_few_for_the_unknowns_is_no_fix():
    """3 satellites (4 unknowns), or 2 + 2 of two systems (5 unknowns), give infinite DOP."""
    los = _los([30, 50, 70, 40], [0, 100, 200, 300])
    assert np.isinf(dop(los[:3], ["gps"] * 3, np.ones(3, bool)).pdop)
    mixed = dop(los, ["gps", "gps", "galileo", "galileo"], np.ones(4, bool))
    assert np.isinf(mixed.pdop) and mixed.clocks == 2
    assert np.isfinite(dop(los, ["gps"] * 4, np.ones(4, bool)).pdop)


def test_an_empty_sky_is_no_fix_everywhere():
    """No satellite at all: zero in view and infinite DOP, with the grid's shape."""
    r = dop(np.zeros((0, 3)), [], np.zeros((2, 3, 0), bool))
    assert r.pdop.shape == (2, 3) and np.all(np.isinf(r.pdop)) and np.all(r.n_visible == 0)
