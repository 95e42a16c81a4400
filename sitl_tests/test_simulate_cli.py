"""``gcsplan simulate`` on the command line: progress, the check table, exit codes, bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from gcsplan.cli import main
from sitl_tests.test_simulate_hand import _export


@pytest.fixture(scope="module")
def hand_px4(tmp_path_factory) -> Path:
    """The hand-made plan exported for PX4, with its plan.json."""
    return _export(tmp_path_factory.mktemp("cli"), 2, "px4")


def test_failing_check_exits_1_and_says_why(hand_px4: Path, capsys) -> None:
    """The hand-made plan crosses N2's margin: exit 1, the table, and the failure named."""
    code = main(["simulate", str(hand_px4), "--speedup", "50", "--status", "30"])
    out, err = capsys.readouterr()
    assert code == 1, err
    assert err == ""
    assert "verified (mission" in out  # the upload lines
    assert out.count("landed and disarmed") == 3
    assert "uav1   item" in out  # progress lines while flying
    table = out[out.index("Challenging zones") :]
    assert table.count("\nZ1 ") == 3
    assert "check FAILED" in table and "uav1: " in table and "inside N2" in table
    assert "data: © OpenStreetMap contributors" in table


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--mode", "manual"], "--mode: expected one of 'mission'"),
        (["--flavour", "ardupilot"], "exported for px4 (re-export with --firmware ardupilot)"),
        (["--speedup", "1000"], "--speedup: expected 1..200"),
        (["--plan", "/nonexistent/plan.json"], "/nonexistent/plan.json"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(hand_px4: Path, capsys, extra, message) -> None:
    """Wrong options are refused before anything flies: one line on stderr, exit 2."""
    code = main(["simulate", str(hand_px4), *extra])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("gcsplan: error: ")
    assert message in err


def test_folder_without_plan(hand_px4: Path, tmp_path: Path, capsys) -> None:
    """A folder without plan.json and no --plan: exit 2 telling what to pass."""
    bare = tmp_path / "bare"
    shutil.copytree(hand_px4, bare)
    (bare / "plan.json").unlink()
    assert main(["simulate", str(bare)]) == 2
    assert "--plan PLAN.json" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path / "missing")]) == 2
    assert "not an export folder" in capsys.readouterr().err
