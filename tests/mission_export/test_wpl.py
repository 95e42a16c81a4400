"""Mission Planner QGC WPL 110: the exact text layout and an exact round trip."""

from __future__ import annotations

import math
import re
from dataclasses import astuple

import pytest

from mission_export.sampling import SamplingParams, fleet_missions
from mission_export.wpl import read_wpl, upload_items, wpl_rows, write_wpl


def key(item):
    """An item as a tuple in which NaN compares equal to NaN."""
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in astuple(item))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_round_trip_exact(tmp_path, make_hand_plan, seed, firmware):
    """Reading a written file gives the rows back exactly, and the upload list of each firmware."""
    for m in fleet_missions(make_hand_plan(seed), SamplingParams(firmware=firmware)):
        path = write_wpl(tmp_path / f"u{m.uav}.waypoints", m)
        rows = read_wpl(path)
        assert [key(r) for r in rows] == [key(r) for r in wpl_rows(m)]
        assert [key(r) for r in upload_items(rows, firmware)] == [key(i) for i in m.items]


def test_text_layout(tmp_path, hand_plan):
    """Header, LF only, 12 tab-separated fields, home row 0 (frame 0, AMSL), 8 decimals lat/lon."""
    m = fleet_missions(hand_plan, SamplingParams())[0]
    raw = write_wpl(tmp_path / "u.waypoints", m).read_bytes()
    assert b"\r" not in raw and raw.endswith(b"\n")
    lines = raw.decode().split("\n")[:-1]
    assert lines[0] == "QGC WPL 110"
    assert len(lines) == len(m.items) + 2  # header, home, items
    for n, line in enumerate(lines[1:]):
        f = line.split("\t")
        assert len(f) == 12 and f[0] == str(n) and f[1] == ("1" if n == 0 else "0")
        if f[2] in ("0", "3"):
            assert re.fullmatch(r"-?\d+\.\d{8}", f[8]) and re.fullmatch(r"-?\d+\.\d{8}", f[9])
    home = lines[1].split("\t")
    assert home[2:4] == ["0", "16"]
    assert float(home[10]) == pytest.approx(
        hand_plan.scenario.ground_alt_amsl + hand_plan.uav(1).home[2]
    )
    lat, lon, _ = hand_plan.scenario.frame.to_geodetic(hand_plan.uav(1).home)
    assert float(home[8]) == pytest.approx(float(lat), abs=1e-7)
    assert float(home[9]) == pytest.approx(float(lon), abs=1e-7)


def test_float32_values_survive_text(tmp_path, hand_plan):
    """Speeds and holds are written with enough digits to give back the float32 exactly."""
    m = fleet_missions(hand_plan, SamplingParams())[2]
    rows = read_wpl(write_wpl(tmp_path / "u.waypoints", m))
    speeds = [r.param2 for r in rows if r.command == 178]
    assert speeds == [i.param2 for i in m.items if i.command == 178]
    assert all(s != round(s, 3) for s in speeds[:3])  # real fractions, not round numbers
