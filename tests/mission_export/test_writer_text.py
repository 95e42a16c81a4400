"""The column-at-a-time writers give exactly the text of plain per-value references."""

from __future__ import annotations

import gc
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from mission_export import geojson, qgc_plan, wpl
from mission_export.item_text import plan_item_texts
from mission_export.items import POSITION_COMMANDS, MavCmd, MavFrame, MissionItem, wire_float
from mission_export.jsontext import dumps, encode_rows
from mission_export.numtext import (
    BULK,
    decimal_text,
    float_reprs,
    join_columns,
)
from mission_export.qgc_plan import _items_text, plan_document, plan_text
from mission_export.sampling import SamplingParams, fleet_missions

SEEDS = range(5)
_SPECIAL = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e-4, 9.99999e-5, 1e-5, 1e15, 1e16]
_SPECIAL += [123456789012345.0, 0.5, 2.0, -1.0, 1e-300, 5e-324, 0.1, 1 / 3, 2.0**53]


def _floats(rng: np.random.Generator, n: int) -> np.ndarray:
    """Doubles of every kind: short decimals, degE7 / 1e7, float32 values, any magnitude."""
    parts = [
        np.round(rng.uniform(-200, 200, n), int(rng.integers(0, 10))),
        rng.integers(-1_800_000_000, 1_800_000_000, n) / 1e7,
        rng.normal(0, 1, n) * 10.0 ** rng.integers(-30, 30, n),
        rng.normal(0, 60, n).astype(np.float32).astype(np.float64),
        np.round(rng.uniform(-1e-3, 1e-3, n), 9),
        rng.integers(-50, 50, n).astype(np.float64),
        np.array(_SPECIAL * (1 + n // len(_SPECIAL)))[:n],
    ]
    a = np.concatenate(parts)
    return a[rng.permutation(len(a))]


def _plain_decimal(k: int, d: int, trim: bool) -> str:
    """k / 10**d written with Python integers."""
    whole, frac = divmod(abs(k), 10**d)
    digits = str(frac).zfill(d)
    if trim:
        digits = digits.rstrip("0") or "0"
    return ("-" if k < 0 else "") + f"{whole}.{digits}"


@pytest.mark.parametrize("seed", SEEDS)
def test_float_reprs_is_repr(seed):
    """float_reprs writes float.__repr__ of every double, short and long arrays, deduped or not."""
    rng = np.random.default_rng(seed)
    for n in (3, 300, BULK // 3 + 7):  # below and above the bulk threshold (7 parts)
        a = _floats(rng, n)
        ref = list(map(float.__repr__, a.tolist()))
        assert float_reprs(a) == ref
        assert float_reprs(a, dedupe=True) == ref
        few = rng.choice(a[:20], len(a))  # many repeats
        assert float_reprs(few, dedupe=True) == list(map(float.__repr__, few.tolist()))


@pytest.mark.parametrize("seed", SEEDS)
def test_decimal_text_is_the_exact_decimal(seed):
    """decimal_text writes k / 10**d digit for digit, with and without trailing zeros."""
    rng = np.random.default_rng(seed)
    k = rng.integers(-(10**15), 10**15, 2000) // 10 ** rng.integers(0, 15, 2000)
    k[:5] = [0, 1, -1, 10**15 - 1, -(10**15) + 1]
    for d in (1, 3, 7, 8, 15, 18):
        for trim in (True, False):
            ref = [_plain_decimal(v, d, trim) for v in k.tolist()]
            assert decimal_text(k, d, trim=trim) == ref


def test_join_columns_is_concatenation():
    """join_columns puts the pieces between the columns, row by row."""
    cols = [["a", "bb", ""], ["1", "2", "3"]]
    assert join_columns(["<", "|", ">"], cols) == ["<a|1>", "<bb|2>", "<|3>"]


def _random_value(rng: np.random.Generator, depth: int):
    """A JSON-able value of a random kind (with the awkward ones json still accepts)."""
    kind = int(rng.integers(0, 12 if depth < 3 else 7))
    if kind == 0:
        return float(_floats(rng, 1)[rng.integers(0, 7)]) if rng.random() < 0.9 else 0.5
    if kind == 1:
        return int(rng.integers(-(2**62), 2**62)) * int(rng.choice([1, 10**20]))
    if kind == 2:
        return str(rng.choice(["", "x", 'q"uo\\te', "Ä ©", "{}", "a\nb", "\x00"]))
    if kind == 3:
        return bool(rng.random() < 0.5)
    if kind == 4:
        return None
    if kind == 5:
        return (1, 2.5)  # tuples are written as lists
    if kind == 6:
        return MavCmd.NAV_WAYPOINT  # an int subclass
    if kind in (7, 8):
        return [_random_value(rng, depth + 1) for _ in range(int(rng.integers(0, 5)))]
    keys = rng.choice(["a", "b", 'k"{x}', "é", "c"], int(rng.integers(0, 4)), replace=False)
    out = {str(k): _random_value(rng, depth + 1) for k in keys}
    if kind == 11 and rng.random() < 0.3:
        out = {1: 2, **out}  # a non-string key
    return out


def _row_sets(rng: np.random.Generator):
    """Lists as writers make them: same-shape dicts, pairs, long lists, and a random mix."""
    n = int(rng.integers(20, 200))
    same = [
        {"seq": i, "t": float(rng.normal()), "label": str(rng.choice(["", "speed", "é"]))}
        for i in range(n)
    ]
    pairs = [[float(v) for v in np.round(rng.uniform(-180, 180, 2), 8)] for _ in range(n)]
    lines = [[list(p) for p in pairs[: int(rng.integers(0, n))]] for _ in range(30)]
    mixed = [_random_value(rng, 0) for _ in range(n)]
    features = [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": p}, "properties": s}
        for p, s in zip(pairs, same, strict=True)
    ] + [{"type": "Feature", "geometry": {"type": "LineString", "coordinates": ln}} for ln in lines]
    return [same, pairs, lines, mixed, features, same + mixed + pairs]


@pytest.mark.parametrize("seed", range(8))
def test_encode_rows_is_json_dumps(seed):
    """encode_rows gives json.dumps(allow_nan=False, ensure_ascii=False) of every value."""
    rng = np.random.default_rng(seed)
    for rows in _row_sets(rng):
        ref = [json.dumps(v, allow_nan=False, ensure_ascii=False) for v in rows]
        assert encode_rows(rows) == ref


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_encode_rows_refuses_non_finite_like_json(bad):
    """A NaN or infinity anywhere in a long column raises ValueError, as the encoder does."""
    rows = [{"a": 1.0, "b": [0.5, 2.0]} for _ in range(40)]
    rows[17] = {"a": 1.0, "b": [0.5, bad]}
    with pytest.raises(ValueError):
        encode_rows(rows)
    with pytest.raises(ValueError):
        encode_rows([1.0] * 30 + [bad])


def _plain_dumps(obj, depth, indent, level=0):
    """The indented writer with json.dumps for every value below ``depth``."""
    if level >= depth or not isinstance(obj, dict | list) or not obj:
        return json.dumps(obj, allow_nan=False, ensure_ascii=False)
    pad, end = " " * (indent * (level + 1)), " " * (indent * level)
    if isinstance(obj, dict):
        parts = [
            f"{pad}{json.dumps(str(k), ensure_ascii=False)}: "
            f"{_plain_dumps(v, depth, indent, level + 1)}"
            for k, v in obj.items()
        ]
        return "{\n" + ",\n".join(parts) + "\n" + end + "}"
    parts = [pad + _plain_dumps(v, depth, indent, level + 1) for v in obj]
    return "[\n" + ",\n".join(parts) + "\n" + end + "]"


@pytest.mark.parametrize("seed", range(4))
def test_dumps_is_the_plain_indented_writer(seed):
    """dumps writes what an indented writer with json.dumps per leaf writes, at depths 1-4."""
    rng = np.random.default_rng(seed)
    doc = {"name": "x", "rows": _row_sets(rng), "empty": [], "top": {"z": {}}}
    for depth in (1, 2, 3, 4):
        assert dumps(doc, depth=depth, indent=1) == _plain_dumps(doc, depth, 1)


def _random_items(rng: np.random.Generator, n: int) -> list[MissionItem]:
    """Items over every frame and command kind, params with NaN, -0.0, extremes."""
    commands = [*map(int, POSITION_COMMANDS), 178, 93, 20, 5100, 5001]
    frames = [int(f) for f in MavFrame]
    vals = _floats(rng, n)
    vals = vals[np.isfinite(vals)]
    items = []
    for i in range(n):
        p = [float(v) for v in rng.choice(vals, 5)]
        p = [wire_float(v) if rng.random() < 0.5 else v for v in p]
        items.append(
            MissionItem(
                seq=i,
                frame=int(rng.choice(frames)),
                command=int(rng.choice(commands)),
                autocontinue=int(rng.choice([0, 1, 2])),
                param1=p[0],
                param2=p[1] if rng.random() < 0.8 else math.nan,
                param3=p[2],
                param4=p[3] if rng.random() < 0.5 else math.nan,
                x=int(rng.integers(-1_800_000_000, 1_800_000_000)) // int(rng.choice([1, 10**6])),
                y=int(rng.integers(-1_800_000_000, 1_800_000_000)),
                z=p[4] if rng.random() < 0.9 else math.nan,
            )
        )
    return items


def _degrees(items):
    return [it.x / 1e7 for it in items], [it.y / 1e7 for it in items]


@pytest.mark.parametrize("seed", range(6))
def test_plan_item_texts_is_the_per_item_writer(seed):
    """The column writer gives each item's SimpleItem text as the per-item writer does."""
    rng = np.random.default_rng(seed)
    items = _random_items(rng, int(rng.integers(1, 900)))
    lat, lon = _degrees(items)
    got = plan_item_texts(items, lat, lon)
    assert got is not None
    assert got == list(_items_text(tuple(items)))
    for text, it in zip(got, items, strict=True):  # and each is the item's JSON object
        assert json.loads(text)["command"] == it.command


def test_plan_item_texts_leaves_odd_types_to_the_per_item_writer():
    """Int params, IntEnum frames, infinities and huge ints make the column writer step aside."""
    items = _random_items(np.random.default_rng(9), 50)
    odd = [
        replace(items[3], param1=1),
        replace(items[3], frame=MavFrame.GLOBAL),
        replace(items[3], z=math.inf),
        replace(items[3], command=2**70),
    ]
    for it in odd:
        rows = [*items[:10], it, *items[10:]]
        assert plan_item_texts(rows, *_degrees(rows)) is None
    assert plan_item_texts([], [], []) == []


@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_plan_text_with_random_items_is_the_document(hand_plan, firmware):
    """plan_text of a mission with random items is the generic rendering of its document."""
    m = fleet_missions(hand_plan, SamplingParams(firmware=firmware))[0]
    rng = np.random.default_rng(11)
    items = tuple(_random_items(rng, 300))
    mission = replace(
        m,
        items=items,
        arrival=tuple(range(300)),
        departure=tuple(range(300)),
        labels=("",) * 300,
        enu=np.zeros((300, 3)),
    )
    assert plan_text(mission) == dumps(plan_document(mission), depth=3) + "\n"
    assert plan_text(mission) == _plain_dumps(plan_document(mission), 3, 4) + "\n"


def _old_waypoint_features(m, attribution):
    """The waypoint features and mission line as first written: item by item."""
    feats, line = [], []
    lat = np.round(np.array([it.x for it in m.items]) / 1e7, 8).tolist()
    lon = np.round(np.array([it.y for it in m.items]) / 1e7, 8).tolist()
    for k, it in enumerate(m.items):
        if not it.has_position or (m.has_home_item and k == 0):
            continue
        line.append([lon[k], lat[k]])
        props = {
            "layer": "waypoint",
            "uav": m.uav,
            "seq": it.seq,
            "command": it.command,
            "label": m.labels[k],
            "alt_m": it.z,
            "alt_frame": m.alt_frame,
            "hold_s": it.param1 if it.command == 16 else 0.0,
            "t_arrival": m.arrival[k],
            "t_departure": m.departure[k],
        }
        if attribution:
            props["attribution"] = attribution
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": line[-1]},
                "properties": props,
            }
        )
    return feats, line


@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
@pytest.mark.parametrize("attribution", [None, "© OpenStreetMap contributors"])
def test_routes_waypoints_are_the_item_by_item_ones(make_hand_plan, firmware, attribution):
    """The waypoint features and mission lines equal the item-by-item ones, and write alike."""
    plan = make_hand_plan(1)
    plan = replace(plan, scenario=replace(plan.scenario, attribution=attribution))
    missions = fleet_missions(plan, SamplingParams(firmware=firmware))
    doc = geojson.routes_document(plan, missions)
    for m in missions:
        ref, line = _old_waypoint_features(m, attribution)
        got = [
            f
            for f in doc["features"]
            if f["properties"]["layer"] == "waypoint" and f["properties"]["uav"] == m.uav
        ]
        assert got == ref
        mission_line = [
            f
            for f in doc["features"]
            if f["properties"]["layer"] == "mission" and f["properties"]["uav"] == m.uav
        ]
        assert mission_line[0]["geometry"]["coordinates"] == line
    assert dumps(doc, depth=2, indent=1) == _plain_dumps(doc, 2, 1)


@pytest.mark.parametrize("enabled", [True, False])
def test_routes_document_restores_the_collector(hand_plan, enabled):
    """Building the document leaves the garbage collector as it found it."""
    missions = fleet_missions(hand_plan, SamplingParams())
    was = gc.isenabled()
    try:
        gc.enable() if enabled else gc.disable()
        geojson.routes_document(hand_plan, missions)
        assert gc.isenabled() == enabled
    finally:
        gc.enable() if was else gc.disable()


def _json_items(rng: np.random.Generator, n: int) -> list[dict]:
    """``.plan`` SimpleItems as a file may hold them: ints and nulls among the params."""
    out = []
    for it in _random_items(rng, n):
        d = json.loads(_items_text((it,))[0])
        p = d["params"]
        for j in range(7):
            r = rng.random()
            if r < 0.1 and j not in (4, 5):
                p[j] = None
            elif r < 0.2 and p[j] is not None and abs(p[j]) < 1e15:
                p[j] = round(p[j])  # a JSON int
        out.append(d)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_plan_reader_columns_read_what_items_one_by_one_read(
    tmp_path, monkeypatch, hand_plan, seed
):
    """read_qgc_plan's column path gives the items its per-item path gives."""
    m = fleet_missions(hand_plan, SamplingParams())[0]
    doc = plan_document(m)
    doc["mission"]["items"] = _json_items(np.random.default_rng(seed), 400)
    path = tmp_path / "r.plan"
    path.write_text(json.dumps(doc))
    fast = qgc_plan.read_qgc_plan(path)
    monkeypatch.setattr(qgc_plan, "plan_items", lambda raw: None)
    slow = qgc_plan.read_qgc_plan(path)
    assert len(fast.items) == 400
    assert repr(fast.items) == repr(slow.items)  # (repr: NaN equal to NaN, types and -0.0 seen)


@pytest.mark.parametrize("seed", range(4))
def test_wpl_reader_columns_read_what_lines_one_by_one_read(tmp_path, monkeypatch, seed):
    """read_wpl's column path gives the rows its per-line path gives (comments, blank lines)."""
    rng = np.random.default_rng(seed)
    rows = [replace(it, x=it.x // 2, y=it.y // 2) for it in _random_items(rng, 300)]
    lines = wpl.wpl_text(rows).split("\n")
    lines.insert(5, "# a comment")
    lines.insert(9, "")
    path = tmp_path / "r.waypoints"
    path.write_text("\n".join(lines))
    fast = wpl.read_wpl(path)
    monkeypatch.setattr(wpl, "wpl_items", lambda data, frames: None)
    slow = wpl.read_wpl(path)
    assert len(fast) == 300
    assert repr(fast) == repr(slow)  # (repr: NaN equal to NaN, types and -0.0 seen)
