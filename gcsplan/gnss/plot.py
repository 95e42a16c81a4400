"""PNG map of a GNSS analysis: the sky, then satellites in view and PDOP per flight level.

matplotlib is the optional ``plot`` extra; it is imported only here, and a
missing install is a one-line :class:`~gcsplan.errors.GnssError`. The figure is
drawn on an Agg canvas (no pyplot, no global state) and written atomically.
"""

from __future__ import annotations

import os
import tempfile
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from ..errors import GnssError
from .zones import GnssAnalysis

__all__ = ["MAX_PANELS", "plot_analysis", "shown_levels"]

MAX_PANELS = 4
"""Most flight levels drawn in one figure."""

_PDOP_TOP = 10.0
_PDOP_TICKS = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 10.0)
_SYSTEM_STYLE = {"gps": ("tab:blue", "o"), "galileo": ("tab:green", "s")}


def _matplotlib() -> Any:
    try:
        import matplotlib
        import matplotlib.collections
        import matplotlib.colors
        import matplotlib.patches
        import matplotlib.path
        import matplotlib.ticker
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise GnssError(
            "the PNG map needs matplotlib, the optional 'plot' extra: pip install 'gcsplan[plot]'"
        ) from None
    return matplotlib, Figure, FigureCanvasAgg


def _path(matplotlib: Any, geom: Any) -> Any:
    """A matplotlib Path of a (multi)polygon with its holes (rings oriented for even filling)."""
    from shapely.geometry.polygon import orient

    verts, codes = [], []
    path_cls = matplotlib.path.Path
    for poly in shapely.get_parts(geom):
        poly = orient(poly, sign=1.0)
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords)[:, :2]
            verts.append(xy)
            codes.append(
                [path_cls.MOVETO] + [path_cls.LINETO] * (len(xy) - 2) + [path_cls.CLOSEPOLY]
            )
    if not verts:
        return None
    return path_cls(np.concatenate(verts), np.concatenate(codes))


def _draw_buildings(matplotlib: Any, ax: Any, analysis: GnssAnalysis, z: float) -> None:
    """Buildings reaching level ``z`` filled grey; lower ones (open air at ``z``) outlined."""
    solid: list[Any] = []
    low: list[Any] = []
    for b in analysis.scenario.buildings:
        path = _path(matplotlib, b.footprint)
        if path is not None:
            (solid if b.base <= z <= b.height else low).append(path)
    collections = matplotlib.collections
    solid_style = {"facecolor": "0.6", "edgecolor": "0.3", "linewidth": 0.4, "zorder": 2}
    low_style = {"facecolor": "none", "edgecolor": "0.35", "linewidth": 0.5, "zorder": 2}
    ax.add_collection(collections.PathCollection(solid, **solid_style))
    ax.add_collection(collections.PathCollection(low, linestyle=":", **low_style))


def _draw_zones(matplotlib: Any, ax: Any, analysis: GnssAnalysis, z: float) -> None:
    """Zones whose prism reaches level ``z``: derived solid red, the user's dashed magenta."""
    for zone in analysis.scenario.zones:
        if not zone.floor <= z <= zone.ceiling:
            continue
        derived = zone.origin == "derived"
        colour = "red" if derived else "magenta"
        patch = matplotlib.patches.PathPatch(
            _path(matplotlib, zone.footprint), facecolor="none", edgecolor=colour,
            linewidth=1.5, linestyle="-" if derived else "--", zorder=4,
        )  # fmt: skip
        ax.add_patch(patch)
        p = zone.footprint.representative_point()
        ax.annotate(
            zone.id, (p.x, p.y), fontsize=6.5, color="black", ha="center", va="center",
            bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": colour, "lw": 0.7,
                  "alpha": 0.85},
            zorder=5,
        )  # fmt: skip


def _skyplot(ax: Any, analysis: GnssAnalysis) -> None:
    sky = analysis.visibility.sky
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.set_rlim(0, 90)
    ax.set_rticks([0, 30, 60, 90 - analysis.visibility.mask_deg])
    ax.set_yticklabels(["90°", "60°", "30°", f"mask {analysis.visibility.mask_deg:g}°"], fontsize=7)
    for system in sorted(set(sky.systems)):
        sel = [i for i, s in enumerate(sky.systems) if s == system]
        colour, marker = _SYSTEM_STYLE.get(system, ("tab:gray", "^"))
        ax.scatter(
            np.radians(sky.azimuth[sel]), 90.0 - sky.elevation[sel],
            c=colour, marker=marker, s=36, label=f"{system} ({len(sel)})", zorder=3,
        )  # fmt: skip
        for i in sel:
            ax.annotate(
                sky.names[i], (np.radians(sky.azimuth[i]), 90.0 - sky.elevation[i]),
                fontsize=6, xytext=(4, 3), textcoords="offset points",
            )  # fmt: skip
    ax.set_title("Satellites above the mask (open sky)", fontsize=10)
    ax.legend(loc="lower left", bbox_to_anchor=(1.02, 0.0), fontsize=8, frameon=False)


def _level_panel(
    matplotlib: Any, ax: Any, analysis: GnssAnalysis, data: Any, li: int, **imshow: Any
) -> Any:
    vm = analysis.visibility
    img = ax.imshow(
        np.ma.masked_where(vm.inside[li], data), origin="lower", extent=vm.grid.extent,
        interpolation="nearest", zorder=1, **imshow,
    )  # fmt: skip
    z = float(vm.grid.levels[li])
    _draw_buildings(matplotlib, ax, analysis, z)
    _draw_zones(matplotlib, ax, analysis, z)
    x0, x1, y0, y1 = vm.grid.extent
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    ax.set_xlabel("east (m)", fontsize=8)
    ax.set_ylabel("north (m)", fontsize=8)
    return img


def shown_levels(levels: Any, most: int = MAX_PANELS) -> list[int]:
    """Indices of at most ``most`` levels to draw: lowest, highest and evenly between."""
    n = len(levels)
    if n <= most:
        return list(range(n))
    return sorted({round(float(v)) for v in np.linspace(0, n - 1, most)})


def plot_analysis(analysis: GnssAnalysis, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Write the map of ``analysis`` as a PNG at ``path`` (atomically); returns the path.

    One row per flight level (at most :data:`MAX_PANELS`; with more levels the
    lowest, the highest and evenly spaced ones between), satellites in view on
    the left and PDOP on the right, under a sky plot and the zone table.
    """
    matplotlib, figure_cls, canvas_cls = _matplotlib()
    colors = matplotlib.colors
    vm = analysis.visibility
    rows = shown_levels(vm.grid.levels)
    height = 4.4 + 5.0 * len(rows)
    fig = figure_cls(figsize=(12.5, height))
    canvas_cls(fig)
    grid = fig.add_gridspec(
        len(rows) + 1, 2, height_ratios=[0.85] + [1.0] * len(rows),
        left=0.06, right=0.97, bottom=0.75 / height, top=1.0 - 1.1 / height,
        hspace=0.3, wspace=0.12,
    )  # fmt: skip
    _skyplot(fig.add_subplot(grid[0, 0], projection="polar"), analysis)
    info = fig.add_subplot(grid[0, 1])
    info.axis("off")
    text = _summary_text(analysis)
    if len(rows) < len(vm.grid.levels):
        text += "\n\nmaps shown for " + ", ".join(f"{vm.grid.levels[i]:g}" for i in rows) + " m"
    info.text(0, 1.0, text, va="top", family="monospace", fontsize=8)

    top = max(int(vm.n_visible.max()), 4) if vm.n_visible.size else 4
    sat_cmap = matplotlib.colormaps["viridis"].resampled(top + 1)
    sat_norm = colors.BoundaryNorm(np.arange(-0.5, top + 1.5), top + 1)
    pdop_cmap = matplotlib.colormaps["magma_r"].with_extremes(over="black")
    pdop_norm = colors.LogNorm(vmin=1.0, vmax=_PDOP_TOP)
    for row, li in enumerate(rows, start=1):
        z = float(vm.grid.levels[li])
        ax_n = fig.add_subplot(grid[row, 0])
        img = _level_panel(
            matplotlib, ax_n, analysis, vm.n_visible[li], li, cmap=sat_cmap, norm=sat_norm
        )
        ax_n.set_title(f"Satellites in view at {z:g} m", fontsize=10)
        bar = fig.colorbar(img, ax=ax_n, ticks=range(0, top + 1), shrink=0.85)
        bar.set_label("satellites in view", fontsize=8)
        bar.ax.tick_params(labelsize=7)
        ax_p = fig.add_subplot(grid[row, 1])
        pdop = np.where(np.isfinite(vm.pdop[li]), vm.pdop[li], 1e9)
        img = _level_panel(matplotlib, ax_p, analysis, pdop, li, cmap=pdop_cmap, norm=pdop_norm)
        ax_p.set_title(f"PDOP at {z:g} m (black: no fix or > {_PDOP_TOP:g})", fontsize=10)
        bar = fig.colorbar(img, ax=ax_p, extend="max", shrink=0.85, ticks=_PDOP_TICKS)
        bar.ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        bar.ax.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        bar.set_label("PDOP", fontsize=8)
        bar.ax.tick_params(labelsize=7)
    when = vm.time.strftime("%Y-%m-%d %H:%M:%S UTC")
    fig.suptitle(f"{analysis.scenario.name}: GNSS at {when}", fontsize=13, y=1.0 - 0.2 / height)
    notes = (
        "Grey: buildings at that level (dotted outline: lower buildings). Red: derived zones; "
        "magenta dashed: user zones, drawn where their prism reaches the level."
    )
    if analysis.scenario.attribution:
        notes += f"\nBuilding data {analysis.scenario.attribution}"
    fig.text(0.01, 0.1 / height, notes, fontsize=8.5, va="bottom")
    out = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".png", dir=out.parent or ".")
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=dpi)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def _summary_text(analysis: GnssAnalysis) -> str:
    vm = analysis.visibility
    p = analysis.params
    levels = ", ".join(f"{z:g}" for z in vm.grid.levels)
    lines = [
        *textwrap.wrap(
            f"grid {vm.grid.spacing:g} m, {len(vm.grid.x)} x {len(vm.grid.y)} cells, "
            f"levels {levels} m",
            width=72,
        ),
        f"mask {vm.mask_deg:g} deg; a cell fails with < {p.min_satellites} satellites "
        f"or PDOP > {p.pdop_max:g}",
        f"fathers for {p.coop}; zones smaller than {p.min_area:g} m² dropped",
        "",
        f"{'zone':<6}{'levels m':>12}{'area m²':>10}{'sats':>6}{'PDOP':>7}{'fathers':>9}",
    ]
    for s in analysis.summaries[:14]:
        pdop = "inf" if not np.isfinite(s.worst_pdop) else f"{s.worst_pdop:.1f}"
        lv = f"{s.levels[0]:g}-{s.levels[-1]:g}" if len(s.levels) > 1 else f"{s.levels[0]:g}"
        lines.append(
            f"{s.zone.id:<6}{lv:>12}{s.area:>10.0f}{s.worst_satellites:>6}{pdop:>7}{s.fathers:>9}"
        )
    if len(analysis.summaries) > 14:
        lines.append(f"... and {len(analysis.summaries) - 14} more")
    if not analysis.summaries:
        lines.append("(no challenging zone found)")
    return "\n".join(lines)
