"""``gcsplan plan``: the printed tables, the JSON contract and one-line errors."""

from __future__ import annotations

import json

import pytest

from gcsplan.cli import main

REQUIRED_WAYPOINT_KINDS = {"slot", "target", "father", "corner", "entry", "exit", "depot", "vertex"}


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """Run ``gcsplan plan paper-synthetic --json`` once and keep its output and file."""
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    return out


def test_plan_prints_tables_and_writes_the_json_contract(planned, capsys):
    """The command exits 0, prints the three tables and writes every key tools rely on."""
    assert main(["plan", "paper-synthetic", "--json", str(planned)]) == 0
    text = capsys.readouterr().out
    assert "Targets in order" in text and "Father(s) ID" in text and "Mission time" in text
    for stage in ("edges", "assignment", "timing"):
        assert stage in text
    d = json.loads(planned.read_text())
    assert isinstance(d["mission_time"], float) and d["mission_time"] > 0
    assert {"edges", "assignment", "timing"} <= set(d["timings"])
    served = []
    for u in d["uavs"]:
        assert {"id", "waypoints", "path_length", "flight_time"} <= set(u)
        for w in u["waypoints"]:
            assert {"kind", "id", "enu", "arrival", "departure"} <= set(w)
            assert w["kind"] in REQUIRED_WAYPOINT_KINDS
            assert len(w["enu"]) == 3 and w["departure"] >= w["arrival"]
        served += [w["id"] for w in u["waypoints"] if w["kind"] == "target"]
    assert sorted(served) == sorted(d["scenario"]["targets"])
    zones = {z["id"]: z for z in d["zones"]}
    for zs in d["scenario"]["zones"]:
        z = zones[zs["id"]]
        assert {"id", "son", "fathers", "entry", "exit"} <= set(z)
        if zs["target_ids"]:
            assert len(z["fathers"]) == zs["fathers_needed"] and z["son"] not in z["fathers"]
            assert z["exit"] > z["entry"]
        else:
            assert z["son"] is None and z["fathers"] == [] and z["entry"] is None


def test_uavs_override_and_no_improve(capsys):
    """--uavs changes the fleet and --no-improve still gives a complete plan."""
    assert main(["plan", "paper-synthetic", "--uavs", "5", "--no-improve"]) == 0
    text = capsys.readouterr().out
    assert "5 UAVs" in text
    uav_table = text.split("Challenging zones")[0]
    rows = [ln for ln in uav_table.splitlines() if ln[:3].strip().isdigit()]
    assert len(rows) == 5


def test_too_small_fleet_is_one_line_and_exit_2(capsys, tmp_path):
    """A fleet too small for a zone's fathers: exit 2, one line naming the zone, no JSON."""
    out = tmp_path / "plan.json"
    assert main(["plan", "paper-synthetic", "--uavs", "2", "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "zone e" in err[0] and "father" in err[0]
    assert not out.exists()
