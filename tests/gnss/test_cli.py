"""``gcsplan gnss`` end to end on a scenario folder: table, map, write, one-line errors."""

from __future__ import annotations

import json

import pytest

from gcsplan.cli import main

TIME = "2026-06-01T10:00:00Z"


def test_summary_table_and_write(canyon_dir, capsys):
    """The table lists the derived zone with its fathers and target; --write adds it to the file."""
    code = main(["gnss", str(canyon_dir), "--time", TIME, "--spacing", "4", "--write"])
    out, err = capsys.readouterr()
    assert code == 0
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("zone"))
    row = lines[header + 1].split()
    assert row[0] == "g1" and row[-1] == "t1" and int(row[-2]) >= 1
    assert "wrote 1 derived zone(s)" in out
    assert "gnss: 100%" in err and "\r" not in err  # plain progress when not a terminal
    features = json.loads((canyon_dir / "features.geojson").read_text())["features"]
    assert [f["properties"].get("id") for f in features].count("g1") == 1


def test_camera_needs_fewer_fathers(canyon_dir, capsys):
    """The same zone needs no more fathers with cameras (2 measurements each) than with RF."""
    fathers = {}
    for coop in ("rf-ranging", "camera"):
        assert (
            main(["gnss", str(canyon_dir), "--time", TIME, "--spacing", "4", "--coop", coop]) == 0
        )
        lines = capsys.readouterr().out.splitlines()
        header = next(i for i, line in enumerate(lines) if line.startswith("zone"))
        fathers[coop] = int(lines[header + 1].split()[-2])
    assert fathers["camera"] == (fathers["rf-ranging"] + 1) // 2


def test_png_map_is_written(canyon_dir, tmp_path, capsys):
    """--png writes a PNG file (and nothing else appears next to it)."""
    pytest.importorskip("matplotlib")
    png = tmp_path / "out" / "map.png"
    png.parent.mkdir()
    code = main(["gnss", str(canyon_dir), "--time", TIME, "--spacing", "4", "--png", str(png)])
    assert code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in png.parent.iterdir()] == ["map.png"]


@pytest.mark.parametrize(
    ("extra", "pattern"),
    [
        (["--time", "2026-06-01 10:00"], "no time zone"),
        (["--time", "noon"], "not an ISO 8601 time"),
        (["--time", TIME, "--levels", "10,abc"], "--levels: 'abc' is not a number"),
        (["--time", TIME, "--levels", "10,-5"], "levels: expected heights > 0"),
        (["--time", TIME, "--spacing", "0"], "spacing: expected a value > 0"),
        (["--time", TIME, "--mask", "95"], "mask: expected 0 <= mask < 90"),
        (["--time", TIME, "--constellations", "gps,glonass"], "constellation: expected one of"),
        (["--time", TIME, "--pdop-max", "0.5"], "pdop_max"),
        (["--time", TIME, "--tle", "/nonexistent/sky.tle"], "cannot read TLE file"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(canyon_dir, capsys, extra, pattern):
    """Bad options print one 'gcsplan: error:' line naming the problem and exit with 2."""
    before = (canyon_dir / "features.geojson").read_text()
    code = main(["gnss", str(canyon_dir), *extra, "--write"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("gcsplan: error:") and pattern in err[0]
    assert (canyon_dir / "features.geojson").read_text() == before


def test_write_to_a_shipped_scenario_is_refused(capsys):
    """--write without a folder would edit the installed default scenario: refused."""
    code = main(["gnss", "--time", TIME, "--write", "--levels", "10"])
    err = capsys.readouterr().err
    assert code == 2 and "shipped with gcsplan" in err
