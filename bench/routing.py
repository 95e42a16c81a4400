"""Routing benchmarks of the planning core (paper Section 7.1), printed as tables.

1. n = 5..9 targets, m = 2, 3 UAVs, seeded random instances without zones (depot at
   the centre): with a constant high alpha, total length against the exact min-sum
   optimum; with the adaptive alpha, Δρ (eq. 11) against the exact min-max optimum.
   Both optima come from a set-partitioning MILP (scipy.optimize.milp, HiGHS) whose
   columns are every subset of targets with its exact tour length (Held-Karp).
2. n = 30, 50, 90, m = 3, 5, 10: longest route and compute time against OR-Tools
   routing with a global span cost at 1 s and 10 s, and the lower bound
   2 * max(depot distance).
3. Compute time per stage on ``paper-synthetic`` (m = 3) and on a random city with
   n = 90, m = 20.

Nothing is asserted; run ``python bench/routing.py [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.optimize import LinearConstraint, milp
from shapely.geometry import Point, box

from gcsplan.geodesy import LocalFrame
from gcsplan.planning.improve import improve_routes
from gcsplan.planning.pipeline import run_stages, stage_assignment, stage_edges
from gcsplan.scenario.model import (
    ChallengingZone,
    Depot,
    FleetParams,
    PlanningParams,
    Prism,
    Scenario,
    Target,
)

ALTITUDE = 20.0
HIGH_ALPHA = 50.0


# ---------------------------------------------------------------------- instances
def vrp_instance(n: int, m: int, seed: int, planning: PlanningParams | None = None) -> Scenario:
    """n targets uniform in a 1 km square, depot at the centre, no obstacles or zones."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-500.0, 500.0, size=(n, 2))
    targets = tuple(
        Target(f"t{i + 1}", (float(x), float(y), ALTITUDE)) for i, (x, y) in enumerate(xy)
    )
    return Scenario(
        name=f"vrp-n{n}-m{m}-s{seed}",
        directory=Path("."),
        frame=LocalFrame(40.85, 14.28, 0.0),
        ground_alt_amsl=0.0,
        depot=Depot((0.0, 0.0, ALTITUDE)),
        targets=targets,
        buildings=(),
        obstacles=(),
        zones=(),
        fleet=FleetParams(uavs=m, cruise_speed=8.0, challenging_speed=2.0),
        planning=planning or PlanningParams(),
    )


def random_city(n: int, m: int, seed: int) -> Scenario:
    """A 600 m square city: box buildings of random heights, a few zones with targets."""
    rng = np.random.default_rng(seed)
    placed = [box(-20, -20, 20, 20)]
    buildings = []

    def place(lo: float, hi: float):  # type: ignore[no-untyped-def]
        for _ in range(300):
            w, h = rng.uniform(lo, hi, 2)
            x, y = rng.uniform(-280, 280, 2)
            cand = box(x - w / 2, y - h / 2, x + w / 2, y + h / 2)
            if all(cand.distance(p) > 10.0 for p in placed):
                placed.append(cand)
                return cand
        return None

    for k in range(30):
        b = place(15.0, 50.0)
        if b is not None:
            buildings.append(Prism(f"b{k}", "building", b, 0.0, float(rng.uniform(15, 70))))
    zone_polys = []
    for k in range(4):
        z = place(25.0, 45.0)
        if z is not None:
            zone_polys.append((f"z{k}", z, float(rng.uniform(25, 40)), int(rng.integers(1, 3))))
    targets, members = [], {zid: [] for zid, *_ in zone_polys}
    for zid, poly, _c, _r in zone_polys:
        minx, miny, maxx, maxy = poly.buffer(-4.0).bounds
        for _ in range(2):
            tid = f"t{len(targets) + 1}"
            p = (float(rng.uniform(minx, maxx)), float(rng.uniform(miny, maxy)), 15.0)
            targets.append(Target(tid, p, 1.0, zid))
            members[zid].append(tid)
    blocked = [b.footprint.buffer(4.0) for b in buildings] + [z[1].buffer(4.0) for z in zone_polys]
    while len(targets) < n:
        x, y = rng.uniform(-300, 300, 2)
        if any(p.contains(Point(x, y)) for p in blocked):
            continue
        targets.append(Target(f"t{len(targets) + 1}", (float(x), float(y), ALTITUDE)))
    return Scenario(
        name=f"city-n{n}-m{m}-s{seed}",
        directory=Path("."),
        frame=LocalFrame(40.85, 14.28, 0.0),
        ground_alt_amsl=0.0,
        depot=Depot((0.0, 0.0, ALTITUDE)),
        targets=tuple(targets),
        buildings=(),
        obstacles=tuple(buildings),
        zones=tuple(
            ChallengingZone(zid, poly, c, r, 0.0, tuple(members[zid]))
            for zid, poly, c, r in zone_polys
        ),
        fleet=FleetParams(uavs=m, cruise_speed=8.0, challenging_speed=2.0),
    )


# ---------------------------------------------------------------------- our routes
def our_routes(sc: Scenario, improve: bool) -> tuple[list[list[int]], np.ndarray, float, float]:
    """Routes (target indices 1..n), their lengths, and seconds for assignment (+ improve)."""
    _field, table, info, zones = stage_edges(sc)
    t0 = time.perf_counter()
    routes = stage_assignment(sc, table, info, zones)
    t1 = time.perf_counter()
    if improve:
        improve_routes(routes)
    t2 = time.perf_counter()
    return [list(r[1:-1]) for r in routes.routes], routes.lengths.copy(), t1 - t0, t2 - t0


# ---------------------------------------------------------------------- exact optima
def subset_tours(d: np.ndarray) -> np.ndarray:
    """Exact closed-tour length from node 0 through every subset of nodes 1..n (Held-Karp).

    Returns ``cost[mask]`` for masks over the n targets (bit i = target i + 1).
    """
    n = d.shape[0] - 1
    full = 1 << n
    inner = d[1:, 1:]
    dp = np.full((full, n), np.inf)
    for j in range(n):
        dp[1 << j, j] = d[0, j + 1]
    for mask in range(1, full):
        step = (dp[mask][:, None] + inner).min(axis=0)  # best arrival at each j
        for j in range(n):
            if not mask & (1 << j):
                nxt = mask | (1 << j)
                dp[nxt, j] = min(dp[nxt, j], step[j])
    cost = np.zeros(full)
    cost[1:] = (dp[1:] + d[1:, 0][None, :]).min(axis=1)
    return cost


def partition_milp(cost: np.ndarray, n: int, m: int, minmax: bool) -> tuple[float, list[int]]:
    """Exact min-sum or min-max split of n targets into at most m tours (set partitioning)."""
    masks = np.arange(1, 1 << n)
    c = cost[masks]
    cover = np.array([[(mk >> i) & 1 for mk in masks] for i in range(n)], dtype=float)
    k = masks.size
    if not minmax:
        cons = [LinearConstraint(cover, 1, 1), LinearConstraint(np.ones((1, k)), 0, m)]
        res = milp(c, constraints=cons, integrality=np.ones(k), bounds=(0, 1))
        chosen = [int(masks[i]) for i in np.flatnonzero(res.x > 0.5)]
        return float(res.fun), chosen
    # variables: y (k), z; min z; z >= c_S y_S. Valid cuts keep the LP bound tight:
    # m z >= the total length, and z >= the cost of the tour through each target.
    obj = np.r_[np.zeros(k), 1.0]
    a_cover = np.c_[cover, np.zeros(n)]
    a_count = np.r_[np.ones(k), 0.0][None, :]
    a_max = np.c_[np.diag(c), -np.ones(k)]
    a_avg = np.r_[c, -float(m)][None, :]
    # the tour through target i is the one column covering i: its cost is at most z
    a_tour = np.c_[cover * c[None, :], -np.ones(n)]
    single = max(cost[1 << i] for i in range(n))
    cons = [
        LinearConstraint(a_cover, 1, 1),
        LinearConstraint(a_count, 0, m),
        LinearConstraint(a_max, -np.inf, 0),
        LinearConstraint(a_avg, -np.inf, 0),
        LinearConstraint(a_tour, -np.inf, 0),
    ]
    res = milp(obj, constraints=cons, integrality=np.r_[np.ones(k), 0.0],
               bounds=(np.zeros(k + 1), np.r_[np.ones(k), np.inf]))
    if res.x is None:  # pragma: no cover - HiGHS always solves these small models
        raise RuntimeError(f"min-max MILP failed: {res.message}")
    assert res.x[-1] >= single - 1e-6
    chosen = [int(masks[i]) for i in np.flatnonzero(res.x[:k] > 0.5)]
    return float(res.x[-1]), chosen


# ---------------------------------------------------------------------- OR-Tools
def ortools_longest(args: tuple[np.ndarray, int, float]) -> tuple[float, float]:
    """Longest route (m) found by OR-Tools with a global span cost, and the seconds spent."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    d, m, limit = args
    scale = 100.0
    di = np.rint(d * scale).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(d.shape[0], m, 0)
    routing = pywrapcp.RoutingModel(manager)

    idx = routing.RegisterTransitMatrix(di.tolist())  # evaluated in C++, no Python callback
    routing.SetArcCostEvaluatorOfAllVehicles(idx)
    routing.AddDimension(idx, 0, int(di.sum()) + 1, True, "Distance")
    routing.GetDimensionOrDie("Distance").SetGlobalSpanCostCoefficient(100)
    params = pywrapcp.DefaultRoutingSearchParameters()
    first = routing_enums_pb2.FirstSolutionStrategy
    params.first_solution_strategy = first.PARALLEL_CHEAPEST_INSERTION
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    params.time_limit.FromMilliseconds(int(limit * 1000))
    t0 = time.perf_counter()
    sol = routing.SolveWithParameters(params)
    dt = time.perf_counter() - t0
    longest = 0.0
    for v in range(m):
        i = routing.Start(v)
        length = 0.0
        while not routing.IsEnd(i):
            j = sol.Value(routing.NextVar(i))
            length += d[manager.IndexToNode(i), manager.IndexToNode(j)]
            i = j
        longest = max(longest, length)
    return longest, dt


# ---------------------------------------------------------------------- printing
def table(headers: list[str], rows: list[list[str]]) -> str:
    w = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(headers)]
    out = ["  ".join(h.rjust(w[k]) for k, h in enumerate(headers)),
           "  ".join("-" * x for x in w)]
    out += ["  ".join(c.rjust(w[k]) for k, c in enumerate(r)) for r in rows]
    return "\n".join(out)


def bench_exact(instances: int) -> None:
    print("\n1. Against exact optima (set-partitioning MILP, HiGHS), "
          f"{instances} random instances per row")
    rows = []
    for n in range(5, 10):
        for m in (2, 3):
            same, gap_sum, drho = 0, [], {False: [], True: []}
            t_ours, t_milp = [], []
            for seed in range(instances):
                hi = vrp_instance(n, m, seed, PlanningParams(alpha_min=HIGH_ALPHA,
                                                              alpha_max=HIGH_ALPHA))
                _field, table_, _info, _zones = stage_edges(hi)
                d = table_.lengths
                t0 = time.perf_counter()
                cost = subset_tours(d)
                opt_sum, sets_sum = partition_milp(cost, n, m, minmax=False)
                opt_max, _ = partition_milp(cost, n, m, minmax=True)
                t_milp.append(time.perf_counter() - t0)
                routes, lengths, _, _ = our_routes(hi, improve=False)
                gap_sum.append(lengths.sum() / opt_sum - 1.0)
                ours = sorted(sum(1 << (p - 1) for p in r) for r in routes if r)
                same += int(ours == sorted(sets_sum))
                adaptive = vrp_instance(n, m, seed)
                for imp in (False, True):
                    _, lens, _t_a, t_ai = our_routes(adaptive, improve=imp)
                    drho[imp].append(lens.max() / opt_max - 1.0)
                    if imp:
                        t_ours.append(t_ai)
            rows.append([
                str(n), str(m), f"{same}/{instances}", f"{100 * statistics.mean(gap_sum):.2f}",
                f"{100 * statistics.mean(drho[False]):.2f}", f"{100 * max(drho[False]):.2f}",
                f"{100 * statistics.mean(drho[True]):.2f}", f"{100 * max(drho[True]):.2f}",
                f"{1e3 * statistics.mean(t_ours):.1f}", f"{1e3 * statistics.mean(t_milp):.0f}",
            ])
    print(table(["n", "m", "same split (min-sum)", "total gap %", "Δρ % paper", "max",
                 "Δρ % improved", "max", "ours ms", "exact ms"], rows))


def bench_ortools(instances: int, limits: list[float], workers: int) -> None:
    print(f"\n2. Against OR-Tools (global span cost, GLS), {instances} instance(s) per row; "
          "lengths in m")
    rows = []
    jobs, meta = [], []
    for n in (30, 50, 90):
        for m in (3, 5, 10):
            for seed in range(instances):
                sc = vrp_instance(n, m, 100 + seed)
                _, table_, _, _ = stage_edges(sc)
                for lim in limits:
                    jobs.append((table_.lengths, m, lim))
                    meta.append((n, m, seed, lim))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = list(pool.map(ortools_longest, jobs))
    ort = {key: res for key, res in zip(meta, results, strict=True)}
    for n in (30, 50, 90):
        for m in (3, 5, 10):
            ours, ours_p, t_o, lb = [], [], [], []
            per_lim: dict[float, list[float]] = {lim: [] for lim in limits}
            for seed in range(instances):
                sc = vrp_instance(n, m, 100 + seed)
                _, lens_p, _, _ = our_routes(sc, improve=False)
                _, lens, _, t_imp = our_routes(sc, improve=True)
                _, table_, _, _ = stage_edges(sc)
                ours.append(lens.max())
                ours_p.append(lens_p.max())
                t_o.append(t_imp)
                lb.append(2 * table_.lengths[0, 1:].max())
                for lim in limits:
                    per_lim[lim].append(ort[(n, m, seed, lim)][0])
            row = [str(n), str(m), f"{statistics.mean(lb):.0f}", f"{statistics.mean(ours_p):.0f}",
                   f"{statistics.mean(ours):.0f}", f"{1e3 * statistics.mean(t_o):.0f}"]
            row += [f"{statistics.mean(per_lim[lim]):.0f}" for lim in limits]
            ref = statistics.mean(per_lim[limits[-1]])
            row.append(f"{100 * (statistics.mean(ours) / ref - 1):+.1f}")
            rows.append(row)
    heads = ["n", "m", "lower bound", "ours paper", "ours improved", "ours ms"]
    heads += [f"OR-Tools {lim:g} s" for lim in limits]
    heads.append(f"ours vs {limits[-1]:g} s %")
    print(table(heads, rows))


def bench_stages(repeats: int) -> None:
    from gcsplan.scenario.load import load_scenario

    print(f"\n3. Compute time per stage, ms (median of {repeats} in-process runs)")
    cases = [("paper-synthetic, m = 3", load_scenario("paper-synthetic")),
             ("random city, n = 90, m = 20", random_city(90, 20, 7))]
    stages = ("edges", "assignment", "improve", "fathers", "slots", "timing")
    rows = []
    for label, sc in cases:
        for imp in (False, True):
            runs: list[dict[str, float]] = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                st = run_stages(sc, improve=imp)
                runs.append({**st.timings, "all": time.perf_counter() - t0})
            med = {k: statistics.median(r.get(k, 0.0) for r in runs) for k in (*stages, "all")}
            core = statistics.median(
                r["edges"] + r["assignment"] + r["timing"] for r in runs
            )
            rows.append([label, "on" if imp else "off"]
                        + [f"{1e3 * med[k]:.1f}" for k in stages]
                        + [f"{1e3 * core:.1f}", f"{1e3 * med['all']:.1f}",
                           f"{max(st.routes.lengths):.0f}"])
    print(table(["scenario", "improve", *stages, "edges+assign+timing", "all", "longest m"],
                rows))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer instances, 1 s OR-Tools only")
    ap.add_argument("--workers", type=int, default=2, help="processes for OR-Tools runs")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    bench_stages(3 if args.quick else 7)
    bench_exact(3 if args.quick else 10)
    bench_ortools(1 if args.quick else 3, [1.0] if args.quick else [1.0, 10.0], args.workers)
    print(f"\n(bench ran {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
