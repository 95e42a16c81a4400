"""``gcsplan start`` against simulated vehicles over UDP: all start together, or none does."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from gcsplan.cli import main
from mission_export.autopilot import Fleet
from mission_export.autopilot.vehicle import FlightMode
from mission_export.sim.inputs import load_inputs
from mission_export.sim.params import SimParams, vehicle_params
from sitl_tests.test_simulate_hand import _export


@pytest.fixture(scope="module")
def export(tmp_path_factory) -> Path:
    """The hand-made plan exported for PX4."""
    return _export(tmp_path_factory.mktemp("start"), 0, "px4")


def _fleet(out: Path, moved: int | None = None) -> Fleet:
    """One simulated vehicle per UAV at its home; UAV ``moved`` stands 10 m north of it."""
    inputs = load_inputs(out)
    params = []
    for u in inputs.uavs:
        vp = vehicle_params(inputs, u, SimParams())
        if u.id == moved:
            lat, lon, alt = vp.home
            vp = replace(vp, home=(lat + 10.0 / 111_320.0, lon, alt))
        params.append(vp)
    return Fleet(params).start()


def _urls(fleet: Fleet) -> list[str]:
    return [v.url for v in fleet.vehicles]


def _run(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_uploaded_fleet_starts_together(export: Path, capsys) -> None:
    """After gcsplan upload, every vehicle is checked, armed and flying its mission."""
    with _fleet(export) as fleet:
        urls = _urls(fleet)
        upload = ["upload", str(export), "--connect", *urls, "--progress", "none"]
        code, out, _ = _run(upload, capsys)
        assert code == 0, out
        code, out, err = _run(["start", str(export), "--connect", *urls], capsys)
        assert code == 0, out + err
        assert out.count("mission started") == 3 and "3 of 3 missions started" in out
        for v in fleet.vehicles:
            assert v.armed and v.mode == FlightMode.MISSION


@pytest.mark.parametrize("case", ["moved", "no-mission"])
def test_one_vehicle_not_ready_starts_none(export: Path, capsys, case: str) -> None:
    """A vehicle 10 m from its slot, or one holding no mission: exit 1, it is named with the
    reason, and no vehicle is armed."""
    with _fleet(export, moved=2 if case == "moved" else None) as fleet:
        urls = _urls(fleet)
        if case == "moved":
            code, out, _ = _run(
                ["upload", str(export), "--connect", *urls, "--progress", "none"], capsys
            )
            assert code == 0, out
        else:  # UAVs 1 and 3 only
            three = ["--connect", urls[0], urls[1], urls[2], "--uav", "1", "--progress", "none"]
            code, out, _ = _run(["upload", str(export), *three], capsys)
            assert code == 2  # three URLs for one UAV: refused before anything is sent
            for uav, url in ((1, urls[0]), (3, urls[2])):
                code, out, _ = _run(
                    [
                        "upload",
                        str(export),
                        "--connect",
                        url,
                        "--uav",
                        str(uav),
                        "--progress",
                        "none",
                    ],
                    capsys,
                )
                assert code == 0, out
        code, out, _ = _run(["start", str(export), "--connect", *urls], capsys)
        assert code == 1
        assert "0 of 3 missions started" in out
        bad = "uav 2 sysid 2: FAILED to check: "
        assert bad in out
        reason = out[out.index(bad) :].splitlines()[0]
        assert ("m from its home" in reason) if case == "moved" else ("not this export" in reason)
        assert not any(v.armed for v in fleet.vehicles)
