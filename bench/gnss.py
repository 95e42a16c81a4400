"""Time the GNSS analysis of helsinki-centre at several hours; prints a table.

    python bench/gnss.py [--runs N] [--spacing M] [--levels Z,Z,Z] [--scenario DIR]

Per mission time: satellites above the 10 deg mask (GPS + Galileo, nominal), grid
points, seconds for the visibility map (sky, ray/prism blocking, DOP) and for
the zones (failing cells, polygons, merge with the user's zones), grid points
per second over both, the share of open-air points that fail, and the zones
found. Each time is the median of N runs after one warm-up run.
Target: total <= 5 s at 2 m spacing on 3 flight levels.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from dataclasses import replace
from datetime import UTC, datetime

from gcsplan.gnss.regions import ZoneParams, extract_zones, failing_cells
from gcsplan.gnss.visibility import VisibilityParams, compute_visibility
from gcsplan.gnss.zones import merge_derived
from gcsplan.scenario.load import load_scenario, shipped_scenarios

HOURS = (0, 6, 10, 14, 18)


def _run(scenario, when, vp, zp):
    t0 = time.perf_counter()
    vmap = compute_visibility(scenario, when, vp)
    t1 = time.perf_counter()
    failing = failing_cells(vmap, zp)
    user = [z for z in scenario.zones if z.origin == "user"]
    padded = [replace(z, footprint=z.footprint.buffer(0.01, join_style="mitre")) for z in user]
    pieces = extract_zones(vmap, failing, scenario.obstacles, padded, zp)
    _, summaries = merge_derived(scenario, user, pieces)
    t2 = time.perf_counter()
    return vmap, failing, summaries, t1 - t0, t2 - t1


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="timed runs per mission time")
    parser.add_argument("--spacing", type=float, default=2.0, help="grid spacing, m")
    parser.add_argument("--levels", default="10,20,30", help="flight levels, m")
    parser.add_argument("--scenario", default=None, help="scenario folder (default: shipped)")
    args = parser.parse_args()
    folder = args.scenario or shipped_scenarios()["helsinki-centre"]
    scenario = load_scenario(folder)
    levels = tuple(float(v) for v in args.levels.split(","))
    vp = VisibilityParams(spacing=args.spacing, levels=levels)
    zp = ZoneParams()
    print(
        f"gnss analysis of {scenario.name}: {len(scenario.buildings)} buildings, "
        f"{args.spacing:g} m grid, levels {args.levels} m, GPS + Galileo, mask 10 deg; "
        f"median of {args.runs} runs (python {platform.python_version()}, {platform.machine()})"
    )
    header = (
        f"{'UTC time':<18}{'sats':>5}{'points':>9}{'vis s':>8}{'zones s':>9}{'total s':>9}"
        f"{'points/s':>11}{'failing':>9}{'zones':>7}"
    )
    print(header)
    print("-" * len(header))
    for hour in HOURS:
        when = datetime(2026, 6, 1, hour, tzinfo=UTC)
        vmap, failing, summaries, _, _ = _run(scenario, when, vp, zp)  # warm-up
        runs = [_run(scenario, when, vp, zp)[3:] for _ in range(args.runs)]
        t_vis = statistics.median(r[0] for r in runs)
        t_zone = statistics.median(r[1] for r in runs)
        total = statistics.median(r[0] + r[1] for r in runs)
        open_air = int((~vmap.inside).sum())
        print(
            f"{when.strftime('%Y-%m-%d %H:%M'):<18}{len(vmap.sky):>5}{vmap.grid.cells:>9}"
            f"{t_vis:>8.2f}{t_zone:>9.2f}{total:>9.2f}{vmap.grid.cells / total:>11,.0f}"
            f"{failing.sum() / max(open_air, 1):>9.1%}{len(summaries):>7}"
        )


if __name__ == "__main__":
    main()
