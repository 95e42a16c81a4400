"""The export folder: all files at once, never half-written, refusals, and ``gcsplan export``."""

from __future__ import annotations

import dataclasses
import json
import re

import pytest

from gcsplan.cli import main
from gcsplan.errors import ExportError
from gcsplan.planning.model import UavPlan, Waypoint
from gcsplan.planning.plan_io import save_plan
from mission_export import export as export_mod
from mission_export.export import export_fleet

EXPECTED = {
    "fleet.json",
    "plan.json",
    "routes.geojson",
    *(f"uav{i}{suffix}" for i in (1, 2, 3) for suffix in (".plan", ".waypoints", "_setpoints.csv")),
}


def test_writes_every_file_and_nothing_else(tmp_path, hand_plan):
    """The folder holds the manifest, the plan, routes and three files per UAV; no temporary
    is left."""
    result = export_fleet(hand_plan, tmp_path / "out")
    assert set(result.files) == EXPECTED
    assert {p.name for p in (tmp_path / "out").iterdir()} == EXPECTED
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    for p in (tmp_path / "out").iterdir():
        assert p.stat().st_mode & 0o044  # readable by others like any exported file


def test_plan_json_is_the_exported_plan(tmp_path, hand_plan):
    """OUT/plan.json reads back (plan_io) as the plan exported, and the manifest lists it."""
    from gcsplan.planning.plan_io import load_plan, plan_to_dict

    export_fleet(hand_plan, tmp_path / "out")
    back = load_plan(tmp_path / "out" / "plan.json")
    assert plan_to_dict(back) == plan_to_dict(hand_plan)
    doc = json.loads((tmp_path / "out" / "fleet.json").read_text())
    assert doc["files"]["plan"] == "plan.json"


def test_non_empty_out_refused_then_replaced_with_force(tmp_path, hand_plan):
    """A non-empty OUT is left alone without force; with force it is replaced as a whole."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(ExportError, match=r"not empty .*--force"):
        export_fleet(hand_plan, out)
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    export_fleet(hand_plan, out, force=True)
    assert {p.name for p in out.iterdir()} == EXPECTED
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_empty_out_is_used(tmp_path, hand_plan):
    """An existing empty folder is filled without --force."""
    (tmp_path / "out").mkdir()
    export_fleet(hand_plan, tmp_path / "out")
    assert {p.name for p in (tmp_path / "out").iterdir()} == EXPECTED


def test_out_that_is_a_file(tmp_path, hand_plan):
    """OUT naming a file is refused even with force."""
    (tmp_path / "out").write_text("x")
    with pytest.raises(ExportError, match="not a folder"):
        export_fleet(hand_plan, tmp_path / "out", force=True)


@pytest.mark.parametrize("force", [False, True])
def test_failure_midway_leaves_out_untouched(tmp_path, hand_plan, monkeypatch, force):
    """A writer failing after others wrote leaves OUT as it was and no temporary folder."""
    out = tmp_path / "out"
    if force:
        out.mkdir()
        (out / "old.plan").write_text("old")

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(export_mod, "write_routes", boom)
    with pytest.raises(OSError, match="disk full"):
        export_fleet(hand_plan, out, force=force)
    if force:
        assert [p.name for p in out.iterdir()] == ["old.plan"]
        assert [p.name for p in tmp_path.iterdir()] == ["out"]
    else:
        assert list(tmp_path.iterdir()) == []


def test_swap_without_renameat2(tmp_path, hand_plan, monkeypatch):
    """Where the atomic exchange is missing, two renames still replace OUT completely."""
    monkeypatch.setattr(export_mod, "_exchange", lambda a, b: False)
    out = tmp_path / "out"
    out.mkdir()
    (out / "stale.csv").write_text("x")
    export_fleet(hand_plan, out, force=True)
    assert {p.name for p in out.iterdir()} == EXPECTED
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def _replace_uav(plan, uav_id, **changes):
    uavs = tuple(dataclasses.replace(u, **changes) if u.id == uav_id else u for u in plan.uavs)
    return dataclasses.replace(plan, uavs=uavs)


def test_refuses_plans_that_break_limits(tmp_path, hand_plan):
    """No trajectory, a reported or a real limit breach: ExportError naming UAV and limit."""
    s = hand_plan.scenario
    cases = [
        (_replace_uav(hand_plan, 2, trajectory=None), "UAV 2: the plan has no trajectory"),
        (_replace_uav(hand_plan, 3, max_speed=9.0), r"UAV 3: the plan reports speed 9.000 m/s"),
        (_replace_uav(hand_plan, 1, max_acceleration=4.0), "UAV 1: the plan reports acceleration"),
        (
            dataclasses.replace(hand_plan, scenario=dataclasses.replace(s, cruise_speed=3.0)),
            r"UAV 1: the plan reports speed .* above the cruise limit 3 m/s",
        ),
        (
            dataclasses.replace(
                _replace_uav(hand_plan, 1, max_speed=None),
                scenario=dataclasses.replace(s, cruise_speed=3.0),
            ),
            r"UAV 1: its trajectory reaches .* above the cruise limit 3 m/s",
        ),
        (
            dataclasses.replace(hand_plan, scenario=dataclasses.replace(s, challenging_speed=0.5)),
            r"UAV 1: as son of zone 'Z1' it flies .* above the challenging-zone limit",
        ),
        (
            dataclasses.replace(hand_plan, metrics={"limit_violations": ["UAV 2 speed"]}),
            "reports broken limits",
        ),
    ]
    for plan, pattern in cases:
        with pytest.raises(ExportError, match=pattern):
            export_fleet(plan, tmp_path / "out")
        assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ the command


def test_cli_exports_a_plan(tmp_path, hand_plan, capsys):
    """`gcsplan export PLAN.json --out OUT` writes the folder and prints a table and the files."""
    plan_path = save_plan(hand_plan, tmp_path / "plan.json")
    assert (
        main(
            [
                "export",
                str(plan_path),
                "--out",
                str(tmp_path / "out"),
                "--firmware",
                "ardupilot",
                "--sync",
                "delays",
                "--start-utc",
                "2025-06-01T10:00:00Z",
                "--rate",
                "10",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "exported 3 UAVs" in printed and "Z1 son" in printed and "uav3.waypoints" in printed
    assert "© OpenStreetMap contributors" in printed
    doc = json.loads((tmp_path / "out" / "fleet.json").read_text())
    assert (doc["firmware"], doc["sync"], doc["setpoint_rate_hz"]) == ("ardupilot", "delays", 10.0)


def test_cli_sysids_name_each_uavs_vehicle(tmp_path, hand_plan, capsys):
    """`--sysids 21,7,12` gives UAVs 1, 2, 3 those MAVLink system ids in fleet.json."""
    plan_path = save_plan(hand_plan, tmp_path / "plan.json")
    out = tmp_path / "out"
    assert main(["export", str(plan_path), "--out", str(out), "--sysids", "21,7,12"]) == 0
    doc = json.loads((out / "fleet.json").read_text())
    assert {u["id"]: u["sysid"] for u in doc["uavs"]} == {1: 21, 2: 7, 3: 12}


@pytest.mark.parametrize(
    ("extra", "pattern"),
    [
        ([], "not empty"),
        (["--force", "--sync", "delays"], "--start-utc"),
        (["--force", "--sync", "delays", "--start-utc", "2025-06-01T10:00:00"], "no time zone"),
        (["--force", "--start-utc", "yesterday"], "not an ISO 8601 time"),
        (["--force", "--uavs", "5"], "--uavs 5: .* is a plan for 3 UAVs"),
        (["--force", "--tolerance", "5"], "below the plan's safety margin"),
        (["--force", "--rate", "0"], "--rate"),
        (["--force", "--track-margin", "2"], "track_margin"),
        (["--force", "--stop-hold", "-1"], "stop_hold"),
        (["--force", "--sysids", "4,5"], "2 ids for 3 UAVs"),
        (["--force", "--sysids", "4,4,5"], "distinct"),
        (["--force", "--sysids", "1,2,300"], "300 is not a MAVLink system id"),
        (["--force", "--sysids", "a,b,c"], "integers separated by commas"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, hand_plan, capsys, extra, pattern):
    """Bad options or a used OUT: exit 2 and one line on stderr, OUT unchanged."""
    plan_path = save_plan(hand_plan, tmp_path / "plan.json")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep").write_text("k")
    capsys.readouterr()
    assert main(["export", str(plan_path), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gcsplan: error: ")
    assert re.search(pattern, err), err
    assert [p.name for p in out.iterdir()] == ["keep"]


def test_cli_bad_plan_file(tmp_path, capsys):
    """A broken plan JSON is one error line naming the file."""
    bad = tmp_path / "plan.json"
    bad.write_text("{not json")
    assert main(["export", str(bad), "--out", str(tmp_path / "out")]) == 2
    assert f"{bad}: invalid JSON" in capsys.readouterr().err


def test_idle_uav_gets_no_files(tmp_path, hand_plan):
    """A UAV that never leaves its slot (no trajectory) is listed as idle and gets no files."""
    idle = UavPlan(
        id=4,
        waypoints=(Waypoint("slot", (15.0, 0.0, 0.0), 0.0, 0.0),),
        path_length=0.0,
        flight_time=0.0,
        home=(15.0, 0.0, 0.0),
    )
    plan = dataclasses.replace(hand_plan, uavs=(*hand_plan.uavs, idle))
    result = export_fleet(plan, tmp_path / "out")
    assert result.idle == (4,) and set(result.files) == EXPECTED
    doc = json.loads((tmp_path / "out" / "fleet.json").read_text())
    assert doc["idle_uavs"] == [4] and [u["id"] for u in doc["uavs"]] == [1, 2, 3]
    only_idle = dataclasses.replace(hand_plan, uavs=(idle,))
    with pytest.raises(ExportError, match="no UAV of the plan has anything to fly"):
        export_fleet(only_idle, tmp_path / "out2")
