"""``gcsplan gnss``: GNSS-challenging zones from the buildings and the sky at mission time."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..errors import GnssError

_COOP = ("rf-ranging", "camera")


def register(sub: argparse._SubParsersAction) -> None:
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "gnss",
        help="derive GNSS-challenging zones from the 3D city and the satellites at mission time",
        description="Map satellites in view and PDOP over the scenario's flight levels at the "
        "mission time, turn the cells where positioning fails into challenging zones with the "
        "fathers each needs, print them, and optionally draw the map and write the zones into "
        "the scenario's GeoJSON file.",
    )
    p.add_argument(
        "dir",
        nargs="?",
        default=None,
        metavar="DIR",
        help="scenario folder (default: the shipped default scenario)",
    )
    p.add_argument(
        "--time",
        required=True,
        help="mission time, ISO 8601 with a zone, e.g. 2026-06-01T10:00:00Z",
    )
    p.add_argument("--png", metavar="PATH", help="write the map (needs the 'plot' extra)")
    p.add_argument(
        "--write",
        action="store_true",
        help="write the derived zones into the scenario's GeoJSON file "
        "(replacing zones derived earlier)",
    )
    p.add_argument(
        "--coop",
        default="rf-ranging",
        choices=_COOP,
        help="cooperative sensor of the fathers: rf-ranging gives 1 measurement per "
        "father, camera 2 (default rf-ranging)",
    )
    p.add_argument(
        "--spacing", type=float, default=2.0, metavar="M", help="grid spacing, metres (default 2)"
    )
    p.add_argument(
        "--levels",
        metavar="Z,Z,...",
        help="flight levels, metres above ground (default: target altitudes and zone ceilings)",
    )
    p.add_argument(
        "--mask",
        type=float,
        default=10.0,
        metavar="DEG",
        help="elevation mask, degrees (default 10)",
    )
    p.add_argument(
        "--pdop-max",
        type=float,
        default=6.0,
        metavar="X",
        help="a cell with a larger PDOP fails (default 6)",
    )
    p.add_argument(
        "--min-sats",
        type=int,
        default=4,
        metavar="N",
        help="a cell with fewer satellites in view fails (default 4)",
    )
    p.add_argument(
        "--min-area",
        type=float,
        default=20.0,
        metavar="M2",
        help="drop zones smaller than this, square metres (default 20)",
    )
    p.add_argument(
        "--constellations",
        default=None,
        metavar="LIST",
        help="gps,galileo (default both; with --tle: every system in the file)",
    )
    p.add_argument(
        "--tle",
        metavar="FILE",
        help="real orbits from a TLE file instead of the nominal constellations "
        "(needs the 'gnss' extra)",
    )
    p.add_argument(
        "--tle-max-age",
        type=float,
        default=30.0,
        metavar="DAYS",
        help="refuse TLEs further than this from the mission time (default 30)",
    )
    p.set_defaults(run=run)


def _levels(text: str | None) -> tuple[float, ...] | None:
    if text is None:
        return None
    out = []
    for item in text.split(","):
        try:
            out.append(float(item))
        except ValueError:
            raise GnssError(
                f"--levels: {item.strip()!r} is not a number (give e.g. 10,20,30)"
            ) from None
    return tuple(out)


def _sources(args: argparse.Namespace, seconds: float) -> list[Any]:
    from ..gnss.constellation import SYSTEMS, SystemSubset, nominal_constellations

    wanted = None
    if args.constellations is not None:
        wanted = [s.strip().lower() for s in args.constellations.split(",") if s.strip()]
        if not wanted:
            raise GnssError("--constellations: give at least one, e.g. gps,galileo")
    if args.tle is None:
        return list(nominal_constellations(wanted or SYSTEMS))
    from ..gnss.tle import load_tle

    tle = load_tle(args.tle)
    tle.check_age(seconds, args.tle_max_age)
    if wanted is None:
        return [tle]
    if not any(s in wanted for s in tle.systems):
        found = ", ".join(sorted(set(tle.systems)))
        raise GnssError(f"{args.tle}: no satellite of {', '.join(wanted)} (the file has {found})")
    return [SystemSubset(tle, tuple(wanted))]


def _table(analysis: Any) -> str:
    import numpy as np

    header = ("zone", "levels (m)", "area (m²)", "worst sats", "worst PDOP", "fathers", "targets")
    rows = []
    for s in analysis.summaries:
        lv = f"{s.levels[0]:g}–{s.levels[-1]:g}" if len(s.levels) > 1 else f"{s.levels[0]:g}"
        pdop = f"{s.worst_pdop:.1f}" if np.isfinite(s.worst_pdop) else "no fix"
        targets = ",".join(s.zone.target_ids) or "-"
        rows.append((s.zone.id, lv, f"{s.area:.0f}", str(s.worst_satellites), pdop,
                     str(s.fathers), targets))  # fmt: skip
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(h.ljust(w) if i in (0, 6) else h.rjust(w)
                       for i, (h, w) in enumerate(zip(r, widths, strict=True))).rstrip()
             for r in [header, *rows]]  # fmt: skip
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    import numpy as np

    from ..gnss.geojson import derived_ids, features_path, write_zones_geojson
    from ..gnss.progress import ProgressBar
    from ..gnss.regions import ZoneParams
    from ..gnss.timeutil import j2000_seconds, parse_utc
    from ..gnss.visibility import VisibilityParams
    from ..gnss.zones import analyse
    from ..scenario.load import load_scenario, shipped_scenarios

    when = parse_utc(args.time)
    vis = VisibilityParams(spacing=args.spacing, levels=_levels(args.levels), mask_deg=args.mask)
    zp = ZoneParams(min_satellites=args.min_sats, pdop_max=args.pdop_max, coop=args.coop,
                    min_area=args.min_area)  # fmt: skip
    sources = _sources(args, float(j2000_seconds(when)[0]))
    scenario = load_scenario(args.dir)
    shipped = {p.resolve() for p in shipped_scenarios().values()}
    if args.write and scenario.directory.resolve() in shipped:
        raise GnssError(
            f"--write: {scenario.directory} is a scenario shipped with gcsplan; copy the folder "
            "and run on the copy"
        )
    path = features_path(scenario)
    analysis = analyse(scenario, when, vis, zp, sources, ProgressBar("gnss"), derived_ids(path))

    vm = analysis.visibility
    counts = {s: vm.sky.systems.count(s) for s in sorted(set(vm.sky.systems))}
    listed = ", ".join(f"{k} {v}" for k, v in counts.items()) or "none"
    failing = float(analysis.failing.sum()) / max(int((~vm.inside).sum()), 1)
    print(f"{scenario.name} at {when.strftime('%Y-%m-%dT%H:%M:%SZ')}: {len(vm.sky)} satellites "
          f"above {vm.mask_deg:g}° ({listed}); {vm.grid.cells} cells on levels "
          f"{', '.join(f'{z:g}' for z in vm.grid.levels)} m; {failing:.1%} of open-air cells "
          f"fail; {len(analysis.summaries)} zone(s), fathers for {zp.coop}")  # fmt: skip
    if analysis.summaries:
        print(_table(analysis))
    for line in analysis.warnings:
        print(f"gcsplan: warning: {line}", file=sys.stderr)
    if args.png:
        from ..gnss.plot import plot_analysis

        print(f"map: {plot_analysis(analysis, args.png)}")
    if args.write:
        notes = [
            f"worst cell {s.worst_satellites} satellites in view, PDOP "
            f"{s.worst_pdop:.1f}; {zp.coop}" if np.isfinite(s.worst_pdop)
            else f"worst cell {s.worst_satellites} satellites in view, no fix; {zp.coop}"
            for s in analysis.summaries
        ]  # fmt: skip
        written = write_zones_geojson(scenario, analysis.derived, when, notes, path)
        print(f"wrote {len(analysis.summaries)} derived zone(s) to {written}")
    return 0
