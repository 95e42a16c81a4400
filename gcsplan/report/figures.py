"""Top view and 3D view of a FleetPlan (the paper's Figures 14 and 15).

Both figures show the scene the plan carries in its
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
from .analysis import flown_length, positions, time_grid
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

__all__ = ["MAX_TARGET_LABELS", "path_points", "top_view", "view_3d", "zone_label_points"]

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


def _father_points(plan: FleetPlan) -> np.ndarray:
    pts = [f.point for z in plan.zones for f in z.fathers]
    return np.array(pts, dtype=float).reshape(-1, 3)


def _extent(plan: FleetPlan, paths: list[np.ndarray]) -> tuple[float, float, float, float]:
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
    busy.append(_father_points(plan)[:, :2])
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


def _legend_extras(mpl: Any, plan: FleetPlan) -> list[Any]:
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


def _attribution(fig: Any, plan: FleetPlan) -> None:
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


def _title(plan: FleetPlan, what: str) -> str:
    s = plan.scenario
    note = "" if all(u.trajectory is not None for u in plan.uavs) else " (waypoint legs)"
    return f"{s.name}: {what}, m = {len(plan.uavs)} UAVs, n = {len(s.targets)} targets{note}"


def top_view(plan: FleetPlan) -> Any:
    """The plan seen from above (paper Figure 14); returns a matplotlib Figure."""
    mpl = matplotlib_modules()
    s = plan.scenario
    paths = [path_points(u) for u in plan.uavs]
    x0, y0, x1, y1 = _extent(plan, paths)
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
    handles = []
    for k, (u, p) in enumerate(zip(plan.uavs, paths, strict=True)):
        (line,) = ax.plot(
            p[:, 0],
            p[:, 1],
            lw=1.6,
            zorder=4,
            label=_legend_label(u),
            **uav_style(k).line_kwargs(len(p)),
        )
        handles.append(line)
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
    fp = _father_points(plan)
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
    ax.set_title(_title(plan, "top view"), fontsize=11)
    handles += _legend_extras(mpl, plan)
    fig.legend(
        handles=handles,
        loc="outside right upper",
        fontsize=8.5,
        ncols=1 if len(handles) <= 22 else 2,
        frameon=False,
    )
    _attribution(fig, plan)
    return fig


def _corners(xy: np.ndarray, min_turn_deg: float = 20.0) -> np.ndarray:
    """Vertices of a closed ring (no closing point) where it turns by more than a few degrees."""
    d_in = xy - np.roll(xy, 1, axis=0)
    d_out = np.roll(xy, -1, axis=0) - xy
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    dot = np.einsum("ij,ij->i", d_in, d_out)
    turn = np.degrees(np.abs(np.arctan2(cross, dot)))
    return xy[turn > min_turn_deg]


def _prism_parts(
    ring: Any, holes: Any, floor: float, ceiling: float
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """A vertical prism for a 3D axes: wall quads, roof polygons and outline segments.

    The roof is triangulated around holes; the outlines are the roof and floor rings and
    the vertical edges at the footprint's corners (not at every vertex of a curved wall).
    """
    walls, lines = [], []
    for r in [ring, *holes]:
        xy = np.asarray(r, dtype=float)
        nxt = np.roll(xy, -1, axis=0)
        for a, b in zip(xy, nxt, strict=True):
            walls.append(
                np.array(
                    [
                        [a[0], a[1], floor],
                        [b[0], b[1], floor],
                        [b[0], b[1], ceiling],
                        [a[0], a[1], ceiling],
                    ]
                )
            )
        closed = np.vstack([xy, xy[:1]])
        for z in (floor, ceiling):
            lines.append(np.column_stack([closed, np.full(len(closed), z)]))
        lines += [np.array([[x, y, floor], [x, y, ceiling]]) for x, y in _corners(xy)]
    poly = Polygon(ring, list(holes))
    if holes:
        tris = shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
        roof = [np.asarray(t.exterior.coords)[:3] for t in tris]
    else:
        roof = [np.asarray(ring, dtype=float)]
    roofs = [np.column_stack([r[:, :2], np.full(len(r), ceiling)]) for r in roof]
    return walls, roofs, lines


def _add_prisms(
    ax: Any,
    art3d: Any,
    prisms: list[tuple[Any, Any, float, float]],
    face: str,
    edge: str,
    alpha: float,
    zorder: int,
) -> None:
    """Draw prisms translucent, outlined only along roof, floor and corners."""
    walls: list[np.ndarray] = []
    roofs: list[np.ndarray] = []
    lines: list[np.ndarray] = []
    for ring, holes, floor, ceiling in prisms:
        w, r, ln = _prism_parts(ring, holes, floor, ceiling)
        walls += w
        roofs += r
        lines += ln
    if not walls:
        return
    ax.add_collection3d(
        art3d.Poly3DCollection(
            walls + roofs, facecolor=face, edgecolor="none", alpha=alpha, zorder=zorder
        )
    )
    ax.add_collection3d(
        art3d.Line3DCollection(
            lines, colors=edge, linewidths=0.45, alpha=min(1.0, 2.0 * alpha), zorder=zorder
        )
    )


def view_3d(plan: FleetPlan, elev: float = 32.0, azim: float = -62.0) -> Any:
    """The plan in 3D (paper Figure 15); returns a matplotlib Figure.

    Paths are drawn over the translucent buildings (not hidden by them) so every
    UAV stays readable; heights are to scale unless the scene is very flat.
    """
    mpl = matplotlib_modules()
    s = plan.scenario
    fig = new_figure(10.5, 7.0)
    fig.set_layout_engine("constrained")
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False
    paths = [path_points(u) for u in plan.uavs]
    x0, y0, x1, y1 = _extent(plan, paths)
    view = shapely.box(x0, y0, x1, y1)
    top = max([float(np.max(p[:, 2])) for p in paths if len(p)] + [1.0])
    buildings = []
    for o in s.obstacles:
        if o.kind == "building" and Polygon(o.footprint).intersects(view):
            buildings.append((o.footprint, o.holes, o.floor, o.ceiling))
            top = max(top, o.ceiling)
    z_top = 1.08 * top
    art3d = mpl.art3d
    _add_prisms(ax, art3d, buildings, BUILDING_FACE, BUILDING_EDGE, 0.35, 1)
    nofly = [
        (o.footprint, o.holes, o.floor, min(o.ceiling, z_top))
        for o in s.obstacles
        if o.kind == "no_fly"
    ]
    _add_prisms(ax, art3d, nofly, NO_FLY_EDGE, NO_FLY_EDGE, 0.12, 2)
    zones = [(z.footprint, (), z.floor, z.ceiling) for z in s.zones]
    _add_prisms(ax, art3d, zones, ZONE_FACE, ZONE_EDGE, 0.4, 2)
    for z in s.zones:
        c = Polygon(z.footprint).representative_point()
        ax.text(
            c.x,
            c.y,
            z.ceiling + 2.0,
            z.id,
            fontsize=10,
            fontweight="bold",
            color=ZONE_EDGE,
            zorder=8,
            ha="center",
        )
    handles = []
    for k, (u, p) in enumerate(zip(plan.uavs, paths, strict=True)):
        (line,) = ax.plot(
            p[:, 0],
            p[:, 1],
            p[:, 2],
            lw=1.6,
            zorder=5,
            label=_legend_label(u),
            **uav_style(k).line_kwargs(len(p)),
        )
        handles.append(line)
    tg = np.array(list(s.targets.values()), dtype=float).reshape(-1, 3)
    ax.plot(
        tg[:, 0], tg[:, 1], tg[:, 2], ls="", marker="o", mfc="white", mec="black", ms=4.5, zorder=6
    )
    fp = _father_points(plan)
    ax.plot(fp[:, 0], fp[:, 1], fp[:, 2], ls="", marker="x", color="black", ms=8, mew=2.0, zorder=7)
    homes = np.array([u.home for u in plan.uavs], dtype=float)
    ax.plot(
        homes[:, 0],
        homes[:, 1],
        homes[:, 2],
        ls="",
        marker="s",
        mfc="white",
        mec="0.35",
        ms=4.5,
        zorder=6,
    )
    ax.plot([s.depot[0]], [s.depot[1]], [0.0], ls="", marker="*", color="0.2", ms=10, zorder=6)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_zlim(0.0, z_top)
    span = max(x1 - x0, y1 - y0)
    ax.set_box_aspect((x1 - x0, y1 - y0, max(z_top, 0.3 * span)))
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("east, m")
    ax.set_ylabel("north, m")
    ax.set_zlabel("up, m")
    ax.set_title(_title(plan, "3D view"), fontsize=11)
    handles += _legend_extras(mpl, plan)
    fig.legend(
        handles=handles,
        loc="outside right upper",
        fontsize=8.5,
        ncols=1 if len(handles) <= 22 else 2,
        frameon=False,
    )
    _attribution(fig, plan)
    return fig
