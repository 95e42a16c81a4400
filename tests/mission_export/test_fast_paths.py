"""The exporter's fast paths give exactly what their straightforward versions give."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from mission_export.items import MavCmd, MavFrame, MissionItem, wire_float, wire_floats
from mission_export.jsontext import RawJson, dumps, encode_value
from mission_export.legs import linspaces
from mission_export.qgc_plan import plan_document, plan_text
from mission_export.radii import switch_leads
from mission_export.route_model import RoutePoints
from mission_export.sampling import SamplingParams, fleet_missions
from mission_export.speed_model import (
    capped_leg_time,
    capped_speed_for_time,
    leg_time,
    speed_for_time,
)
from mission_export.wpl import wpl_text


def _edge_floats(rng: np.random.Generator, n: int) -> list[float]:
    """Random floats over many magnitudes plus the awkward ones (signed zeros, NaN, limits)."""
    vals = rng.normal(0.0, 1.0, n) * 10.0 ** rng.integers(-44, 40, n)
    special = [0.0, -0.0, math.nan, 1e-46, -1e-46, 3.4028235e38, -3.4028235e38, 1.0, -1.0]
    return [*vals.tolist(), *special]


@pytest.mark.parametrize("seed", range(3))
def test_wire_float_is_numpys_float32(seed):
    """wire_float and wire_floats round as numpy's float32 cast, NaN, signs and overflow too."""
    vals = _edge_floats(np.random.default_rng(seed), 20000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ref = np.array([float(np.float32(v)) for v in vals])
        one = np.array([wire_float(v) for v in vals])
        many = np.array(wire_floats(vals))
    for got in (one, many):
        assert np.array_equal(got, ref, equal_nan=True)
        assert np.array_equal(np.signbit(got), np.signbit(ref))


@pytest.mark.parametrize("seed", range(4))
def test_linspaces_is_linspace(seed):
    """linspaces gives, bit for bit, the concatenated np.linspace of every span."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 80))
    t0 = np.cumsum(rng.uniform(0.0, 40.0, n)) * 10.0 ** rng.integers(-2, 3)
    t1 = t0 + rng.uniform(0.0, 25.0, n) * (rng.random(n) > 0.1)  # some empty spans
    counts = rng.integers(2, 300, n)
    spans = list(zip(t0.tolist(), t1.tolist(), strict=True))
    ref = np.concatenate([np.linspace(a, b, c) for (a, b), c in zip(spans, counts, strict=True)])
    assert np.array_equal(linspaces(spans, counts), ref)


@pytest.mark.parametrize("seed", range(4))
def test_capped_speed_model_is_the_public_one(seed):
    """The capped inner functions equal leg_time / speed_for_time with end_speed given."""
    rng = np.random.default_rng(seed)
    for _ in range(400):
        d, u, v, a = rng.uniform(0.2, 60), rng.uniform(0, 6), rng.uniform(0.3, 8), rng.uniform(1, 5)
        e = float(rng.choice([0.0, math.inf, rng.uniform(0, 6)]))
        assert capped_leg_time(d, u, v, a, e) == leg_time(d, u, v, a, end_speed=e)
        tt = leg_time(d, u, v, a, end_speed=e)[0] * rng.uniform(0.7, 1.5)
        assert capped_speed_for_time(d, tt, u, a, e) == speed_for_time(d, tt, u, a, end_speed=e)


def test_encode_value_is_json_dumps():
    """encode_value writes what json.dumps(allow_nan=False, ensure_ascii=False) writes."""
    values = [
        {"a": 1, "b": [1.5, None, True, "Ä ©"], "c": {"d": -0.0}},
        [0.1, 1e-300, 1e300, 123456789012345678, 'x\n"y"'],
        "plain",
        7,
        [],
        {},
    ]
    for v in values:
        assert encode_value(v) == json.dumps(v, allow_nan=False, ensure_ascii=False)
    with pytest.raises(ValueError):
        encode_value([math.nan])
    with pytest.raises(TypeError):
        encode_value({1, 2})


def test_dumps_writes_raw_json_as_it_is():
    """A RawJson value is written verbatim where its object would be, at any depth."""
    raw = RawJson('{"k": [1, 2]}')
    doc = {"top": [raw, {"k": [1, 2]}], "one": raw}
    text = dumps(doc, depth=2, indent=2)
    assert json.loads(text) == {"top": [{"k": [1, 2]}, {"k": [1, 2]}], "one": {"k": [1, 2]}}
    assert text.count('{"k": [1, 2]}') == 3


@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
@pytest.mark.parametrize("alt_frame", ["relative", "amsl"])
def test_plan_text_is_the_document_as_written(make_hand_plan, firmware, alt_frame):
    """plan_text is the generic rendering of plan_document, byte for byte."""
    params = SamplingParams(firmware=firmware, alt_frame=alt_frame)
    for seed in range(3):
        for m in fleet_missions(make_hand_plan(seed), params):
            assert plan_text(m) == dumps(plan_document(m), depth=3) + "\n"


def test_plan_text_renders_unusual_items_as_json_does(hand_plan):
    """Items with int params, signed zeros, tiny and huge values render like their objects."""
    m = fleet_missions(hand_plan, SamplingParams())[0]
    rng = np.random.default_rng(7)
    odd = []
    for k, it in enumerate(m.items):
        vals = _edge_floats(rng, 4)[:4] if k % 2 else [1, -0.0, 2.5e-310, math.nan]
        odd.append(replace(it, param1=vals[0], param2=vals[1], param3=vals[2], z=vals[3]))
    odd.append(MissionItem(len(odd), int(MavFrame.MISSION), int(MavCmd.DO_CHANGE_SPEED), x=3))
    mission = replace(
        m,
        items=tuple(odd),
        arrival=(*m.arrival, 0.0),
        departure=(*m.departure, 0.0),
        labels=(*m.labels, "x"),
        enu=np.vstack([m.enu, [np.nan] * 3]),
    )
    assert plan_text(mission) == dumps(plan_document(mission), depth=3) + "\n"


def test_wpl_text_keeps_the_sign_of_zero(hand_plan):
    """wpl_text writes 0.0 as 0 and -0.0 as -0 (a float32 field keeps the sign)."""
    m = fleet_missions(hand_plan, SamplingParams())[0]
    a, b = m.items[1], m.items[2]
    rows = [m.home, replace(a, param3=0.0), replace(b, param3=-0.0), replace(a, param3=0.0)]
    fields = [line.split("\t") for line in wpl_text(rows).splitlines()[2:]]
    assert [f[6] for f in fields] == ["0", "-0", "0"]


@pytest.mark.parametrize("seed", range(4))
def test_switch_leads_match_a_full_bisection(seed, cubic_trajectory):
    """switch_leads (bisection, then Newton) finds the radius crossing a 60-round bisection
    finds, to 1e-9 s, on random cubic legs with random radii."""
    rng = np.random.default_rng(seed)
    n = 40
    times = rng.uniform(2.0, 9.0, n)
    pts = np.cumsum(rng.normal(0, 12, (n + 1, 3)), axis=0)
    vel = rng.normal(0, 3, (n + 1, 3))
    tr = cubic_trajectory(pts, vel, times)
    t = tr.knots
    route = RoutePoints(
        pts,
        t.copy(),
        t.copy(),
        [[("x", None, None)] for _ in t],
        np.zeros(n + 1, bool),
        np.ones(n + 1, bool),
    )
    legs = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    radius = np.r_[0.0, rng.uniform(0.05, 0.45) * legs]

    class _Uav:
        trajectory = tr

    lead = switch_leads(_Uav(), route, radius)  # type: ignore[arg-type]
    for k in range(1, n + 1):
        lo, hi = t[k - 1], t[k]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if np.linalg.norm(tr.evaluate(mid) - pts[k]) > radius[k]:
                lo = mid
            else:
                hi = mid
        assert abs((t[k] - lead[k]) - 0.5 * (lo + hi)) < 1e-9
