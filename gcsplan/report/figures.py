"""Top view of a FleetPlan (the paper's Figure 14), and the pieces it shares with the 3D view.

Both views show the scene the plan carries in its
:class:`~gcsplan.planning.model.ScenarioSummary` (buildings grey, challenging
zones shaded orange and labelled with their ids, no-fly zones hatched red), each
UAV's path in its own colour with its length in the legend, the targets, the
father points as black crosses and the launch/landing slots. A UAV's path is
its trajectory when it has one, else its timed waypoint polyline. A plan made
from OpenStreetMap data carries its attribution, printed under the figure.
Axes are metres in the plan's local ENU frame (x east, y north, z up).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from ..planning.model import FleetPlan, UavPlan
from .analysis import flown_length, id_ranges, idle_uavs, positions, time_grid
from .style import (
    BUILDING_EDGE,
    BUILDING_FACE,
    NO_FLY_EDGE,
    ZONE_EDGE,
    ZONE_FACE,
    matplotlib_modules,
    new_figure,
    uav_style,
)

__all__ = [
    "MAX_TARGET_LABELS",
    "draw_uav_paths",
    "path_points",
    "scene_legend",
    "top_view",
    "zone_label_points",
]

MAX_TARGET_LABELS = 40
"""Targets are labelled with their ids up to this many targets."""

_MAX_POINTS = 6000


def path_points(uav: UavPlan) -> np.ndarray:
    """Points (ENU m, ``(N, 3)``) along the path a UAV flies, for drawing."""
    if uav.trajectory is None:
        return np.array([w.enu for w in uav.waypoints], dtype=float)
    tr = uav.trajectory
    step = max(0.05, (tr.end_time - tr.start_time) / _MAX_POINTS)
    return positions(uav, time_grid(tr.start_time, tr.end_time, step))


def _legend_label(uav: UavPlan) -> str:
    length = flown_length(uav) if uav.trajectory is not None else uav.path_length
    return f"UAV {uav.id}: {length:.0f} m"


def father_points(plan: FleetPlan) -> np.ndarray:
    pts = [f.point for z in plan.zones for f in z.fathers]
    return np.array(pts, dtype=float).reshape(-1, 3)


def extent(plan: FleetPlan, paths: list[np.ndarray]) -> tuple[float, float, float, float]:
    """Bounds (x0, y0, x1, y1) of everything the mission touches, with a margin."""
    s = plan.scenario
    pts = [np.asarray(s.depot, dtype=float)[None, :2]]
    pts += [p[:, :2] for p in paths if len(p)]
    pts += [np.array(list(s.targets.values()), dtype=float).reshape(-1, 3)[:, :2]]
    pts += [np.array(z.footprint, dtype=float) for z in s.zones]
    pts += [np.array([u.home for u in plan.uavs], dtype=float)[:, :2]]
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = max(15.0, 0.06 * float(np.max(hi - lo)))
    return lo[0] - pad, lo[1] - pad, hi[0] + pad, hi[1] + pad


def _densify(p: np.ndarray, spacing: float) -> np.ndarray:
    """The 2D points of polyline ``p`` with extra points at most ``spacing`` m apart."""
    if len(p) < 2:
        return p[:, :2]
    seg = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
    out = [p[:1, :2]]
    for a, b, d in zip(p[:-1, :2], p[1:, :2], seg, strict=True):
        k = max(1, int(np.ceil(d / spacing)))
        f = np.linspace(0.0, 1.0, k + 1)[1:, None]
        out.append(a + f * (b - a))
    return np.concatenate(out)


def zone_label_points(plan: FleetPlan, paths: list[np.ndarray]) -> dict[str, tuple[float, float]]:
    """Where to write each zone's id: the point inside it farthest from paths and markers."""
    s = plan.scenario
    busy = [_densify(p, 2.0) for p in paths if len(p)]
    busy.append(np.array(list(s.targets.values()), dtype=float).reshape(-1, 3)[:, :2])
    busy.append(father_points(plan)[:, :2])
    pts = np.concatenate(busy) if busy else np.zeros((0, 2))
    out = {}
    for z in s.zones:
        poly = Polygon(z.footprint)
        x0, y0, x1, y1 = poly.bounds
        gx, gy = np.meshgrid(np.linspace(x0, x1, 9)[1:-1], np.linspace(y0, y1, 13)[1:-1])
        cand = np.column_stack([gx.ravel(), gy.ravel()])
        cand = cand[shapely.contains_xy(poly, cand[:, 0], cand[:, 1])]
        if len(cand) == 0 or len(pts) == 0:
            c = poly.representative_point()
            out[z.id] = (c.x, c.y)
            continue
        d = np.min(np.linalg.norm(cand[:, None, :] - pts[None, :, :], axis=2), axis=1)
        x, y = cand[int(np.argmax(d))]
        out[z.id] = (float(x), float(y))
    return out


def _axes_size(x0: float, y0: float, x1: float, y1: float) -> tuple[float, float]:
    """Width and height (inches) of a map axes with equal scales and a readable size."""
    ratio = (y1 - y0) / max(x1 - x0, 1e-9)
    w = 7.4
    h = w * ratio
    if h > 8.5:
        h, w = 8.5, 8.5 / ratio
    elif h < 4.0:
        h, w = 4.0, min(11.0, 4.0 / ratio)
    return w, h


def _patch_path(mpl: Any, ring: Any, holes: Any = ()) -> Any:
    poly = orient(Polygon(ring, list(holes)), sign=1.0)
    verts, codes = [], []
    for r in [poly.exterior, *poly.interiors]:
        xy = np.asarray(r.coords)[:, :2]
        verts.append(xy)
        codes += [mpl.path.Path.MOVETO] + [mpl.path.Path.LINETO] * (len(xy) - 2)
        codes += [mpl.path.Path.CLOSEPOLY]
    return mpl.path.Path(np.concatenate(verts), codes)


def scene_legend(mpl: Any, plan: FleetPlan) -> list[Any]:
    """Legend handles for the scene's symbols (UAV lines are added by the caller)."""
    patches, lines = mpl.patches, mpl.lines
    handles = [
        patches.Patch(facecolor=BUILDING_FACE, edgecolor=BUILDING_EDGE, label="building"),
        patches.Patch(
            facecolor=ZONE_FACE, edgecolor=ZONE_EDGE, alpha=0.6, label="challenging zone"
        ),
    ]
    if any(o.kind == "no_fly" for o in plan.scenario.obstacles):
        handles.append(
            patches.Patch(facecolor="none", edgecolor=NO_FLY_EDGE, hatch="///", label="no-fly zone")
        )
    handles += [
        lines.Line2D([], [], ls="", marker="o", mfc="white", mec="black", ms=5, label="target"),
        lines.Line2D([], [], ls="", marker="x", color="black", ms=7, mew=1.8, label="father point"),
        lines.Line2D(
            [], [], ls="", marker="s", mfc="white", mec="0.35", ms=5, label="launch/landing slot"
        ),
        lines.Line2D([], [], ls="", marker="*", color="0.2", ms=9, label="depot"),
    ]
    return handles


def attribution(fig: Any, plan: FleetPlan) -> None:
    if plan.scenario.attribution:
        fig.text(
            0.995,
            0.002,
            plan.scenario.attribution,
            ha="right",
            va="bottom",
            fontsize=7.5,
            color="0.25",
        )


def finish_scene(mpl: Any, fig: Any, plan: FleetPlan, handles: list[Any]) -> None:
    """The legend of a scene figure (the UAVs' ``handles``, then the scene's symbols) outside
    on the right, and the data attribution under it."""
    handles = handles + scene_legend(mpl, plan)
    fig.legend(
        handles=handles,
        loc="outside right upper",
        fontsize=8.5,
        ncols=1 if len(handles) <= 22 else 2,
        frameon=False,
    )
    attribution(fig, plan)


def title(plan: FleetPlan, what: str) -> str:
    s = plan.scenario
    note = "" if all(u.trajectory is not None for u in plan.uavs) else " (waypoint legs)"
    return f"{s.name}: {what}, m = {len(plan.uavs)} UAVs, n = {len(s.targets)} targets{note}"


def draw_uav_paths(ax: Any, plan: FleetPlan, paths: list[np.ndarray], plot: Any) -> list[Any]:
    """Draw every busy UAV's path in its style; returns legend handles (idle UAVs in one).

    ``plot(ax, points, kwargs)`` draws one path and returns the list of its lines.
    """
    mpl = matplotlib_modules()
    idle = set(idle_uavs(plan))
    handles = []
    for k, (u, p) in enumerate(zip(plan.uavs, paths, strict=True)):
        if u.id in idle:
            continue
        kw = {"lw": 1.6, "zorder": 5, "label": _legend_label(u)}
        kw.update(uav_style(k).line_kwargs(len(p)))
        handles.append(plot(ax, p, kw)[0])
    if idle:
        label = f"idle, stay home: UAV {id_ranges(sorted(idle))}"
        handles.append(mpl.lines.Line2D([], [], ls="none", label=label))
    return handles


def top_view(plan: FleetPlan) -> Any:
    """The plan seen from above (paper Figure 14); returns a matplotlib Figure."""
    mpl = matplotlib_modules()
    s = plan.scenario
    paths = [path_points(u) for u in plan.uavs]
    x0, y0, x1, y1 = extent(plan, paths)
    w, h = _axes_size(x0, y0, x1, y1)
    fig = new_figure(w + 2.6, h + 0.9)
    fig.set_layout_engine("constrained")
    ax = fig.add_subplot()
    coll = mpl.collections
    buildings = [
        _patch_path(mpl, o.footprint, o.holes) for o in s.obstacles if o.kind == "building"
    ]
    ax.add_collection(
        coll.PathCollection(
            buildings, facecolor=BUILDING_FACE, edgecolor=BUILDING_EDGE, linewidth=0.5, zorder=1
        )
    )
    nofly = [_patch_path(mpl, o.footprint, o.holes) for o in s.obstacles if o.kind == "no_fly"]
    if nofly:
        ax.add_collection(
            coll.PathCollection(
                nofly, facecolor="none", edgecolor=NO_FLY_EDGE, hatch="///", linewidth=1.0, zorder=2
            )
        )
    zones = [_patch_path(mpl, z.footprint) for z in s.zones]
    ax.add_collection(
        coll.PathCollection(
            zones, facecolor=ZONE_FACE, edgecolor=ZONE_EDGE, alpha=0.55, linewidth=1.0, zorder=2
        )
    )
    for zid, (lx, ly) in zone_label_points(plan, paths).items():
        ax.text(
            lx,
            ly,
            zid,
            ha="center",
            va="center",
            fontsize=10,
            fontweight="bold",
            color=ZONE_EDGE,
            zorder=6,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75},
        )
    handles = draw_uav_paths(ax, plan, paths, lambda ax, p, kw: ax.plot(p[:, 0], p[:, 1], **kw))
    tg = np.array(list(s.targets.values()), dtype=float).reshape(-1, 3)
    ax.plot(tg[:, 0], tg[:, 1], ls="", marker="o", mfc="white", mec="black", ms=5, zorder=5)
    if len(tg) <= MAX_TARGET_LABELS:
        for tid, (tx, ty, _) in s.targets.items():
            ax.annotate(
                tid,
                (tx, ty),
                xytext=(4, 4),
                textcoords="offset points",
                fontsize=7,
                color="0.15",
                zorder=6,
            )
    fp = father_points(plan)
    ax.plot(fp[:, 0], fp[:, 1], ls="", marker="x", color="black", ms=8, mew=2.0, zorder=7)
    homes = np.array([u.home for u in plan.uavs], dtype=float)
    ax.plot(homes[:, 0], homes[:, 1], ls="", marker="s", mfc="white", mec="0.35", ms=5, zorder=5)
    ax.plot([s.depot[0]], [s.depot[1]], ls="", marker="*", color="0.2", ms=10, zorder=6)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("east, m")
    ax.set_ylabel("north, m")
    ax.grid(True, color="0.9", lw=0.6, zorder=0)
    ax.set_title(title(plan, "top view"), fontsize=11)
    finish_scene(mpl, fig, plan, handles)
    return fig
