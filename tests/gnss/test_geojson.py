"""Writing derived zones into the scenario GeoJSON: the loader reads them back."""

from __future__ import annotations

import json
from datetime import UTC, datetime

import pytest

from gcsplan.errors import ScenarioError
from gcsplan.gnss.geojson import DERIVED_MARK, derived_ids, features_path, write_zones_geojson
from gcsplan.gnss.visibility import VisibilityParams
from gcsplan.gnss.zones import analyse
from gcsplan.scenario.load import load_scenario

WHEN = datetime(2026, 6, 1, 10, tzinfo=UTC)
VP = VisibilityParams(spacing=2.0, levels=(5.0, 12.0))


def test_written_zones_load_back_with_targets(canyon_dir):
    """After writing, the loader sees the derived zones (same ids, ceilings, fathers, targets)
    and every feature that was there before is unchanged and in place."""
    scenario = load_scenario(canyon_dir)
    before = json.loads(features_path(scenario).read_text())["features"]
    a = analyse(scenario, WHEN, VP)
    assert a.summaries
    write_zones_geojson(scenario, a.derived, WHEN)
    after = json.loads(features_path(scenario).read_text())["features"]
    assert after[: len(before)] == before
    new = after[len(before) :]
    assert all(f["properties"]["description"].startswith(DERIVED_MARK) for f in new)
    assert all("2026-06-01T10:00:00Z" in f["properties"]["description"] for f in new)
    reloaded = load_scenario(canyon_dir)
    for z in a.derived:
        back = reloaded.zone(z.id)
        assert (back.ceiling, back.fathers, back.floor) == (z.ceiling, z.fathers, z.floor)
        assert back.target_ids == z.target_ids
        assert back.footprint.hausdorff_distance(z.footprint) < 1e-3  # metres
        assert back.origin == "derived"
    assert all(z.origin == "user" for z in reloaded.zones if z.id not in {d.id for d in a.derived})
    assert reloaded.area == scenario.area  # derived zones do not widen the area of interest
    assert reloaded.target("t1").zone == a.scenario.target("t1").zone is not None
    assert derived_ids(features_path(reloaded)) == {z.id for z in a.derived}


def test_a_second_run_replaces_the_first(canyon_dir):
    """Deriving and writing again yields the same features, not duplicates."""
    scenario = load_scenario(canyon_dir)
    write_zones_geojson(scenario, analyse(scenario, WHEN, VP).derived, WHEN)
    first = json.loads(features_path(scenario).read_text())
    again = load_scenario(canyon_dir)
    a2 = analyse(again, WHEN, VP, replace_ids=derived_ids(features_path(again)))
    write_zones_geojson(again, a2.derived, WHEN)
    assert json.loads(features_path(again).read_text()) == first
    assert sorted(p.name for p in canyon_dir.iterdir()) == ["features.geojson", "scenario.toml"]


def test_a_clash_with_a_user_id_writes_nothing(canyon_dir):
    """A derived id equal to a user zone's id is refused and the file is left as it was."""
    scenario = load_scenario(canyon_dir)
    path = features_path(scenario)
    text = path.read_text()
    from dataclasses import replace

    clash = replace(analyse(scenario, WHEN, VP).derived[0], id="u1")
    with pytest.raises(ScenarioError, match="'u1' is already a user zone's id"):
        write_zones_geojson(scenario, [clash], WHEN)
    assert path.read_text() == text


def test_missing_features_file_is_a_scenario_error(tmp_path, scenario_factory):
    """Writing to a folder without a features file names the file."""
    scenario = scenario_factory(directory=tmp_path)
    with pytest.raises(ScenarioError, match="features file not found"):
        write_zones_geojson(scenario, [], WHEN)
