"""Markdown tables of the report: shape, order, totals and verdicts."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcsplan.planning.model import FatherRole, ZonePlan
from gcsplan.report.analysis import Separation, check_limits
from gcsplan.report.tables import (
    limits_table,
    markdown_table,
    separation_text,
    stage_table,
    uav_table,
    zone_table,
)


def _rows(table: str) -> list[list[str]]:
    """Body cells of a markdown table (header and rule dropped)."""
    return [[c.strip() for c in line.strip("|").split(" | ")] for line in table.splitlines()[2:]]


def test_markdown_table_escapes_pipes_and_checks_widths():
    """Cells with '|' are escaped so the column count holds; a short row is refused."""
    t = markdown_table(["a", "b"], [["x|y", 1]], "lr")
    lines = t.splitlines()
    assert lines[1] == "|---|---:|"
    assert lines[2].count(" | ") == 1 and "x\\|y" in lines[2]
    with pytest.raises(ValueError):
        markdown_table(["a", "b"], [["only one"]])
    with pytest.raises(ValueError):
        markdown_table(["a", "b"], [], "l")


@pytest.mark.parametrize("m", [1, 3, 7])
def test_uav_table_has_one_row_per_uav_with_its_numbers(plan_factory, m):
    """Every UAV appears once with its target count, length and flight time."""
    plan = plan_factory(m, m)
    rows = _rows(uav_table(plan))
    assert [int(r[0]) for r in rows] == [u.id for u in plan.uavs]
    for r, u in zip(rows, plan.uavs, strict=True):
        assert int(r[1]) == len(u.target_ids)
        assert float(r[3]) == pytest.approx(u.path_length, abs=0.05)
        assert float(r[5]) == pytest.approx(u.flight_time, abs=0.005)
        assert r[4] == "-"  # no trajectory, no flown length
    assert rows[0][6] == "za"


def test_zone_table_in_entry_order_with_unserved_zones_last(plan_factory):
    """Served zones sorted by arrival time (Table 1 order), zones without a son at the end."""
    plan = plan_factory(3, 0)
    early = ZonePlan("early", 3, (FatherRole(1, (0, 0, 0), "top", "flyover"),), 0.5, 1.5)
    plan = replace(plan, zones=(*plan.zones, early))
    rows = _rows(zone_table(plan))
    assert [r[0] for r in rows] == ["early", "za", "zb"]
    assert rows[0][1] == "1 (flyover, top)" and rows[0][2] == "3"
    assert float(rows[0][3]) == 0.5 and float(rows[0][4]) == 1.5
    assert rows[2][1:] == ["-", "-", "-", "-"]


def test_stage_table_lists_stages_in_pipeline_order_and_sums_them(plan_factory):
    """Stages come in the order they run and the total is their sum."""
    plan = replace(
        plan_factory(2, 0),
        timings={"trajectory": 2.0, "custom": 0.125, "edges": 0.5, "timing": 0.25},
    )
    rows = _rows(stage_table(plan))
    assert [r[0] for r in rows] == ["edges", "timing", "trajectory", "custom", "**total**"]
    assert rows[-1][1] == "**2.875**"


def test_limits_table_marks_an_exceeded_limit(plan_factory):
    """A UAV over v_cruise is marked EXCEEDED; one within every limit is ok."""
    plan = plan_factory(2, 0)
    fast_summary = replace(plan.scenario, cruise_speed=3.0, challenging_speed=1.0)
    rows = _rows(limits_table(check_limits(replace(plan, scenario=fast_summary))))
    assert all("**EXCEEDED**" in r[-1].split(", ")[0] for r in rows)
    rows = _rows(limits_table(check_limits(plan)))
    assert all(r[-1].startswith("ok") for r in rows)


@pytest.mark.parametrize(
    ("sep", "margin", "expect"),
    [
        (Separation(4.5, 1, 2, 10.0, "plan"), 3.0, ["4.50 m", "UAV 1 and UAV 2", "at least"]),
        (Separation(0.5, 2, 3, None, "sampled"), 3.0, ["0.50 m", "**below**", "sampled"]),
        (Separation(1.0, None, None, None, "plan"), 0.5, ["1.00 m**,", "at least"]),
        (None, 3.0, ["Only one UAV"]),
    ],
)
def test_separation_sentence(sep, margin, expect):
    """The sentence gives the distance, the pair when known, and the verdict against the
    required separation."""
    text = separation_text(sep, margin)
    for part in expect:
        assert part in text
