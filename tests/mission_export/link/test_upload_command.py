"""``gcsplan upload`` end to end: an exported folder, simulated vehicles on loopback UDP."""

from __future__ import annotations

import socket

import pytest

from gcsplan.cli import main
from mission_export.autopilot import Fleet, VehicleParams
from mission_export.export import ExportParams, export_fleet
from mission_export.qgc_plan import read_qgc_plan
from mission_export.sampling import SamplingParams


def same(a, b):
    """Items equal in what the protocol carries (float32 params, NaN == NaN; current ignored)."""
    import numpy as np

    if len(a) != len(b):
        return False
    ints = lambda items: [(i.command, i.frame, i.autocontinue, i.x, i.y) for i in items]  # noqa: E731
    flts = lambda items: np.float32([[i.param1, i.param2, i.param3, i.param4, i.z] for i in items])  # noqa: E731
    return ints(a) == ints(b) and np.array_equal(flts(a), flts(b), equal_nan=True)


def consecutive_free_ports(n: int) -> int:
    """A base port such that base .. base+n-1 were all free on 127.0.0.1 just now."""
    for _ in range(50):
        socks = []
        try:
            first = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(first)
            first.bind(("127.0.0.1", 0))
            base = first.getsockname()[1]
            if base + n > 65535:
                continue
            for k in range(1, n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no run of free UDP ports found")


@pytest.fixture(scope="module")
def exported(tmp_path_factory, hand_plan):
    """The hand-made three-UAV plan exported for PX4."""
    out = tmp_path_factory.mktemp("upload") / "out"
    export_fleet(hand_plan, out)
    return out


def test_upload_to_a_simulated_fleet(exported, capsys):
    """Three vehicles: mission and fence verified, exit 0, and each vehicle holds its .plan."""
    with Fleet.launch(3, VehicleParams(), speedup=1.0) as fleet:
        code = main(["upload", str(exported), "--connect", *fleet.urls, "--progress", "plain"])
        out, err = capsys.readouterr()
        assert code == 0, out + err
        lines = out.splitlines()
        assert lines[-1] == "3 of 3 vehicles verified"
        for uav, vehicle in zip((1, 2, 3), fleet.vehicles, strict=True):
            assert any(
                line.startswith(f"uav {uav} sysid {uav}: verified (mission") for line in lines
            )
            plan = read_qgc_plan(exported / f"uav{uav}.plan")
            assert same(list(vehicle.store.items(0)), list(plan.upload_items()))
            assert same(list(vehicle.store.items(1)), list(plan.fence))
        assert "uav 3  mission upload" in err


def test_connect_base_and_a_missing_vehicle(exported, capsys):
    """--connect-base numbers ports; a UAV with no vehicle fails alone and the exit status is 1."""
    base = consecutive_free_ports(3)
    # At speed-up 4 the vehicles beat 4 times a (real) second, so a 1 s heartbeat wait suffices.
    with Fleet.launch(2, VehicleParams(), speedup=4.0, base_port=base) as fleet:
        ports = fleet.ports
        assert ports == [base, base + 1]
        code = main(
            [
                "upload",
                str(exported),
                "--connect-base",
                fleet.urls[0],
                "--heartbeat-timeout",
                "1",
                "--progress",
                "none",
            ]
        )
    out = capsys.readouterr().out
    assert code == 1
    assert "uav 3 sysid 3: FAILED:" in out and f"127.0.0.1:{ports[0] + 2}: no heartbeat" in out
    assert "[mission untouched, fence untouched]" in out
    assert out.splitlines()[-1] == "2 of 3 vehicles verified"


def test_ardupilot_export_on_ardupilot_vehicles(tmp_path, hand_plan, capsys):
    """An ArduPilot export (home as item 0) verifies on ArduPilot-flavoured vehicles."""
    out = tmp_path / "ap"
    export_fleet(hand_plan, out, ExportParams(sampling=SamplingParams(firmware="ardupilot")))
    with Fleet.launch(3, VehicleParams(flavour="ardupilot"), speedup=1.0) as fleet:
        code = main(["upload", str(out), "--connect", *fleet.urls, "--progress", "none"])
    assert code == 0, capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["--connect", "udpout:127.0.0.1:9", "udpout:127.0.0.1:10"],
            "--connect: 2 URLs for 3 UAVs",
        ),
        (["--connect", "udpot:127.0.0.1:9"], "unknown scheme 'udpot' (did you mean 'udpout'?)"),
        (["--connect-base", "udpout:127.0.0.1:65534"], "port 65536 for vehicle 3 is out of range"),
        (["--uav", "7", "--connect", "udpout:127.0.0.1:9"], "--uav 7:"),
    ],
)
def test_bad_arguments_are_one_line_errors(exported, capsys, argv, message):
    """Wrong connection arguments: one error line naming the problem, exit 2, nothing sent."""
    assert main(["upload", str(exported), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gcsplan: error: ") and message in err and err.count("\n") == 1


def test_missing_folder(tmp_path, capsys):
    """A folder that does not exist is named in a one-line error."""
    assert main(["upload", str(tmp_path / "nope"), "--connect", "udpout:127.0.0.1:9"]) == 2
    assert "nope: no such export folder" in capsys.readouterr().err
