"""Trajectory stage benchmarks; prints tables (never part of the test pass/fail).

    python bench/trajectory.py [--repeat R] [--scenario NAME] [--uavs M ...] [--sweep]

1. Minimum-snap solve time for N = 20, 100, 1000, 10000 segments (3 axes, one
   factorisation), with the banded Cholesky and the scipy.sparse SuperLU paths.
   Random knots about 4 m/s apart, one rest knot in ten. Best of R runs.
2. The whole pipeline (``plan_mission``: routes, schedule, trajectories with their
   repairs and the separation search) on a shipped scenario (default
   paper-synthetic, M = 3 and 5), in-process: median of R runs per stage.
3. Largest speed and acceleration of each UAV against its limits, and the repairs.
4. With ``--sweep``: every fleet size 3..20 on both shipped scenarios, and 48 seeded
   random cities (10-30 targets, 3-10 UAVs): mission time, closest approach against
   the required separation, separation moves, compute time; a refusal prints its
   reason.
"""

from __future__ import annotations

import argparse
import importlib.util
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from gcsplan.errors import PlanningError
from gcsplan.planning.minsnap import solve_min_snap
from gcsplan.planning.pipeline import plan_mission
from gcsplan.scenario.load import load_scenario

SIZES = (20, 100, 1000, 10000)
STAGES = ("edges", "assignment", "improve", "fathers", "slots", "timing", "trajectory")


def _problem(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    durations = rng.uniform(0.5, 10.0, n)
    steps = rng.normal(size=(n, 3))
    steps *= (4.0 * durations / np.linalg.norm(steps, axis=1))[:, None]
    points = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    fixed = rng.random(n + 1) < 0.1
    fixed[[0, -1]] = True
    return durations, points, fixed


def _best(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def solve_table(repeat: int) -> None:
    """Solve time per size and method."""
    print(f"Minimum-snap solve, 3 axes, one factorisation (best of {repeat})")
    print(f"{'segments':>9} {'banded ms':>10} {'superlu ms':>11} {'unknowns':>9}")
    for n in SIZES:
        d, p, f = _problem(n)
        solve_min_snap(d, p, f)  # warm-up (caches)
        reps = repeat if n <= 1000 else max(1, repeat // 4)
        tb = _best(lambda d=d, p=p, f=f: solve_min_snap(d, p, f), reps)
        ts = _best(lambda d=d, p=p, f=f: solve_min_snap(d, p, f, method="superlu"), reps)
        print(f"{n:>9} {tb * 1e3:>10.2f} {ts * 1e3:>11.2f} {3 * int((~f).sum()):>9}")
    print()


def pipeline_table(name: str, uavs: int, repeat: int) -> None:
    """Median stage times of plan_mission, and per-UAV maxima."""
    sc = load_scenario(name).with_uavs(uavs)
    runs: list[dict[str, float]] = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        try:
            out = plan_mission(sc)
        except PlanningError as exc:  # a refusal is a result too: say it and go on
            print(f"Pipeline on {name}, m = {uavs}: refused after "
                  f"{1e3 * (time.perf_counter() - t0):.1f} ms:\n  {exc}\n")
            return
        runs.append({**out.timings, "total": time.perf_counter() - t0})
    assert out is not None
    print(f"Pipeline on {name}, m = {uavs}, in-process (median of {repeat})")
    print(f"{'stage':<34} {'ms':>9}")
    for k in STAGES:
        print(f"{k:<34} {1e3 * statistics.median(r.get(k, 0.0) for r in runs):>9.1f}")
    core = statistics.median(r["edges"] + r["assignment"] + r["timing"] for r in runs)
    print(f"{'edges + assignment + timing':<34} {1e3 * core:>9.1f}")
    total = statistics.median(r["total"] for r in runs)
    print(f"{'total (plan_mission)':<34} {1e3 * total:>9.1f}")
    print()
    fleet = sc.fleet
    sep = out.metrics.get("separation", {})
    print(
        f"Limits: v_cruise {fleet.cruise_speed} m/s, v_chall {fleet.challenging_speed} m/s, "
        f"a_max {fleet.max_acceleration} m/s^2; min separation {out.min_separation:.2f} m "
        f"(required {sep.get('required', sc.planning.separation):g} m, "
        f"{sep.get('shifts', 0)} re-timings, {sep.get('lifts', 0)} lifts); "
        f"mission {out.mission_time:.1f} s"
    )
    print(
        f"{'uav':>4} {'max v':>7} {'/v_cr':>6} {'max v in zone':>14} {'/v_ch':>6} {'max a':>7} "
        f"{'/a_max':>7} {'flight s':>9} {'vertices':>9} {'retimed':>8}"
    )
    repairs = {r["uav"]: r for r in out.metrics["trajectory_repairs"]}
    for u in out.uavs:
        if u.trajectory is None:
            print(f"{u.id:>4}  (does not fly)")
            continue
        tr = u.trajectory
        v_zone = 0.0
        for z in out.zones:
            if z.son == u.id:
                t = np.linspace(z.entry, z.exit, 4001)
                v_zone = max(v_zone, float(np.linalg.norm(tr.evaluate(t, 1), axis=1).max()))
        r = repairs.get(u.id, {})
        added = r.get("collision_vertices", 0) + r.get("cruise_vertices", 0)
        zone_txt = (
            f"{v_zone:>14.2f} {v_zone / fleet.challenging_speed:>6.2f}"
            if v_zone
            else (f"{'-':>14} {'-':>6}")
        )
        print(
            f"{u.id:>4} {u.max_speed:>7.2f} {u.max_speed / fleet.cruise_speed:>6.2f} "
            f"{zone_txt} {u.max_acceleration:>7.2f} "
            f"{u.max_acceleration / fleet.max_acceleration:>7.2f} {u.flight_time:>9.1f} "
            f"{added:>9} {r.get('retimed_intervals', 0):>8}"
        )
    print()


def _row(label: str, sc) -> str:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    try:
        p = plan_mission(sc)
    except PlanningError as exc:
        return f"{label:<28} refused: {exc}"
    dt = time.perf_counter() - t0
    sep = p.metrics.get("separation", {})
    return (
        f"{label:<28} {p.mission_time:>9.1f} {p.min_separation:>8.2f} "
        f"{sc.planning.separation:>5g} {sep.get('shifts', 0):>7} {sep.get('lifts', 0):>6} "
        f"{1e3 * dt:>8.0f}"
    )


def sweep_table() -> None:
    """Every fleet size on the shipped scenarios, then seeded random cities."""
    head = (f"{'case':<28} {'mission s':>9} {'closest':>8} {'req':>5} {'shifts':>7} "
            f"{'lifts':>6} {'ms':>8}")
    print("Sweep: plan_mission on both shipped scenarios, m = 3..20")
    print(head)
    for name in ("paper-synthetic", "helsinki-centre"):
        base = load_scenario(name)
        for m in range(3, 21):
            print(_row(f"{name} m={m}", base.with_uavs(m)), flush=True)
    print()
    spec = importlib.util.spec_from_file_location(
        "cities", Path(__file__).resolve().parents[1] / "tests" / "planning" / "conftest.py"
    )
    assert spec is not None and spec.loader is not None
    cities = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cities)
    print("Sweep: 48 seeded random cities (tests/planning/test_flyable.py's cases)")
    print(head)
    for seed in range(48):
        n = (10, 16, 24, 30)[seed % 4]
        m = (3, 5, 7, 10)[(seed // 4) % 4]
        alt = (12.0, 40.0) if seed % 2 == 0 else 20.0
        sc = cities.random_city(seed, n_targets=n, uavs=m, n_zones=1 + seed % 3, altitude=alt)
        print(_row(f"city seed {seed} n={n} m={m}", sc), flush=True)
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--scenario", default="paper-synthetic")
    ap.add_argument("--uavs", type=int, nargs="+", default=[3, 5])
    ap.add_argument("--sweep", action="store_true", help="every fleet size and 48 cities")
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}\n")
    solve_table(args.repeat)
    for m in args.uavs:
        pipeline_table(args.scenario, m, args.repeat)
    if args.sweep:
        sweep_table()


if __name__ == "__main__":
    main()
