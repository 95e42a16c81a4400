"""Setpoint tracks: exact on the file's grid, exact Hermite between samples, files and patterns."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gcsplan.errors import FormatError, ParameterError
from mission_export.export import ExportParams, export_fleet
from mission_export.link.offboard_source import (
    SetpointTrack,
    track_through,
    tracks_from_manifest,
    tracks_from_plan,
)
from mission_export.setpoints import Setpoints, read_setpoints


def poly_track(coeffs: np.ndarray, t: np.ndarray, yaw: np.ndarray | None = None) -> SetpointTrack:
    """Samples of a per-axis polynomial (coeffs (3, n), powers ascending) at times t."""
    p = np.stack([np.polynomial.polynomial.polyval(t, c) for c in coeffs], axis=1)
    d1 = [np.polynomial.polynomial.polyder(c) for c in coeffs]
    d2 = [np.polynomial.polynomial.polyder(c, 2) for c in coeffs]
    v = np.stack([np.polynomial.polynomial.polyval(t, c) for c in d1], axis=1)
    a = np.stack([np.polynomial.polynomial.polyval(t, c) for c in d2], axis=1)
    sp = Setpoints(4, t, p, v, a, np.zeros(len(t)) if yaw is None else yaw)
    return SetpointTrack(4, 7, sp)


@pytest.mark.parametrize("seed", range(5))
def test_rows_on_the_grid_are_the_samples(seed: int) -> None:
    """Evaluated at its own sample times a track returns its samples exactly."""
    rng = np.random.default_rng(seed)
    n = 50
    t = np.cumsum(rng.uniform(0.02, 0.2, n))
    sp = Setpoints(1, t, *(rng.normal(size=(n, 3)) for _ in range(3)), rng.uniform(-3, 3, n))
    rows = SetpointTrack(1, 1, sp).rows(t)
    np.testing.assert_array_equal(rows[:, 0:3], sp.pos)
    np.testing.assert_array_equal(rows[:, 3:6], sp.vel)
    np.testing.assert_array_equal(rows[:, 6:9], sp.acc)
    np.testing.assert_allclose(rows[:, 9], sp.yaw, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_cubic_position_and_cubic_velocity_are_exact_between_samples(seed: int) -> None:
    """Cubic Hermite reproduces a cubic position from p, v samples, and a cubic velocity (a
    quartic path) from v, a samples, anywhere between the samples."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 10, 12))
    query = rng.uniform(t[0], t[-1], 200)
    cubic = rng.normal(size=(3, 4))
    got = poly_track(cubic, t).rows(query)
    np.testing.assert_allclose(got[:, 0:3], _polyval(cubic, query), atol=1e-9)
    quartic = rng.normal(size=(3, 5))
    got = poly_track(quartic, t).rows(query)
    velocity = np.array([np.polynomial.polynomial.polyder(c) for c in quartic])
    np.testing.assert_allclose(got[:, 3:6], _polyval(velocity, query), atol=1e-9)


def _polyval(coeffs: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.stack([np.polynomial.polynomial.polyval(t, c) for c in coeffs], axis=1)


def test_outside_the_track_it_rests_at_its_ends() -> None:
    """Before the first sample: the first position at rest; after the last: the last."""
    tr = track_through(1, [(0, 0, 0), (10, 5, -8)], [4.0])
    rows = tr.rows([-3.0, -0.01, 4.01, 100.0])
    np.testing.assert_allclose(rows[0:2, 0:3], [[0, 0, 0], [0, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(rows[2:4, 0:3], [[10, 5, -8], [10, 5, -8]], atol=1e-12)
    assert np.all(rows[:, 3:9] == 0.0)


def test_yaw_turns_the_short_way_round() -> None:
    """Between yaw 3.1 and -3.1 rad the interpolated yaw passes through pi, not through 0."""
    t = np.array([0.0, 1.0])
    sp = Setpoints(
        1, t, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.array([3.1, -3.1])
    )
    mid = SetpointTrack(1, 1, sp).rows([0.5])[0, 9]
    assert abs(abs(mid) - math.pi) < 1e-9


def test_track_through_minimum_jerk_legs() -> None:
    """Each leg starts and ends at rest at its points, at its knot times; peak speed and
    acceleration are 1.875 d/T and 10/sqrt(3) d/T^2 (the minimum-jerk profile's)."""
    d, T = 30.0, 6.0
    tr = track_through(2, [(0, 0, 0), (d, 0, 0), (d, 0, -10)], [T, 4.0], rate=200.0, sysid=9)
    assert tr.sysid == 9 and tr.start == 0.0 and tr.end == pytest.approx(T + 4.0)
    knots = tr.rows([0.0, T, T + 4.0])
    np.testing.assert_allclose(knots[:, 0:3], [[0, 0, 0], [d, 0, 0], [d, 0, -10]], atol=1e-9)
    np.testing.assert_allclose(knots[:, 3:9], 0.0, atol=1e-9)
    leg = tr.rows(np.linspace(0, T, 2001))
    assert np.max(np.abs(leg[:, 3])) == pytest.approx(1.875 * d / T, rel=1e-5)
    assert np.max(np.abs(leg[:, 6])) == pytest.approx(10 / math.sqrt(3) * d / T**2, rel=1e-3)


def test_track_through_checks_its_input() -> None:
    """Mismatched points and durations, or a zero duration, are refused."""
    with pytest.raises(ParameterError):
        track_through(1, [(0, 0, 0), (1, 1, 1)], [1.0, 2.0])
    with pytest.raises(ParameterError):
        track_through(1, [(0, 0, 0), (1, 1, 1)], [0.0])


def test_tracks_from_an_export_folder(tmp_path: Path, hand_plan: Any) -> None:
    """The manifest's UAVs in order, with their sysids, holding exactly the CSV's rows; the
    same tracks come from the plan directly."""
    out = tmp_path / "out"
    export_fleet(hand_plan, out, ExportParams(rate=10.0))
    tracks = tracks_from_manifest(out)
    assert [t.uav for t in tracks] == [u.id for u in hand_plan.uavs]
    for tr in tracks:
        csv = read_setpoints(out / f"uav{tr.uav}_setpoints.csv")
        np.testing.assert_array_equal(tr.rows(csv.t)[:, 0:3], csv.pos)
    direct = tracks_from_plan(hand_plan, rate=10.0)
    for a, b in zip(tracks, direct, strict=True):
        np.testing.assert_allclose(a.rows(b.setpoints.t)[:, 0:3], b.setpoints.pos, atol=1e-4)
    assert [t.uav for t in tracks_from_manifest(out / "fleet.json", [2])] == [2]


def test_manifest_errors(tmp_path: Path, hand_plan: Any) -> None:
    """A missing folder is a FormatError; an unknown --uav a ParameterError listing the UAVs."""
    with pytest.raises(FormatError, match="no such export folder"):
        tracks_from_manifest(tmp_path / "nothing")
    out = tmp_path / "out"
    export_fleet(hand_plan, out, ExportParams(rate=10.0))
    with pytest.raises(ParameterError, match=r"--uav 9: .* has UAVs \[1, 2, 3\]"):
        tracks_from_manifest(out, [9])
