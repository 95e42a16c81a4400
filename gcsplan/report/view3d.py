"""3D view of a FleetPlan (the paper's Figure 15): the scene of the top view, in height.

Buildings, zones and no-fly zones are translucent prisms outlined along their
roofs, floors and corners; the paths are drawn over them (not hidden) so every
UAV stays readable. Axes are metres in the plan's local ENU frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from ..planning.model import FleetPlan
from .figures import (
    draw_uav_paths,
    extent,
    father_points,
    finish_scene,
    path_points,
    title,
)
from .style import (
    BUILDING_EDGE,
    BUILDING_FACE,
    NO_FLY_EDGE,
    ZONE_EDGE,
    ZONE_FACE,
    matplotlib_modules,
    new_figure,
)

__all__ = ["view_3d"]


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
    x0, y0, x1, y1 = extent(plan, paths)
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
    handles = draw_uav_paths(
        ax, plan, paths, lambda ax, p, kw: ax.plot(p[:, 0], p[:, 1], p[:, 2], **kw)
    )
    tg = np.array(list(s.targets.values()), dtype=float).reshape(-1, 3)
    ax.plot(
        tg[:, 0], tg[:, 1], tg[:, 2], ls="", marker="o", mfc="white", mec="black", ms=4.5, zorder=6
    )
    fp = father_points(plan)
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
    ax.set_title(title(plan, "3D view"), fontsize=11)
    finish_scene(mpl, fig, plan, handles)
    return fig
