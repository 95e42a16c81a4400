"""Write a mission report folder: ``report.md`` and its PNG figures, all or nothing.

The folder is built under a temporary name next to ``out`` and renamed into
place only when every file is written, so an interrupted run never leaves a
half-written report. An existing ``out`` is replaced when it is empty or holds
an earlier report (``report.md`` with only ``.md`` and ``.png`` files beside it);
any other folder is refused unless ``force`` is given.
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import ExportError
from ..planning.model import FleetPlan
from ..planning.summary import required_separation
from .analysis import check_limits, min_separation
from .figures import top_view
from .speedplot import speed_plot
from .style import matplotlib_modules, save_figure
from .tables import limits_table, separation_text, stage_table, uav_table, zone_table
from .view3d import view_3d

__all__ = ["FIGURES", "REPORT_NAME", "check_report_target", "render_markdown", "write_report"]

REPORT_NAME = "report.md"

FIGURES: tuple[tuple[str, str, Callable[[FleetPlan], Any]], ...] = (
    ("top_view.png", "Top view", top_view),
    ("view_3d.png", "3D view", view_3d),
    ("speed.png", "Speed against time", speed_plot),
)
"""File name, caption and drawing function of every figure of the report."""


def _summary(plan: FleetPlan) -> list[str]:
    s = plan.scenario
    served = [z for z in plan.zones if z.son is not None]
    longest = max(plan.uavs, key=lambda u: u.flight_time)
    traj = all(u.trajectory is not None for u in plan.uavs)
    o = s.origin
    lines = [
        f"- Fleet: **{len(plan.uavs)} UAVs**; **{len(s.targets)} targets**; "
        f"{len(served)} of {len(s.zones)} challenging zones served by a son and its fathers.",
        f"- Mission time: **{plan.mission_time:.2f} s** (longest flight: UAV {longest.id}).",
        f"- Limits: v_cruise = {s.cruise_speed:g} m/s, v_chall = {s.challenging_speed:g} m/s, "
        f"acceleration {s.max_acceleration:g} m/s²; safety margin {s.safety_margin:g} m.",
        "- Paths: "
        + (
            "minimum-snap trajectories."
            if traj
            else "**timed waypoint legs only** (this plan has no trajectories; speeds are "
            "leg averages and accelerations cannot be checked)."
        ),
        f"- Frame: metres east, north, up of {o['lat']:.6f}°, {o['lon']:.6f}° "
        f"(ground {s.ground_alt_amsl:g} m AMSL); times in seconds from the mission start.",
    ]
    if s.attribution:
        lines.append(f"- Map data: {s.attribution}.")
    return lines


def render_markdown(plan: FleetPlan, figures: tuple[tuple[str, str], ...] = ()) -> str:
    """The text of ``report.md``; ``figures`` are ``(file name, caption)`` pairs to embed."""
    s = plan.scenario
    limits = check_limits(plan)
    out = [f"# Mission report: {s.name}", "", *_summary(plan), ""]
    if figures:
        out += ["## Figures", ""]
        for name, caption in figures:
            out += [f"![{caption}]({name})", ""]
        if s.attribution:
            out += [f"Figures: {s.attribution}.", ""]
    out += ["## UAVs", "", uav_table(plan), ""]
    out += [
        "## Challenging zones",
        "",
        "Son and fathers enter and leave each zone together; zones in the order they are "
        "flown (the paper's Table 1).",
        "",
        zone_table(plan),
        "",
    ]
    out += [
        "## Limits",
        "",
        "Largest values on the flown paths, sampled every 0.01 s, against the limits.",
        "",
        limits_table(limits),
        "",
    ]
    bad = [lim.uav for lim in limits if not lim.ok]
    if bad:
        out += [f"**Limits exceeded by UAV {', '.join(map(str, bad))}.**", ""]
    sep = separation_text(min_separation(plan), required_separation(plan))
    out += ["## Separation", "", sep, ""]
    warnings = plan.metrics.get("warnings") if isinstance(plan.metrics, dict) else None
    if warnings:
        out += ["Planner warnings:", "", *[f"- {w}" for w in warnings], ""]
    out += ["## Compute time per stage", "", stage_table(plan), ""]
    out += [f"Made by gcsplan {__version__}.", ""]
    return "\n".join(out)


def _is_old_report(folder: Path) -> bool:
    names = [p for p in folder.iterdir()]
    return (folder / REPORT_NAME).is_file() and all(
        p.is_file() and p.suffix in (".md", ".png") for p in names
    )


def _check_out(out: Path, force: bool) -> None:
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise ExportError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force and not _is_old_report(out):
        raise ExportError(
            f"{out}: the folder is not empty and holds no earlier report; give a new or "
            f"empty folder"
        )


def check_report_target(out: str | os.PathLike[str], force: bool = False) -> None:
    """Raise ExportError now if a report could not be written to ``out`` later.

    Checks that matplotlib imports and that ``out`` is missing, empty, an earlier
    report, or ``force`` is set; lets a command refuse before it spends time planning.
    """
    matplotlib_modules()
    _check_out(Path(out), force)


def _publish(tmp: Path, out: Path) -> None:
    if not out.exists() or not any(out.iterdir()):
        os.replace(tmp, out)  # rename(2) replaces an empty folder atomically
        return
    old = out.with_name(f".{out.name}.old-{secrets.token_hex(4)}")
    os.rename(out, old)
    os.rename(tmp, out)
    shutil.rmtree(old, ignore_errors=True)


def write_report(
    plan: FleetPlan, out: str | os.PathLike[str], *, force: bool = False, dpi: int = 130
) -> Path:
    """Write ``report.md`` and the figures of ``plan`` into the folder ``out``.

    Parameters
    ----------
    plan : FleetPlan
        A plan, with or without trajectories.
    out : path
        The report folder; created (with its parents) if missing.
    force : bool
        Replace ``out`` even when it holds files other than an earlier report.
    dpi : int
        Resolution of the PNG figures, dots per inch.

    Returns
    -------
    Path
        The path of ``report.md``.

    Raises
    ------
    ExportError
        matplotlib is missing, ``out`` is not a folder, or it holds other files and
        ``force`` is not set. Nothing is written then.
    """
    if not isinstance(dpi, int) or isinstance(dpi, bool) or not 50 <= dpi <= 600:
        raise ExportError(f"dpi: expected an integer in [50, 600], got {dpi!r}")
    if not plan.uavs:
        raise ExportError("the plan has no UAVs: nothing to report")
    check_report_target(out, force)  # fail before touching the disk
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        for name, _, draw in FIGURES:
            save_figure(draw(plan), tmp / name, dpi=dpi)
        text = render_markdown(plan, tuple((n, c) for n, c, _ in FIGURES))
        (tmp / REPORT_NAME).write_text(text, encoding="utf-8")
        tmp.chmod(0o755)
        _check_out(target, force)
        _publish(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target / REPORT_NAME
