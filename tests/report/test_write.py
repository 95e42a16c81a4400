"""Writing the report folder: contents, all-or-nothing, refusals, and the CLI option."""

from __future__ import annotations

import sys

import pytest

from gcsplan.cli import main
from gcsplan.errors import ExportError
from gcsplan.planning.plan_io import load_plan
from gcsplan.report import write
from gcsplan.report.write import REPORT_NAME, render_markdown, write_report

pytest.importorskip("matplotlib")

PNG = b"\x89PNG\r\n\x1a\n"


def test_report_folder_holds_markdown_and_every_figure(plan_factory, tmp_path):
    """report.md embeds the three PNGs, which exist and are PNGs; the tables are there."""
    plan = plan_factory(3, 0, attribution="© OpenStreetMap contributors, ODbL 1.0")
    md = write_report(plan, tmp_path / "rep", dpi=60)
    assert md == tmp_path / "rep" / REPORT_NAME
    text = md.read_text(encoding="utf-8")
    for name, _, _ in write.FIGURES:
        assert f"]({name})" in text
        assert (tmp_path / "rep" / name).read_bytes()[:8] == PNG
    for heading in (
        "## UAVs",
        "## Challenging zones",
        "## Limits",
        "## Separation",
        "## Compute time per stage",
    ):
        assert heading in text
    assert f"Mission time: **{plan.mission_time:.2f} s**" in text
    assert "© OpenStreetMap contributors" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_report_files_are_readable_as_the_umask_allows(plan_factory, tmp_path):
    """Under umask 022 every figure and report.md is readable by others (not left 0600)."""
    import os

    old = os.umask(0o022)
    try:
        write_report(plan_factory(2, 0), tmp_path / "rep", dpi=60)
    finally:
        os.umask(old)
    for f in (tmp_path / "rep").iterdir():
        assert f.stat().st_mode & 0o777 == 0o644, f.name


def test_non_report_folder_is_refused_and_left_alone(plan_factory, tmp_path):
    """A folder with other files is not replaced (unless forced) and keeps its contents."""
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ExportError, match="busy: the folder is not empty"):
        write_report(plan_factory(2, 0), out, dpi=60)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]
    write_report(plan_factory(2, 0), out, dpi=60, force=True)
    assert not (out / "notes.txt").exists() and (out / REPORT_NAME).is_file()


def test_earlier_report_is_replaced(plan_factory, tmp_path):
    """Writing twice into the same folder replaces the first report with the second."""
    out = tmp_path / "rep"
    write_report(plan_factory(2, 0), out, dpi=60)
    write_report(plan_factory(4, 1), out, dpi=60)
    assert "**4 UAVs**" in (out / REPORT_NAME).read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_failure_while_drawing_leaves_nothing(plan_factory, tmp_path, monkeypatch):
    """If a figure fails half way, no report folder and no temporary folder remain."""

    def broken(plan):
        raise RuntimeError("drawing failed")

    monkeypatch.setattr(write, "FIGURES", (*write.FIGURES[:1], ("x.png", "x", broken)))
    with pytest.raises(RuntimeError):
        write_report(plan_factory(2, 0), tmp_path / "rep", dpi=60)
    assert list(tmp_path.iterdir()) == []


def test_missing_matplotlib_is_one_clear_error(plan_factory, tmp_path, monkeypatch):
    """Without matplotlib the report is refused with a one-line error naming the extra."""
    for name in list(sys.modules):
        if name == "matplotlib" or name.startswith(("matplotlib.", "mpl_toolkits")):
            monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ExportError, match=r"needs matplotlib.*gcsplan\[plot\]") as info:
        write_report(plan_factory(2, 0), tmp_path / "rep")
    assert "\n" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("dpi", [0, 49, 601, 1.5, True])
def test_bad_dpi_is_refused(plan_factory, tmp_path, dpi):
    """dpi outside [50, 600] or not an integer is an ExportError naming dpi."""
    with pytest.raises(ExportError, match="dpi"):
        write_report(plan_factory(1, 0), tmp_path / "rep", dpi=dpi)


def test_plan_command_writes_the_report_of_the_plan(tmp_path, capsys):
    """`gcsplan plan --report` writes a report whose zone table is the planned one."""
    out, js = tmp_path / "rep", tmp_path / "plan.json"
    args = ["plan", "paper-synthetic", "--routes-only", "--json", str(js), "--report", str(out)]
    assert main(args) == 0
    assert f"report written to {out / REPORT_NAME}" in capsys.readouterr().out
    plan = load_plan(js)
    text = (out / REPORT_NAME).read_text(encoding="utf-8")
    assert text == render_markdown(plan, tuple((n, c) for n, c, _ in write.FIGURES))
    for z in plan.zones:
        if z.son is not None:
            row = next(r for r in text.splitlines() if r.startswith(f"| {z.id} |"))
            assert f"| {z.son} | {z.entry:.2f} | {z.exit:.2f} |" in row


def test_plan_command_refuses_a_bad_report_folder_before_planning(tmp_path, capsys):
    """A report path that is a file fails with one line on stderr and exit 2, nothing planned."""
    bad = tmp_path / "file.md"
    bad.write_text("x")
    assert main(["plan", "paper-synthetic", "--report", str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and "exists and is not a folder" in captured.err


def test_report_of_a_real_mission_agrees_with_the_trajectory_stage(tmp_path):
    """On a planned mission the sampled maxima match the planner's own max speed and accel."""
    from gcsplan.errors import PlanningError
    from gcsplan.planning.pipeline import plan_mission
    from gcsplan.report.analysis import check_limits
    from gcsplan.scenario.load import load_scenario

    try:
        plan = plan_mission(load_scenario("paper-synthetic"))
    except PlanningError as exc:  # a shipped scenario must plan
        pytest.fail(f"planner refused the shipped scenario: {exc}")
    for lim, u in zip(check_limits(plan), plan.uavs, strict=True):
        assert lim.max_speed == pytest.approx(u.max_speed, abs=0.02)
        assert lim.max_acceleration == pytest.approx(u.max_acceleration, abs=0.05)
    text = write_report(plan, tmp_path / "rep", dpi=60).read_text(encoding="utf-8")
    assert "minimum-snap trajectories" in text
