"""Trajectory stage benchmarks; prints tables (never part of the test pass/fail).

    python bench/trajectory.py [--repeat R] [--scenario NAME] [--uavs M ...]

1. Minimum-snap solve time for N = 20, 100, 1000, 10000 segments (3 axes, one
   factorisation), with the banded Cholesky and the scipy.sparse SuperLU paths.
   Random knots about 4 m/s apart, one rest knot in ten. Best of R runs.
2. The full pipeline on a shipped scenario (default paper-synthetic, M = 3 and 5):
   ``plan_routes`` then ``build_trajectories`` in-process, time per stage (best of R);
   a refusal (PlanningError) is printed with its reason.
3. Largest speed and acceleration of each UAV against its limits, and the repairs.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from gcsplan.errors import PlanningError
from gcsplan.planning.minsnap import solve_min_snap
from gcsplan.planning.obstacles import ObstacleField
from gcsplan.planning.pipeline import plan_routes
from gcsplan.planning.trajectory import build_trajectories
from gcsplan.scenario.load import load_scenario

SIZES = (20, 100, 1000, 10000)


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
    """Stage times of plan_routes + build_trajectories, and per-UAV maxima."""
    sc = load_scenario(name).with_uavs(uavs)
    best: dict[str, float] = {}
    total_best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        plan = plan_routes(sc)
        t1 = time.perf_counter()
        field = ObstacleField.from_scenario(sc)
        t2 = time.perf_counter()
        try:
            out = build_trajectories(sc, plan, field=field)
        except PlanningError as exc:  # a refusal is a result too: say it and go on
            print(
                f"Pipeline on {name}, m = {uavs}: plan_routes {1e3 * (t1 - t0):.1f} ms, "
                f"trajectories refused after {1e3 * (time.perf_counter() - t2):.1f} ms:\n  {exc}\n"
            )
            return
        t3 = time.perf_counter()
        for k, v in out.timings.items():
            best[k] = min(best.get(k, np.inf), v)
        best["obstacle field (trajectory)"] = min(
            best.get("obstacle field (trajectory)", np.inf), t2 - t1
        )
        best["plan_routes (all stages)"] = min(
            best.get("plan_routes (all stages)", np.inf), t1 - t0
        )
        total_best = min(total_best, t3 - t0)
    assert out is not None
    print(f"Pipeline on {name}, m = {uavs}, in-process (best of {repeat})")
    print(f"{'stage':<30} {'ms':>9}")
    for k, v in best.items():
        print(f"{k:<30} {v * 1e3:>9.1f}")
    print(f"{'total (routes + trajectories)':<30} {total_best * 1e3:>9.1f}")
    print()
    fleet = sc.fleet
    print(
        f"Limits: v_cruise {fleet.cruise_speed} m/s, v_chall {fleet.challenging_speed} m/s, "
        f"a_max {fleet.max_acceleration} m/s^2; min separation {out.min_separation:.2f} m"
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
    for w in out.metrics.get("warnings", []):
        print(f"warning: {w}")
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--scenario", default="paper-synthetic")
    ap.add_argument("--uavs", type=int, nargs="+", default=[3, 5])
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}\n")
    solve_table(args.repeat)
    for m in args.uavs:
        pipeline_table(args.scenario, m, args.repeat)


if __name__ == "__main__":
    main()
