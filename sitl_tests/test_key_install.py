"""Installing a signing key over UDP with SETUP_SIGNING: the vehicle then signs with the new
key and refuses what is not signed with it; a wrong old key installs nothing."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from gcsplan.cli import main
from gcsplan.errors import ParameterError
from mission_export.autopilot import Fleet, VehicleParams
from mission_export.export import export_fleet
from mission_export.link.connection import ConnectionParams, MavConnection
from mission_export.link.key_install import KeyInstallParams, install_key
from mission_export.link.signing import SigningParams, connection_signing, read_key

KEY = bytes.fromhex("5e" * 16 + "a7" * 16)
NEW = bytes.fromhex("3c" * 32)
OTHER = bytes.fromhex("11" * 32)
_CONFTEST = Path(__file__).resolve().parents[1] / "tests" / "mission_export" / "conftest.py"
QUICK = KeyInstallParams(heartbeat_timeout=3.0, verify_timeout=1.0, attempts=2)


def hears(url: str, sysid: int, key: bytes | None, timeout: float = 1.5) -> bool:
    """Whether a connection signing (and accepting only) with ``key`` hears the vehicle."""
    hook = None if key is None else connection_signing(SigningParams(key, 7))
    with MavConnection(url, ConnectionParams(heartbeat_timeout=timeout), signing=hook) as conn:
        try:
            conn.wait_vehicle(sysid)
            return True
        except Exception:
            return False


@pytest.mark.parametrize("old", [None, KEY])
def test_key_installed_and_verified(old: bytes | None) -> None:
    """On an unsigned vehicle, or one signing with KEY (our message signed with it), the new key
    is installed: the result says verified, the vehicle is heard with the new key only, and a
    second vehicle of the fleet, not addressed, keeps what it had."""
    params = VehicleParams(signing=None if old is None else SigningParams(old))
    fleet = Fleet.launch(2, params, speedup=5.0)
    try:
        v1, v2 = fleet.vehicles
        got = install_key(v1.url, v1.sysid, NEW, "uav 1", old_key=old, params=QUICK)
        assert got.verified and got.sent >= 1, got.line()
        assert "verified" in got.line() and "FAILED" not in got.line()
        assert hears(v1.url, v1.sysid, NEW)
        assert not hears(v1.url, v1.sysid, old)
        assert hears(v2.url, v2.sysid, old) and not hears(v2.url, v2.sysid, NEW)
    finally:
        fleet.stop()


def test_wrong_old_key_installs_nothing() -> None:
    """A SETUP_SIGNING signed with a key the vehicle does not have is refused: FAILED after
    every attempt, and the vehicle still signs with its own key."""
    fleet = Fleet.launch(1, VehicleParams(signing=SigningParams(KEY)), speedup=5.0)
    try:
        (v,) = fleet.vehicles
        got = install_key(v.url, v.sysid, NEW, old_key=OTHER, params=QUICK)
        assert not got.verified and "FAILED" in got.line()
        assert hears(v.url, v.sysid, KEY) and not hears(v.url, v.sysid, NEW)
    finally:
        fleet.stop()


def test_all_zero_key_is_refused() -> None:
    """The all-zero key means "signing off" to autopilots: refused before anything is sent."""
    with pytest.raises(ParameterError, match="all-zero key"):
        install_key("udpout:127.0.0.1:9", 1, bytes(32))


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The hand-made three-UAV plan exported (for its fleet.json)."""
    spec = importlib.util.spec_from_file_location("hand_plan_fixture", _CONFTEST)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path_factory.mktemp("keys") / "out"
    export_fleet(module.build_hand_plan(0), out)
    return out


def test_cli_installs_on_every_vehicle(
    exported: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """gcsplan install-key: every UAV's vehicle verified, exit 0, and each then signs with the
    key file's key; with a key file others can read, one line naming it and exit 2."""
    key_file = tmp_path / "fleet.key"
    assert main(["keygen", str(key_file)]) == 0
    fleet = Fleet.launch(3, VehicleParams(), speedup=5.0)
    try:
        urls = [v.url for v in fleet.vehicles]
        capsys.readouterr()
        assert main(["install-key", str(exported), "--key", str(key_file), "--connect", *urls]) == 0
        out = capsys.readouterr().out
        assert out.count(": verified (key ") == 3 and "3 of 3 vehicles sign with key" in out
        key = read_key(key_file)
        assert all(hears(v.url, v.sysid, key) for v in fleet.vehicles)
    finally:
        fleet.stop()
    key_file.chmod(0o644)
    assert main(["install-key", str(exported), "--key", str(key_file), "--connect", urls[0]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(key_file) in err[0] and "other users" in err[0]
