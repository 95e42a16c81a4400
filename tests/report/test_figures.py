"""Report figures: what each one draws, legends, labels, attribution, styles."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from gcsplan.report.figures import top_view, zone_label_points
from gcsplan.report.speedplot import speed_plot
from gcsplan.report.style import UAV_COLOURS, ZONE_FACE, save_figure, uav_style
from gcsplan.report.view3d import _prism_parts, view_3d

pytest.importorskip("matplotlib")

OSM = "© OpenStreetMap contributors, ODbL 1.0"


def _texts(fig) -> list[str]:
    """Every text drawn on the figure or its axes."""
    out = [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        out += [t.get_text() for t in ax.texts]
    return out


def _legend_labels(fig) -> list[str]:
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def test_uav_styles_stay_distinct_for_24_uavs():
    """Up to 24 UAVs get different (colour, marker) pairs, none in the zone shading colour."""
    styles = [uav_style(k) for k in range(24)]
    assert len({(s.colour, s.marker) for s in styles}) == 24
    assert len(set(UAV_COLOURS)) == len(UAV_COLOURS)
    assert ZONE_FACE.lower() not in {c.lower() for c in UAV_COLOURS}
    with pytest.raises(ValueError):
        uav_style(-1)


@pytest.mark.parametrize("seed", range(3))
def test_top_view_legend_gives_each_path_length(plan_factory, seed):
    """The legend names every UAV with its path length, measured again from its waypoints."""
    plan = plan_factory(4, seed)
    labels = _legend_labels(top_view(plan))
    for u in plan.uavs:
        p = np.array([w.enu for w in u.waypoints])
        length = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
        assert f"UAV {u.id}: {length:.0f} m" in labels
    for symbol in (
        "building",
        "challenging zone",
        "no-fly zone",
        "father point",
        "target",
        "launch/landing slot",
    ):
        assert symbol in labels


def test_top_view_with_trajectories_gives_the_flown_length(plan_factory):
    """With trajectories the legend length is the trajectory's (equal to the legs for lines)."""
    plan = plan_factory(2, 5, trajectories=True)
    labels = _legend_labels(top_view(plan))
    for u in plan.uavs:
        assert f"UAV {u.id}: {u.path_length:.0f} m" in labels


@pytest.mark.parametrize("draw", [top_view, view_3d])
def test_osm_attribution_is_printed_only_for_osm_plans(plan_factory, draw):
    """A plan from OSM data carries its attribution on the figure; a synthetic one does not."""
    assert OSM in _texts(draw(plan_factory(2, 0, attribution=OSM)))
    assert not any("OpenStreetMap" in t for t in _texts(draw(plan_factory(2, 0))))


@pytest.mark.parametrize("seed", range(4))
def test_zone_labels_are_inside_their_zones(plan_factory, seed):
    """Each zone id is written inside its zone, and every zone gets one."""
    plan = plan_factory(3, seed)
    from gcsplan.report.figures import path_points

    spots = zone_label_points(plan, [path_points(u) for u in plan.uavs])
    assert set(spots) == {z.id for z in plan.scenario.zones}
    for z in plan.scenario.zones:
        assert Polygon(z.footprint).contains(Point(spots[z.id]))
    assert {z.id for z in plan.scenario.zones} <= set(_texts(top_view(plan)))


def test_roof_of_a_courtyard_building_covers_its_area(helpers):
    """The 3D roof triangles of a building with a hole add up to its area; walls ring both."""
    b = helpers.summary().obstacles[0]
    walls, roofs, lines = _prism_parts(b.footprint, b.holes, b.floor, b.ceiling)
    area = Polygon(b.footprint, list(b.holes)).area
    assert sum(Polygon(f[:, :2]).area for f in roofs) == pytest.approx(area)
    assert all(np.all(f[:, 2] == b.ceiling) for f in roofs)
    assert len(walls) == len(b.footprint) + sum(len(h) for h in b.holes)
    assert all(np.ptp(f[:, 2]) == b.ceiling - b.floor for f in walls)
    vertical = [ln for ln in lines if len(ln) == 2]
    assert len(vertical) == 8  # the four corners of the outer square and of the courtyard


def test_curved_walls_get_no_vertical_edge_at_every_vertex():
    """A 72-gon (a round tower) is outlined without 72 vertical edges."""
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    ring = np.column_stack([10 * np.cos(ang), 10 * np.sin(ang)])
    _, _, lines = _prism_parts(ring, (), 0.0, 30.0)
    assert [len(ln) for ln in lines] == [73, 73]


def test_speed_plot_styles_son_and_father_intervals(plan_factory):
    """One panel per UAV; the son's curve is dashed and the father's dash-dotted in the zone."""
    plan = plan_factory(3, 1)
    fig = speed_plot(plan)
    assert len(fig.axes) == 3
    z = plan.zone("za")

    def styles_in(ax):
        found = set()
        for line in ax.get_lines():
            x = np.asarray(line.get_xdata(), float)
            if x.size > 1 and x.min() < z.exit and x.max() > z.entry:
                if x.min() >= z.entry - 0.1 and x.max() <= z.exit + 0.1:
                    found.add(line.get_linestyle())
        return found

    assert styles_in(fig.axes[0]) == {"--"}
    assert styles_in(fig.axes[1]) == {"-."}
    assert styles_in(fig.axes[2]) == set()
    limits = {
        round(float(line.get_ydata()[0]), 6)
        for ax in fig.axes[:1]
        for line in ax.get_lines()
        if line.get_linestyle() == ":"
    }
    assert limits == {plan.scenario.cruise_speed, plan.scenario.challenging_speed}


def test_save_figure_writes_a_png_without_leftovers(plan_factory, tmp_path):
    """save_figure writes a PNG under its own name and leaves no temporary file."""
    path = save_figure(speed_plot(plan_factory(2, 0)), tmp_path / "s.png", dpi=60)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["s.png"]


def test_idle_uavs_share_one_legend_entry_and_get_no_panel(plan_factory, helpers):
    """UAVs with no target and no role are named once in the legend and have no speed panel."""
    from dataclasses import replace

    plan = plan_factory(5, 3)
    home = plan.uavs[3].home
    still = helpers.timed_waypoints(np.array([home, home]), 1.0)
    idle = tuple(
        replace(u, waypoints=still, path_length=0.0, flight_time=0.0) if u.id in (4, 5) else u
        for u in plan.uavs
    )
    plan = replace(plan, uavs=idle)
    labels = _legend_labels(top_view(plan))
    assert "idle, stay home: UAV 4-5" in labels
    assert not any(lab.startswith(("UAV 4:", "UAV 5:")) for lab in labels)
    fig = speed_plot(plan)
    assert len(fig.axes) == 3
    assert "idle, stay home: UAV 4-5" in fig._suptitle.get_text()


@pytest.mark.parametrize(
    ("ids", "text"), [([2, 11, 12, 13], "2, 11-13"), ([5], "5"), ([3, 1, 2, 7, 8], "1-3, 7-8")]
)
def test_id_ranges(ids, text):
    """Consecutive ids are written as ranges."""
    from gcsplan.report.analysis import id_ranges

    assert id_ranges(ids) == text
