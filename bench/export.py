"""Export speed: a 20-UAV fleet with about 1000 mission items per UAV, every format; prints a table.

    python bench/export.py [--uavs N] [--targets T] [--repeat R]

The plan is synthetic (no planner needed): each UAV climbs from its own slot, serves T targets
(2 s holds, ~30 m apart) along a curved route of quintic legs in a 600 m square, and lands. Times
are the best of R runs, in-process, for: mission items (adaptive chords, speed model, delays
off), each writer, each reader, setpoint generation, and the whole atomic ``export_fleet``.
The issue's target is the line "all mission formats": the mission items plus the four writers
made from them (.plan, .waypoints, fleet.json, routes.geojson), setpoint CSVs left out. CPU
time is printed beside wall time because the machine may be shared.
"""

from __future__ import annotations

import argparse
import platform
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gcsplan.planning.model import FleetPlan, ScenarioSummary, Trajectory, UavPlan, Waypoint
from mission_export.export import ExportParams, export_fleet
from mission_export.geojson import read_routes, routes_document, write_routes
from mission_export.manifest import manifest_document, read_manifest, write_manifest
from mission_export.qgc_plan import read_qgc_plan, write_qgc_plan
from mission_export.sampling import SamplingParams, fleet_missions, setpoints_for_uav
from mission_export.setpoints import read_setpoints, write_setpoints
from mission_export.wpl import read_wpl, write_wpl

CRUISE, ACCEL = 10.0, 4.0


def _quintic(p0, v0, p1, v1, T):
    m = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    rhs = np.stack([p1 - p0 - v0 * T, v1 - v0, np.zeros(3)])
    c345 = np.linalg.solve(m, rhs)
    return np.vstack([p0, v0, np.zeros(3), c345]).T  # (3, 6)


def _uav(uid: int, targets: int, rng: np.random.Generator) -> UavPlan:
    home = np.array([5.0 * uid, 0.0, 0.0])
    top = home + np.array([0.0, 0.0, 25.0])
    pts = [home, top]
    kinds = ["slot", "slot"]
    xy = top[:2].copy()
    for _ in range(targets):  # a random walk of ~50 m steps inside a 600 m square
        xy = np.clip(xy + rng.normal(0, 22, 2), -300, 300)
        pts.append(np.r_[xy, rng.uniform(20, 40)])
        kinds.append("target")
    pts += [top, home]
    kinds += ["slot", "slot"]
    pts = np.array(pts)
    n = len(pts)
    seg_t = [max(np.linalg.norm(pts[i + 1] - pts[i]) / (0.5 * CRUISE), 5.0) for i in range(n - 1)]
    vel = np.zeros((n, 3))
    for i in range(2, n - 2):  # targets are flown through at the mean speed, tangentially
        d = pts[i + 1] - pts[i - 1]
        vel[i] = (
            d
            / np.linalg.norm(d)
            * min(
                np.linalg.norm(pts[i] - pts[i - 1]) / seg_t[i - 1],
                np.linalg.norm(pts[i + 1] - pts[i]) / seg_t[i],
            )
        )
    coefs, times, wps, t = [], [], [], 0.0
    for i in range(n):
        if i:
            coefs.append(_quintic(pts[i - 1], vel[i - 1], pts[i], vel[i], seg_t[i - 1]))
            times.append(seg_t[i - 1])
            t += seg_t[i - 1]
        hold = 2.0 if kinds[i] == "target" else 0.0
        arr = t
        if hold:
            c = np.zeros((3, 6))
            c[:, 0] = pts[i]
            coefs.append(c)
            times.append(hold)
            t += hold
        wps.append(
            Waypoint(
                kinds[i],
                tuple(pts[i]),
                arr,
                t,
                id=f"T{uid}-{i}" if hold else None,
                stop=bool(hold) or kinds[i] == "slot",
            )
        )
    tr = Trajectory(0.0, np.array(times), np.transpose(np.array(coefs), (1, 0, 2)))
    s = np.linspace(0, tr.end_time, int(tr.end_time * 20))
    vmax = float(np.max(np.linalg.norm(tr.evaluate(s, 1), axis=1)))
    amax = float(np.max(np.linalg.norm(tr.evaluate(s, 2), axis=1)))
    return UavPlan(uid, tuple(wps), 0.0, tr.end_time, tuple(home), tr, vmax, amax)


def synthetic_plan(uavs: int, targets: int, seed: int = 1) -> FleetPlan:
    """A plan of ``uavs`` UAVs with ``targets`` served targets each."""
    rng = np.random.default_rng(seed)
    plans = tuple(_uav(i + 1, targets, rng) for i in range(uavs))
    vmax = max(u.max_speed or 0 for u in plans)
    amax = max(u.max_acceleration or 0 for u in plans)
    scenario = ScenarioSummary(
        name="bench-synthetic",
        origin={"lat": 60.1699, "lon": 24.9384, "alt": 10.0},
        ground_alt_amsl=10.0,
        depot=(0.0, 0.0, 0.0),
        targets={},
        obstacles=(),
        zones=(),
        cruise_speed=max(CRUISE, vmax),
        challenging_speed=2.0,
        max_acceleration=max(ACCEL, amax),
        safety_margin=3.0,
    )
    return FleetPlan(scenario, plans, (), max(u.flight_time for u in plans))


def best(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Best wall time and best CPU time (process) of ``repeat`` calls, seconds."""
    wall, cpu = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def main() -> None:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--uavs", type=int, default=20)
    ap.add_argument("--targets", type=int, default=150)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    plan = synthetic_plan(args.uavs, args.targets)
    params = SamplingParams()
    missions = fleet_missions(plan, params)
    items = [len(m.items) for m in missions]
    tmp = Path(tempfile.mkdtemp(prefix="gcsplan-bench-"))
    try:
        files = {
            m.uav: {
                "plan": f"u{m.uav}.plan",
                "waypoints": f"u{m.uav}.waypoints",
                "setpoints": f"u{m.uav}.csv",
            }
            for m in missions
        }
        sps = [setpoints_for_uav(u, 20.0) for u in plan.uavs]
        doc = manifest_document(plan, missions, files, tolerance=1.0, setpoint_rate=20.0)
        rows = [
            ("mission items (sampling)", lambda: fleet_missions(plan, params)),
            (
                "write .plan",
                lambda: [write_qgc_plan(tmp / files[m.uav]["plan"], m) for m in missions],
            ),
            (
                "write .waypoints",
                lambda: [write_wpl(tmp / files[m.uav]["waypoints"], m) for m in missions],
            ),
            ("write fleet.json", lambda: write_manifest(tmp / "fleet.json", doc)),
            (
                "routes document + write",
                lambda: write_routes(tmp / "r.geojson", routes_document(plan, missions)),
            ),
            ("setpoints 20 Hz (make)", lambda: [setpoints_for_uav(u, 20.0) for u in plan.uavs]),
            (
                "write setpoints CSV",
                lambda: [write_setpoints(tmp / f"u{s.uav}.csv", s) for s in sps],
            ),
            ("read .plan", lambda: [read_qgc_plan(tmp / f["plan"]) for f in files.values()]),
            ("read .waypoints", lambda: [read_wpl(tmp / f["waypoints"]) for f in files.values()]),
            ("read fleet.json", lambda: read_manifest(tmp / "fleet.json")),
            ("read routes.geojson", lambda: read_routes(tmp / "r.geojson")),
            (
                "read setpoints CSV",
                lambda: [read_setpoints(tmp / f["setpoints"]) for f in files.values()],
            ),
        ]
        results = [(name, best(fn, args.repeat)) for name, fn in rows]
        out = tmp / "export"

        def whole() -> None:
            export_fleet(plan, out, ExportParams(sampling=params), force=True)

        results.append(("export_fleet (all of it, atomic)", best(whole, args.repeat)))
        size = sum(p.stat().st_size for p in out.iterdir()) / 1e6
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    flights = [u.flight_time for u in plan.uavs]
    item_formats = (
        "write .plan",
        "write .waypoints",
        "write fleet.json",
        "routes document + write",
    )
    print(
        f"export benchmark: {args.uavs} UAVs, items per UAV min {min(items)} / mean "
        f"{np.mean(items):.0f} / max {max(items)} (total {sum(items)}), flights "
        f"{min(flights):.0f}-{max(flights):.0f} s, "
        f"setpoints {sum(len(s.t) for s in sps)} rows at 20 Hz; "
        f"{platform.machine()}, Python {platform.python_version()}, best of {args.repeat}"
    )
    print(f"{'stage':<40} {'wall s':>8} {'cpu s':>8}")
    for name, (w, c) in results:
        print(f"{name:<40} {w:>8.3f} {c:>8.3f}")
    w = sum(r[1][0] for r in results if r[0] in item_formats)
    c = sum(r[1][1] for r in results if r[0] in item_formats)
    print(f"{'mission-item formats (sum of 4)':<40} {w:>8.3f} {c:>8.3f}")
    sampling = dict(results)["mission items (sampling)"]
    print(
        f"{'all mission formats (items + 4 writers)':<40} {w + sampling[0]:>8.3f} "
        f"{c + sampling[1]:>8.3f}   target < 1 s"
    )
    print(f"export folder size: {size:.1f} MB")


if __name__ == "__main__":
    main()
