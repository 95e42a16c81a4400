"""The command line: ``gcsplan keygen``, ``gcsplan autopilot --signing-key`` in its own
process, and ``gcsplan stream`` flying an export folder against it with the same key."""

from __future__ import annotations

import importlib.util
import os
import re
import stat
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from gcsplan.cli import main
from mission_export.export import ExportParams, export_fleet
from mission_export.manifest import read_manifest

_CONFTEST = Path(__file__).resolve().parents[1] / "tests" / "mission_export" / "conftest.py"


def hand_plan() -> Any:
    spec = importlib.util.spec_from_file_location("hand_plan_fixture", _CONFTEST)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build_hand_plan(0)


def test_keygen_writes_0600_and_refuses_to_overwrite(tmp_path: Path, capsys: Any) -> None:
    """keygen: exit 0, a 0600 file of 64 hex digits; again without --force: exit 2 and one
    line on stderr naming the file; with --force: a different key."""
    key = tmp_path / "fleet.key"
    assert main(["keygen", str(key)]) == 0
    first = key.read_text()
    assert re.fullmatch(r"[0-9a-f]{64}\n", first)
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    assert "fingerprint" in capsys.readouterr().out
    assert main(["keygen", str(key)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(key) in err and "--force" in err
    assert key.read_text() == first
    assert main(["keygen", str(key), "--force"]) == 0
    assert key.read_text() != first


def test_stream_bad_input_is_one_line(tmp_path: Path, capsys: Any) -> None:
    """A missing folder, a bad rate or a key file others can read: exit 2, one line, no
    traceback."""
    assert main(["stream", str(tmp_path / "none"), "--connect", "udpout:127.0.0.1:9"]) == 2
    assert "no such export folder" in capsys.readouterr().err
    out = tmp_path / "out"
    export_fleet(hand_plan(), out, ExportParams(rate=20.0))
    assert main(["stream", str(out), "--connect", "udpout:127.0.0.1:9", "--rate", "1"]) == 2
    assert "--rate" in capsys.readouterr().err
    loose = tmp_path / "loose.key"
    loose.write_text("ab" * 32 + "\n")
    os.chmod(loose, 0o644)
    args = ["stream", str(out), "--connect", "udpout:127.0.0.1:9", "--signing-key", str(loose)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "chmod 600" in err and "Traceback" not in err


def test_stream_flies_a_signed_autopilot_process(tmp_path: Path, capsys: Any) -> None:
    """One UAV of an export, streamed by ``gcsplan stream --signing-key`` to a ``gcsplan
    autopilot --signing-key`` process (both at 10x): exit 0, the vehicle engaged, flew its
    track and landed; the vehicle printed no refusal."""
    out = tmp_path / "out"
    export_fleet(hand_plan(), out, ExportParams(rate=20.0))
    uav = read_manifest(out / "fleet.json").uavs[1]
    key = tmp_path / "k.key"
    assert main(["keygen", str(key)]) == 0
    home = f"{uav.home_lat:.9f},{uav.home_lon:.9f},{uav.home_alt_amsl:.3f}"
    cmd = [sys.executable, "-m", "gcsplan.cli", "autopilot", "--listen", "udpin:127.0.0.1:0"]
    cmd += ["--sysid", str(uav.sysid), "--home", home, "--speedup", "10"]
    cmd += ["--signing-key", str(key)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        banner = proc.stdout.readline()
        port = re.search(r"udpin:127\.0\.0\.1:(\d+)", banner)
        assert port is not None and "signed" in banner, banner
        capsys.readouterr()
        argv = ["stream", str(out), "--uav", str(uav.id), "--connect"]
        argv += [f"udpout:127.0.0.1:{port.group(1)}", "--speedup", "10", "--progress", "none"]
        argv += ["--signing-key", str(key)]
        t0 = time.monotonic()
        code = main(argv)
        printed = capsys.readouterr().out
        assert code == 0, printed
        assert f"uav {uav.id} sysid {uav.sysid}: done" in printed and "landed" in printed
        assert time.monotonic() - t0 < 60
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=10)
    assert "rejected" not in err, err[-2000:]
    assert "armed in OFFBOARD" in err and "auto-disarmed after landing" in err


@pytest.mark.parametrize("env", [True, False])
def test_key_from_the_environment(tmp_path: Path, capsys: Any, env: bool) -> None:
    """$GCSPLAN_SIGNING_KEY names the key file when --signing-key is not given: stream with a
    wrong key path in it fails with one line naming the variable."""
    out = tmp_path / "out"
    export_fleet(hand_plan(), out, ExportParams(rate=20.0))
    args = ["stream", str(out), "--connect", "udpout:127.0.0.1:9"]
    old = os.environ.get("GCSPLAN_SIGNING_KEY")
    os.environ["GCSPLAN_SIGNING_KEY"] = str(tmp_path / "missing.key") if env else ""
    try:
        if env:
            assert main(args) == 2
            assert "$GCSPLAN_SIGNING_KEY" in capsys.readouterr().err
        else:  # an empty variable is no key: the stream starts (and finds no vehicle)
            assert main([*args, "--connect-timeout", "0.5", "--progress", "none"]) == 2
            assert "no heartbeat" in capsys.readouterr().err
    finally:
        if old is None:
            os.environ.pop("GCSPLAN_SIGNING_KEY", None)
        else:
            os.environ["GCSPLAN_SIGNING_KEY"] = old
