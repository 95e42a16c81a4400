"""`gcsplan scenario check` and `gcsplan scenario list` through the CLI entry point."""

from __future__ import annotations

import pytest

from gcsplan.cli import main
from gcsplan.scenario.load import load_scenario, shipped_scenarios


def test_check_default_prints_the_summary(capsys):
    """With no folder, check prints the default scenario's name, area, counts and attribution."""
    assert main(["scenario", "check"]) == 0
    out = capsys.readouterr().out
    s = load_scenario()
    assert out.startswith("scenario       helsinki-centre")
    for label in ("area", "buildings", "obstacles", "zones", "targets", "depot", "fleet",
                  "attribution"):  # fmt: skip
        assert f"\n{label:<13}  " in out, label
    assert "© OpenStreetMap contributors, ODbL 1.0" in out
    assert f"{len(s.buildings)} (height tag" in out
    assert f"targets        {len(s.targets)} (" in out
    for t in s.targets:
        assert f" {t.id} " in out
    for z in s.zones:
        row = next(line for line in out.splitlines() if line.split()[:1] == [z.id])
        assert row.split()[1] == str(z.fathers)
        for tid in z.target_ids:
            assert tid in row
    assert "lat 60.1" in out and "ENU x" in out


def test_check_by_name_and_by_folder_agree(capsys):
    """A shipped scenario's name and its folder print the same summary."""
    assert main(["scenario", "check", "paper-synthetic"]) == 0
    by_name = capsys.readouterr().out
    assert main(["scenario", "check", str(shipped_scenarios()["paper-synthetic"])]) == 0
    assert capsys.readouterr().out == by_name
    assert "zones          6 challenging" in by_name
    assert "attribution    -" in by_name


def test_list(capsys):
    """list names both shipped scenarios and marks the default."""
    assert main(["scenario", "list"]) == 0
    out = capsys.readouterr().out
    assert "helsinki-centre" in out and "(default)" in out and "paper-synthetic" in out


@pytest.mark.parametrize("argv", [["scenario", "--help"], ["scenario", "check", "--help"],
                                  ["scenario", "list", "--help"]])  # fmt: skip
def test_help(argv, capsys):
    """--help on the command and its actions prints usage and exits 0."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    assert "usage: gcsplan scenario" in capsys.readouterr().out
