"""TLE files through SGP4: frames, systems, errors (skipped without the optional sgp4)."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from gcsplan.cli import main
from gcsplan.errors import GnssError
from gcsplan.gnss.constellation import galileo_nominal, gps_nominal
from gcsplan.gnss.timeutil import j2000_seconds
from gcsplan.gnss.tle import load_tle, system_of

pytest.importorskip("sgp4")

FIXTURE = Path(__file__).parent / "data" / "nominal_2026-06-01.tle"
"""Five satellites whose mean elements at 2026-06-01T00:00Z are the nominal slots GPS A1, B2,
D2 and Galileo A1, B2 (Earth-fixed node and argument of latitude of this package's nominal
model at that instant, circular), written with sgp4's own TLE exporter."""


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def test_sgp4_positions_follow_the_nominal_orbits():
    """Over six hours SGP4 (TEME -> ECEF by GMST) and the circular model agree to 0.2 deg
    as seen from the Earth's centre, at GPS and Galileo radii."""
    tle = load_tle(FIXTURE)
    assert tle.systems == ("gps", "gps", "gps", "galileo", "galileo")
    t0 = j2000_seconds(datetime(2026, 6, 1, tzinfo=UTC))[0]
    times = t0 + np.array([0.0, 1.0, 3.0, 6.0]) * 3600.0
    sgp = tle.ecef(times)
    nominal = np.concatenate(
        [gps_nominal().ecef(times)[:, [0, 5, 13]], galileo_nominal().ecef(times)[:, [0, 9]]], axis=1
    )
    assert np.all(_angle_deg(sgp, nominal) < 0.2)
    radius = np.linalg.norm(sgp, axis=-1)
    assert np.all(np.abs(radius[:, :3] - 26_559_700.0) < 20_000.0)
    assert np.all(np.abs(radius[:, 3:] - 29_600_318.0) < 20_000.0)


def test_cli_uses_the_tle_file(tmp_path, canyon_dir, capsys):
    """gcsplan gnss --tle counts only the file's satellites (5 at most in view)."""
    code = main(["gnss", str(canyon_dir), "--time", "2026-06-01T03:00:00Z", "--tle", str(FIXTURE),
                 "--spacing", "8", "--levels", "30"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    n = int(out.split("satellites above")[0].split(":")[-1])
    assert 0 <= n <= 5


def test_stale_elements_are_refused():
    """Elements a year from the mission time are refused, naming the satellite and the file."""
    tle = load_tle(FIXTURE)
    with pytest.raises(GnssError, match=r"NAVSTAR NOMINAL GPS A1.*days from the mission time"):
        tle.check_age(j2000_seconds(datetime(2027, 6, 1, tzinfo=UTC))[0], 30.0)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", "no two-line element sets"),
        (
            "NAME\n1 25544U 98067A   08264.51782528 -.00002182  00000-0 -11606-4 0  2927\n",
            "not followed by a line 2",
        ),
        ("1 2554\n2 2554\n", "too short"),
    ],
)
def test_malformed_files_name_the_line(tmp_path, text, pattern):
    """Malformed TLE files raise GnssError with the file (and line) and the problem."""
    path = tmp_path / "bad.tle"
    path.write_text(text)
    with pytest.raises(GnssError, match=pattern) as info:
        load_tle(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("name", "system"),
    [
        ("GPS BIIF-3  (PRN 24)", "gps"),
        ("NAVSTAR 81 (USA 319)", "gps"),
        ("GSAT0210 (GALILEO 13)", "galileo"),
        ("COSMOS 2545 (GLONASS)", "glonass"),
        ("BEIDOU-3 M1", "beidou"),
        ("ISS (ZARYA)", "other"),
    ],
)
def test_system_from_the_name_line(name, system):
    """The GNSS of a satellite is read from its TLE name."""
    assert system_of(name) == system
