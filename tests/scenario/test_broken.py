"""Broken scenarios: each gives one ScenarioError naming the file and the problem, and the CLI
prints exactly one line on stderr and exits 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gcsplan.cli import main
from gcsplan.errors import GcsplanError, ScenarioError
from gcsplan.scenario.load import load_scenario

BROKEN = Path(__file__).resolve().parents[1] / "data" / "broken"

# (case folder, file the message must name, fragments the message must hold)
CASES = [
    ("missing_toml", "missing_toml", ["no scenario.toml"]),
    ("missing_features_file", "scenario.toml", ["features", "file not found"]),
    ("missing_osm_file", "scenario.toml", ["osm", "file not found"]),
    ("malformed_toml", "scenario.toml", ["malformed TOML", "line 2"]),
    ("malformed_json", "features.geojson", ["not valid JSON", "line 2"]),
    ("not_feature_collection", "features.geojson", ["FeatureCollection"]),
    ("projected_crs", "features.geojson", ["EPSG::3067", "WGS84 lon/lat"]),
    ("features_not_list", "features.geojson", ["'features' must be a list"]),
    ("malformed_osm", "buildings.osm", ["cannot read OSM data"]),
    ("garbage_pbf", "buildings.osm.pbf", ["cannot read OSM data"]),
    ("unknown_top_key", "scenario.toml", ["unknown key 'ground_alt'", "'ground_alt_amsl'"]),
    ("unknown_fleet_key", "scenario.toml", ["[fleet]", "unknown key 'uav'", "'uavs'"]),
    ("unknown_planning_key", "scenario.toml", ["[planning]", "'safety_marign'", "'safety_margin'"]),
    ("missing_name", "scenario.toml", ["missing key 'name'"]),
    ("missing_fleet", "scenario.toml", ["missing key 'fleet'"]),
    ("missing_cruise_speed", "scenario.toml", ["[fleet]", "missing key 'cruise_speed'"]),
    ("uavs_not_integer", "scenario.toml", ["uavs", "integer"]),
    ("speed_zero", "scenario.toml", ["cruise_speed", "> 0"]),
    ("challenging_not_slower", "scenario.toml", ["challenging_speed", "below cruise_speed"]),
    ("origin_out_of_range", "scenario.toml", ["[origin]", "lat 100", "-90..90"]),
    ("ground_alt_not_number", "scenario.toml", ["'ground_alt_amsl'", "number"]),
    ("unknown_kind", "features.geojson", ["features[1]", "'targt'", "'target'"]),
    ("missing_kind", "features.geojson", ["features[2]", "missing property 'kind'"]),
    ("unknown_property", "features.geojson", ["'t2'", "'servicetime'", "'service_time'"]),
    ("missing_target_alt", "features.geojson", ["'t2'", "missing property 'alt'"]),
    ("missing_zone_fathers", "features.geojson", ["'z1'", "missing property 'fathers'"]),
    ("target_polygon", "features.geojson", ["'t2'", "Point", "'Polygon'"]),
    ("zone_point", "features.geojson", ["'z1'", "Polygon", "'Point'"]),
    ("missing_geometry", "features.geojson", ["'t2'", "missing geometry"]),
    ("self_intersecting_zone", "features.geojson", ["'z1'", "not valid", "self-intersection"]),
    ("unclosed_ring", "features.geojson", ["'z1'", "not closed"]),
    ("latitude_out_of_range", "features.geojson", ["'t2'", "latitude 95", "-90..90"]),
    ("longitude_out_of_range", "features.geojson", ["'t2'", "longitude 190", "-180..180"]),
    ("lat_lon_swapped", "features.geojson", ["'t2'", "latitude", "swapped"]),
    ("no_depot", "features.geojson", ["no depot"]),
    ("two_depots", "features.geojson", ["2 depots", "features[0]", "features[5]"]),
    ("duplicate_target_id", "features.geojson", ["duplicate target id 't1'", "features[1]"]),
    ("empty_scenario", "features.geojson", ["no features"]),
    ("no_targets", "features.geojson", ["no targets"]),
    ("target_in_building", "features.geojson", ["'t2'", "inside building obstacle"]),
    ("target_in_no_fly", "features.geojson", ["'t2'", "inside no-fly zone 'stadium'"]),
    ("depot_in_osm_building", "features.geojson", ["(depot)", "inside building obstacle"]),
    ("depot_in_zone", "features.geojson", ["(depot)", "inside", "'z1'"]),
    ("too_many_fathers", "features.geojson", ["'z1'", "needs 3 father", "at most 2"]),
    ("fathers_not_integer", "features.geojson", ["'z1'", "'fathers'", "integer"]),
    ("ceiling_below_floor", "features.geojson", ["'z1'", "ceiling", "above floor"]),
    ("negative_service_time", "features.geojson", ["'t1'", "'service_time'", ">= 0"]),
    ("alt_not_number", "features.geojson", ["'t1'", "'alt'", "number"]),
    ("zones_overlap", "features.geojson", ["'z1'", "overlaps", "'z2'"]),
    ("zone_inside_building", "features.geojson", ["'zb'", "inside buildings"]),
    ("features_too_far_apart", "features.geojson", ["span", "km"]),
    (
        "building_min_height_above_height",
        "features.geojson",
        ["'B1'", "min_height", "below height"],
    ),
]


def test_every_case_folder_is_in_the_table():
    """Each folder under tests/data/broken has a row in the table, and there are at least 25."""
    folders = {p.name for p in BROKEN.iterdir() if p.is_dir()}
    assert folders == {c[0] for c in CASES}
    assert len(CASES) >= 25


@pytest.mark.parametrize(("case", "names", "fragments"), CASES, ids=[c[0] for c in CASES])
def test_broken_scenario_error(case, names, fragments):
    """Loading the case raises ScenarioError whose one-line message names the file and the fault."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(BROKEN / case)
    message = str(info.value)
    assert "\n" not in message
    assert case in message and names in message
    for fragment in fragments:
        assert fragment in message


@pytest.mark.parametrize("case", [c[0] for c in CASES])
def test_cli_prints_one_line_and_exits_2(case, capsys):
    """`gcsplan scenario check CASE` prints exactly one error line on stderr and returns 2."""
    assert main(["scenario", "check", str(BROKEN / case)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("gcsplan: error: ")
    assert "Traceback" not in captured.err
    assert captured.out == ""


@pytest.mark.parametrize("case", ["malformed_osm", "self_intersecting_zone", "too_many_fathers"])
def test_cli_subprocess_no_traceback(case):
    """The installed entry point, run as a process, gives one stderr line, exit 2, no traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", "gcsplan.cli", "scenario", "check", str(BROKEN / case)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1
    assert "Traceback" not in proc.stderr
    assert case in proc.stderr


def test_missing_folder():
    """A folder that does not exist is a ScenarioError that lists the shipped scenarios."""
    with pytest.raises(ScenarioError, match=r"no such scenario folder.*helsinki-centre"):
        load_scenario(BROKEN / "does-not-exist")


def test_scenario_errors_are_gcsplan_errors():
    """ScenarioError derives from GcsplanError, so the CLI handles it as a user error."""
    assert issubclass(ScenarioError, GcsplanError)
