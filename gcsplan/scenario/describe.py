"""A readable, aligned text summary of a Scenario (what ``gcsplan scenario check`` prints)."""

from __future__ import annotations

from collections.abc import Sequence

from .model import Scenario

__all__ = ["describe_scenario"]

_LABEL = 13


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], right: set[int]) -> list[str]:
    """Columns padded to their widest cell; columns in ``right`` right-aligned."""
    widths = [max(len(header[i]), *(len(r[i]) for r in rows)) for i in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        parts = [
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        return (" " * (_LABEL + 2) + "  ".join(parts)).rstrip()

    return [line(header), *(line(r) for r in rows)]


def _field(label: str, text: str) -> str:
    return f"{label:<{_LABEL}}  {text}"


def describe_scenario(s: Scenario) -> str:
    """Name, area, buildings, obstacles, zones, targets, depot, fleet, attribution, warnings."""
    out: list[str] = []
    title = s.name + (f" - {s.description}" if s.description else "")
    out.append(_field("scenario", title))
    out.append(_field("folder", str(s.directory)))
    f = s.frame
    out.append(
        _field("origin", f"{f.lat:.7f} N, {f.lon:.7f} E, ground {s.ground_alt_amsl:g} m AMSL")
    )
    if s.area is not None:
        la0, lo0, la1, lo1 = s.area.latlon_bounds
        x0, y0, x1, y1 = s.area.enu_bounds
        out.append(_field("area", f"lat {la0:.6f} .. {la1:.6f} N, lon {lo0:.6f} .. {lo1:.6f} E"))
        out.append(
            _field(
                "",
                f"ENU x {x0:.1f} .. {x1:.1f} m, y {y0:.1f} .. {y1:.1f} m "
                f"({x1 - x0:.0f} m x {y1 - y0:.0f} m)",
            )
        )
    counts = s.height_source_counts()
    sources = ", ".join(
        f"{name} {counts[key]}"
        for key, name in (
            ("height", "height tag"),
            ("levels", "levels"),
            ("default", "default"),
            ("feature", "feature"),
        )
        if counts[key]
    )
    out.append(
        _field(
            "buildings",
            f"{len(s.buildings)} ({sources or 'none'}); "
            f"default height {s.default_building_height:g} m",
        )
    )
    nb = sum(1 for o in s.obstacles if o.kind == "building")
    nf = len(s.obstacles) - nb
    top = max((o.ceiling for o in s.obstacles), default=0.0)
    out.append(_field("obstacles", f"{nb} merged building prisms, {nf} no-fly; highest {top:g} m"))
    out.append(_field("zones", f"{len(s.zones)} challenging"))
    if s.zones:
        rows = [
            [
                z.id,
                str(z.fathers),
                f"{z.floor:g}-{z.ceiling:g}",
                f"{z.footprint.area:.0f}",
                " ".join(z.target_ids) if z.target_ids else "(none: an obstacle for all)",
            ]
            for z in s.zones
        ]
        out += _table(["id", "fathers", "height m", "area m2", "targets"], rows, {1, 2, 3})
    in_zones = sum(1 for t in s.targets if t.zone)
    out.append(_field("targets", f"{len(s.targets)} ({in_zones} in zones)"))
    rows = [
        [
            t.id,
            f"{t.position[0]:.1f}",
            f"{t.position[1]:.1f}",
            f"{t.position[2]:.1f}",
            f"{t.service_time:g}",
            t.zone or "-",
        ]
        for t in s.targets
    ]
    out += _table(["id", "east m", "north m", "alt m", "service s", "zone"], rows, {1, 2, 3, 4})
    d = s.depot.position
    lat, lon, _ = s.frame.to_geodetic(d)
    out.append(
        _field(
            "depot",
            f"{float(lat):.7f} N, {float(lon):.7f} E; ENU ({d[0]:.1f}, {d[1]:.1f}) m, "
            f"alt {d[2]:g} m",
        )
    )
    fl = s.fleet
    out.append(
        _field(
            "fleet",
            f"{fl.uavs} UAVs; cruise {fl.cruise_speed:g} m/s, in zones "
            f"{fl.challenging_speed:g} m/s, max acceleration {fl.max_acceleration:g} "
            "m/s2",
        )
    )
    p = s.planning
    out.append(
        _field(
            "planning",
            f"safety margin {p.safety_margin:g} m, slot spacing {p.slot_spacing:g} "
            f"m, alpha {p.alpha_min:g}..{p.alpha_max:g}",
        )
    )
    out.append(_field("attribution", s.attribution or "-"))
    out.append(_field("warnings", str(len(s.warnings)) if s.warnings else "none"))
    out += [" " * (_LABEL + 2) + w for w in s.warnings]
    return "\n".join(out)
