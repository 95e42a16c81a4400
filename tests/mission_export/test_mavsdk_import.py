"""Independent readers: MAVSDK's mission importers and pymavlink's mavwp read our files as we meant.

MAVSDK's ``mission_raw`` importers need a ``System``. A ``raw://`` connection fed one encoded
HEARTBEAT per system id gives two of them without any vehicle or socket: sysid 1 announces
itself as PX4, sysid 2 as ArduPilot (the importers insert home for ArduPilot).
"""

from __future__ import annotations

import math
import os
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavwp
from pymavlink.dialects.v20 import common as mavlink

from mission_export.export import ExportParams, export_fleet
from mission_export.sampling import SamplingParams, fleet_missions
from mission_export.wpl import wpl_rows

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw, MissionRawError  # noqa: E402

START = "2025-06-01T10:00:00Z"


class _Sink:
    def write(self, data: bytes) -> None:
        pass


@pytest.fixture(scope="module")
def importers():
    """MissionRaw plugins of a PX4 and an ArduPilot System on a raw:// connection."""
    cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    sdk = mavsdk.Mavsdk(cfg)
    assert int(sdk.add_any_connection("raw://")) == 0
    kinds = {1: mavlink.MAV_AUTOPILOT_PX4, 2: mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA}
    for sysid, autopilot in kinds.items():
        enc = mavlink.MAVLink(_Sink(), srcSystem=sysid, srcComponent=1)
        hb = enc.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, autopilot, 0, 0, 0)
        sdk.pass_received_raw_bytes(hb.pack(enc))
    deadline = time.monotonic() + 5.0
    while sdk.system_count() < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    systems = {s.get_system_id(): s for s in sdk.get_systems()}
    assert set(systems) == {1, 2}
    plugins = {"px4": MissionRaw(systems[1]), "ardupilot": MissionRaw(systems[2])}
    yield plugins
    sdk.destroy()


def _same_float(a: float, b: float, tol: float = 0.0) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol


def _assert_same(theirs, ours, where: str) -> None:
    """Commands, frames, params exact (float32); lat/lon within 1e-7 deg; alt within 1 cm."""
    assert len(theirs) == len(ours), where
    for a, b in zip(theirs, ours, strict=True):
        w = f"{where} seq {b.seq}"
        assert (a.command, a.frame, a.autocontinue, a.mission_type) == (
            b.command,
            b.frame,
            b.autocontinue,
            b.mission_type,
        ), w
        for pa, pb in zip((a.param1, a.param2, a.param3, a.param4), b.params, strict=True):
            assert _same_float(pa, pb), (w, pa, pb)
        assert abs(a.x - b.x) <= 1 and abs(a.y - b.y) <= 1, w
        assert abs(a.z - b.z) <= 0.01, w


@pytest.mark.parametrize("seed", range(2))
@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
@pytest.mark.parametrize("sync", ["speeds", "delays"])
def test_mavsdk_imports_plan(tmp_path, importers, make_hand_plan, seed, firmware, sync):
    """MAVSDK's QGC importer gives back our upload list, fence and (empty) rally points."""
    from datetime import datetime

    plan = make_hand_plan(seed)
    start = datetime.fromisoformat(START) if sync == "delays" else None
    params = SamplingParams(
        firmware=firmware, sync=sync, start_utc=start, alt_frame="amsl" if seed == 2 else "relative"
    )
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=params))
    for m in fleet_missions(plan, params):
        data = importers[firmware].import_qgroundcontrol_mission(
            str(tmp_path / "out" / f"uav{m.uav}.plan")
        )
        theirs = list(data.mission_items)
        if firmware == "ardupilot":
            # MAVSDK inserts home from plannedHomePosition (frame GLOBAL_INT); ours is frame GLOBAL.
            home, ours_home = theirs.pop(0), m.items[0]
            assert (home.command, home.x, home.y) == (16, ours_home.x, ours_home.y)
            assert abs(home.z - ours_home.z) <= 0.01
            _assert_same(theirs, m.items[1:], f"UAV {m.uav}")
        else:
            _assert_same(theirs, m.items, f"UAV {m.uav}")
        _assert_same(list(data.geofence_items), m.fence_items, f"UAV {m.uav} fence")
        assert list(data.rally_items) == []


@pytest.mark.parametrize("seed", range(3))
def test_mavsdk_imports_waypoints(tmp_path, importers, make_hand_plan, seed):
    """MAVSDK's Mission Planner importer reads every row of our .waypoints, home first."""
    plan = make_hand_plan(seed)
    export_fleet(plan, tmp_path / "out")
    for m in fleet_missions(plan, SamplingParams()):
        path = str(tmp_path / "out" / f"uav{m.uav}.waypoints")
        rows = wpl_rows(m)
        _assert_same(
            list(importers["px4"].import_mission_planner_mission(path).mission_items),
            rows,
            f"UAV {m.uav}",
        )
        # For ArduPilot MAVSDK adds one more home row in front (a copy of row 0, frame 5).
        ap = list(importers["ardupilot"].import_mission_planner_mission(path).mission_items)
        _assert_same(ap[1:], rows, f"UAV {m.uav} (ArduPilot)")


def test_mavsdk_rejects_crlf_waypoints(tmp_path, importers, hand_plan):
    """The reason for LF line ends: MAVSDK refuses the same file with CR LF."""
    export_fleet(hand_plan, tmp_path / "out")
    text = (tmp_path / "out" / "uav1.waypoints").read_text()
    importers["px4"].import_mission_planner_mission_from_string(text)
    with pytest.raises(MissionRawError):
        importers["px4"].import_mission_planner_mission_from_string(text.replace("\n", "\r\n"))


def test_mavsdk_rejects_plan_without_rally_points(tmp_path, importers, hand_plan):
    """The reason rallyPoints is always written: MAVSDK refuses a .plan without it."""
    import json

    export_fleet(hand_plan, tmp_path / "out")
    doc = json.loads((tmp_path / "out" / "uav1.plan").read_text())
    importers["px4"].import_qgroundcontrol_mission_from_string(json.dumps(doc))
    del doc["rallyPoints"]
    with pytest.raises(MissionRawError):
        importers["px4"].import_qgroundcontrol_mission_from_string(json.dumps(doc))


@pytest.mark.parametrize("seed", range(3))
def test_mavwp_loads_waypoints(tmp_path, make_hand_plan, seed):
    """pymavlink's MAVWPLoader reads our rows: same commands, frames, params, positions."""
    plan = make_hand_plan(seed)
    export_fleet(
        plan, tmp_path / "out", ExportParams(sampling=SamplingParams(firmware="ardupilot"))
    )
    for m in fleet_missions(plan, SamplingParams(firmware="ardupilot")):
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(tmp_path / "out" / f"uav{m.uav}.waypoints"))
        rows = wpl_rows(m)
        assert n == len(rows) == len(m.items)  # ArduPilot: the rows are the upload list
        for k, ours in enumerate(rows):
            w = loader.wp(k)
            assert (w.seq, w.command, w.frame, w.current, w.autocontinue) == (
                ours.seq,
                ours.command,
                ours.frame,
                ours.current,
                ours.autocontinue,
            )
            for pa, pb in zip((w.param1, w.param2, w.param3, w.param4), ours.params, strict=True):
                assert _same_float(pa, pb, 1e-6 * max(1.0, abs(pb))), (k, pa, pb)
            if ours.frame in (0, 3):
                assert abs(w.x - ours.x / 1e7) <= 1e-7 and abs(w.y - ours.y / 1e7) <= 1e-7
            assert abs(w.z - ours.z) <= 0.01
