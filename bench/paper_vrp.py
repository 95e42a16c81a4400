"""Section 7.1 of Causa & Fasano (2018) on our implementation: Figures 10 and 11.

Seeded random instances without zones or obstacles (``routing.vrp_instance``: n targets
uniform in a 1 km square, depot at the centre, the same edge table for every method).

Figure 10, assignment time against n, for:

- our insertion (the paper's method, constant high alpha as the paper uses for this
  comparison) and insertion + improvement;
- the set-partitioning MILP (exact min-sum: every subset's Held-Karp tour length as a
  column, scipy.optimize.milp / HiGHS; the analogue of the paper's MMKP);
- the classical three-index MILP (binary x_ij^h per UAV and arc, MTZ subtour
  elimination, HiGHS, with a time limit);
- OR-Tools routing (arc cost, greedy descent to a local optimum).

Figure 11, Δρ (eq. 11) against the exact min-max optimum, with the adaptive alpha,
improvement off (the paper) and on, and OR-Tools with a global span cost. The exact
min-max value comes from a dynamic programme over subsets of targets (every split into at
most m Held-Karp tours), checked against the min-max set-partitioning MILP of
``routing.partition_milp`` on the small instances.

Run through ``bench/paper.py``; this file only defines the experiments.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, replace
from functools import cache

import numpy as np
from routing import HIGH_ALPHA, our_routes, partition_milp, subset_tours, vrp_instance
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix

from gcsplan.planning.pipeline import stage_edges
from gcsplan.scenario.model import PlanningParams

__all__ = [
    "FIG10_HEADERS",
    "FIG11_HEADERS",
    "VrpCase",
    "VrpConfig",
    "classic_milp",
    "fig10_rows",
    "fig11_rows",
    "figure10",
    "figure11",
    "minmax_partition",
    "ortools_descent",
    "run_vrp",
    "vrp_notes",
]


@dataclass(frozen=True)
class VrpConfig:
    """Which instances to run: sizes, fleets, seeds and where each exact method stops."""

    ns: tuple[int, ...]
    ms: tuple[int, ...]
    seeds: int
    exact_max_n: int = 12  # set-partitioning MILP (min-sum) and the min-max DP
    classic_max_n: int = 10  # three-index MILP
    classic_limit: float = 20.0  # s, HiGHS time limit of the three-index MILP
    crosscheck_max_n: int = 7  # min-max MILP against the DP


@dataclass
class VrpCase:
    """One instance: times (s) of each method, lengths (m), and the Δρ of each heuristic."""

    n: int
    m: int
    seed: int
    t_insertion: float
    t_improve: float
    t_ortools: float
    t_partition: float | None = None
    t_classic: float | None = None
    classic_solved: bool | None = None
    same_split: bool | None = None
    opt_max: float | None = None
    rho_paper: float | None = None
    rho_improved: float | None = None
    rho_ortools: float | None = None
    crosscheck: float | None = None
    longest_paper: float = 0.0
    longest_improved: float = 0.0
    longest_ortools: float = 0.0


@cache
def _submask_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every (mask, sub) with sub a non-empty submask of mask holding mask's lowest bit."""
    masks, subs = [], []
    for mask in range(1, 1 << n):
        low = mask & -mask
        rest = mask ^ low
        s = rest
        while True:
            masks.append(mask)
            subs.append(s | low)
            if s == 0:
                break
            s = (s - 1) & rest
    return np.array(masks, dtype=np.int64), np.array(subs, dtype=np.int64)


def minmax_partition(cost: np.ndarray, n: int, m: int) -> float:
    """Exact smallest longest tour over every split of n targets into at most m tours.

    ``cost[mask]`` is the tour length through the targets of ``mask`` (``cost[0] = 0``).
    f_k(S) = min over T in S of max(cost[T], f_{k-1}(S - T)), with T holding S's lowest
    target so that each split is counted once.
    """
    masks, subs = _submask_pairs(n)
    f = cost.astype(float).copy()
    f[0] = 0.0
    for _ in range(m - 1):
        g = f.copy()
        np.minimum.at(g, masks, np.maximum(cost[subs], f[masks ^ subs]))
        f = g
    return float(f[(1 << n) - 1])


def classic_milp(d: np.ndarray, m: int, limit: float) -> tuple[float | None, float, bool]:
    """The classical three-index min-sum MILP: best total length, seconds, solved to optimality.

    Binary x[h, i, j] = 1 when UAV h flies arc i -> j (node 0 the depot); every target is
    entered once, flow is conserved per UAV, each UAV leaves the depot at most once, and
    Miller-Tucker-Zemlin orders u_i remove subtours.
    """
    n = d.shape[0] - 1
    nodes = n + 1
    arcs = [(i, j) for i in range(nodes) for j in range(nodes) if i != j]
    na = len(arcs)
    nx = m * na
    rows, cols, vals, lo, hi = [], [], [], [], []
    r = 0

    def add(entries: list[tuple[int, float]], lower: float, upper: float) -> None:
        nonlocal r
        for c, v in entries:
            rows.append(r)
            cols.append(c)
            vals.append(v)
        lo.append(lower)
        hi.append(upper)
        r += 1

    for t in range(1, nodes):
        add([(h * na + a, 1.0) for h in range(m) for a, (_, j) in enumerate(arcs) if j == t], 1, 1)
    for h in range(m):
        for v in range(nodes):
            out = [(h * na + a, 1.0) for a, (i, _) in enumerate(arcs) if i == v]
            inn = [(h * na + a, -1.0) for a, (_, j) in enumerate(arcs) if j == v]
            add(out + inn, 0, 0)
        add([(h * na + a, 1.0) for a, (i, _) in enumerate(arcs) if i == 0], 0, 1)
    for a, (i, j) in enumerate(arcs):
        if i and j:
            add([(nx + i - 1, 1.0), (nx + j - 1, -1.0)]
                + [(h * na + a, float(n)) for h in range(m)], -np.inf, n - 1)  # fmt: skip
    a_mat = coo_matrix((vals, (rows, cols)), shape=(r, nx + n)).tocsr()
    cost = np.r_[np.tile([d[i, j] for i, j in arcs], m), np.zeros(n)]
    bounds = Bounds(np.r_[np.zeros(nx), np.ones(n)], np.r_[np.ones(nx), np.full(n, float(n))])
    t0 = time.perf_counter()
    res = milp(cost, constraints=LinearConstraint(a_mat, lo, hi),
               integrality=np.r_[np.ones(nx), np.zeros(n)], bounds=bounds,
               options={"time_limit": limit})  # fmt: skip
    dt = time.perf_counter() - t0
    solved = res.status == 0
    return (float(res.fun) if res.x is not None else None), dt, solved


def ortools_descent(d: np.ndarray, m: int, span: bool) -> tuple[float, float]:
    """OR-Tools routing to a local optimum (greedy descent): longest route (m) and seconds.

    ``span`` adds a global span cost on the distance (min-max flavour); without it the
    objective is the total length (min-sum).
    """
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    scale = 100.0
    di = np.rint(d * scale).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(d.shape[0], m, 0)
    model = pywrapcp.RoutingModel(manager)

    def cb(i: int, j: int) -> int:
        return int(di[manager.IndexToNode(i), manager.IndexToNode(j)])

    idx = model.RegisterTransitCallback(cb)
    model.SetArcCostEvaluatorOfAllVehicles(idx)
    if span:
        model.AddDimension(idx, 0, int(di.sum()) + 1, True, "Distance")
        model.GetDimensionOrDie("Distance").SetGlobalSpanCostCoefficient(100)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GREEDY_DESCENT
    t0 = time.perf_counter()
    sol = model.SolveWithParameters(params)
    dt = time.perf_counter() - t0
    longest = 0.0
    for v in range(m):
        i, length = model.Start(v), 0.0
        while not model.IsEnd(i):
            j = sol.Value(model.NextVar(i))
            length += d[manager.IndexToNode(i), manager.IndexToNode(j)]
            i = j
        longest = max(longest, length)
    return longest, dt


def run_case(n: int, m: int, seed: int, cfg: VrpConfig) -> VrpCase:
    """Every method on one instance."""
    high = vrp_instance(n, m, seed, PlanningParams(alpha_min=HIGH_ALPHA, alpha_max=HIGH_ALPHA))
    adaptive = vrp_instance(n, m, seed)
    _, table, _, _ = stage_edges(adaptive)
    d = table.lengths
    routes_hi, _, t_ins, _ = our_routes(high, improve=False)
    _, lens_p, _, _ = our_routes(adaptive, improve=False)
    _, lens_i, _, t_imp = our_routes(adaptive, improve=True)
    _, t_ort = ortools_descent(d, m, span=False)
    ort_longest, _ = ortools_descent(d, m, span=True)
    case = VrpCase(n, m, seed, t_ins, t_imp, t_ort, longest_paper=float(lens_p.max()),
                   longest_improved=float(lens_i.max()), longest_ortools=ort_longest)  # fmt: skip
    if n <= cfg.exact_max_n:
        t0 = time.perf_counter()
        cost = subset_tours(d)
        _, sets = partition_milp(cost, n, m, minmax=False)
        case.t_partition = time.perf_counter() - t0
        ours = sorted(sum(1 << (p - 1) for p in r) for r in routes_hi if r)
        case.same_split = ours == sorted(sets)
        case.opt_max = minmax_partition(cost, n, m)
        case.rho_paper = case.longest_paper / case.opt_max - 1.0
        case.rho_improved = case.longest_improved / case.opt_max - 1.0
        case.rho_ortools = ort_longest / case.opt_max - 1.0
        if n <= cfg.crosscheck_max_n:
            case.crosscheck = abs(partition_milp(cost, n, m, minmax=True)[0] - case.opt_max)
    if n <= cfg.classic_max_n:
        _, case.t_classic, case.classic_solved = classic_milp(d, m, cfg.classic_limit)
    return case


def run_vrp(cfg: VrpConfig, log: bool = True) -> list[VrpCase]:
    """Every (n, m, seed) of ``cfg``; the three-index MILP stops growing n for a fleet size
    once it fails to solve half of the instances of one n within its time limit."""
    cases: list[VrpCase] = []
    for m in cfg.ms:
        classic_max = cfg.classic_max_n
        for n in cfg.ns:
            run = replace(cfg, classic_max_n=classic_max)
            batch = [run_case(n, m, seed, run) for seed in range(cfg.seeds)]
            cases += batch
            solved = [c.classic_solved for c in batch if c.classic_solved is not None]
            if solved and sum(solved) < len(solved) / 2:
                classic_max = n
            if log:
                print(f"  vrp n = {n:2d}, m = {m}: insertion "
                      f"{1e3 * statistics.mean(c.t_insertion for c in batch):.1f} ms", flush=True)
    return cases


# ---------------------------------------------------------------------- summaries
def _mean(values: list[float]) -> float:
    return statistics.mean(values) if values else float("nan")


def _group(cases: list[VrpCase]) -> dict[tuple[int, int], list[VrpCase]]:
    out: dict[tuple[int, int], list[VrpCase]] = {}
    for c in cases:
        out.setdefault((c.m, c.n), []).append(c)
    return out


def _ms(values: list[float | None]) -> str:
    vals = [v for v in values if v is not None]
    return f"{1e3 * _mean(vals):.1f}" if vals else "-"


def fig10_rows(cases: list[VrpCase]) -> list[list[str]]:
    """Per (m, n): mean assignment time (ms) of every method, and the min-sum agreement."""
    rows = []
    for (m, n), grp in sorted(_group(cases).items()):
        classic = [c for c in grp if c.t_classic is not None]
        solved = sum(bool(c.classic_solved) for c in classic)
        same = [c.same_split for c in grp if c.same_split is not None]
        rows.append([
            str(m), str(n), _ms([c.t_insertion for c in grp]), _ms([c.t_improve for c in grp]),
            _ms([c.t_partition for c in grp]),
            (_ms([c.t_classic for c in classic]) + f" ({solved}/{len(classic)})") if classic
            else "-",
            _ms([c.t_ortools for c in grp]),
            f"{sum(same)}/{len(same)}" if same else "-",
        ])
    return rows


FIG10_HEADERS = ["m", "n", "insertion ms", "insertion + improve ms", "set-partitioning MILP ms",
                 "three-index MILP ms (solved)", "OR-Tools ms", "same split as min-sum MILP"]


def fig11_rows(cases: list[VrpCase]) -> list[list[str]]:
    """Per (m, n) with an exact optimum: mean and largest Δρ (%) of each heuristic."""
    rows = []
    for (m, n), grp in sorted(_group(cases).items()):
        if grp[0].opt_max is None:
            continue
        cells = [str(m), str(n)]
        for key in ("rho_paper", "rho_improved", "rho_ortools"):
            vals = [getattr(c, key) for c in grp]
            cells.append(f"{100 * _mean(vals):.2f} / {100 * max(vals):.2f}")
        checks = [c.crosscheck for c in grp if c.crosscheck is not None]
        cells.append(f"{max(checks):.1e}" if checks else "-")
        rows.append(cells)
    return rows


FIG11_HEADERS = ["m", "n", "Δρ % insertion (paper): mean / max", "Δρ % improved: mean / max",
                 "Δρ % OR-Tools span: mean / max", "DP vs min-max MILP, m"]

_METHOD_COLOURS = {"insertion": "#0072B2", "improve": "#009E73", "partition": "#D55E00",
                   "classic": "#CC79A7", "ortools": "#E69F00"}


def figure10(cases: list[VrpCase], path: str, seeds: int) -> None:
    """Figure 10: mean assignment time against n, one panel per fleet size, log time axis."""
    from matplotlib.ticker import NullFormatter

    from gcsplan.report.style import new_figure, save_figure

    ms = sorted({c.m for c in cases})
    fig = new_figure(4.2 * len(ms) + 0.6, 4.6)
    fig.set_layout_engine("constrained")
    axes = fig.subplots(1, len(ms), sharey=True, squeeze=False)[0]
    groups = _group(cases)
    series = [("insertion", "insertion (paper, high α)", "t_insertion"),
              ("improve", "insertion + improvement", "t_improve"),
              ("partition", "set-partitioning MILP (exact)", "t_partition"),
              ("classic", "three-index MILP (exact)", "t_classic"),
              ("ortools", "OR-Tools, greedy descent", "t_ortools")]
    for ax, m in zip(axes, ms, strict=True):
        for key, label, attr in series:
            xs, ys, open_x, open_y = [], [], [], []
            for (mm, n), grp in sorted(groups.items()):
                vals = [getattr(c, attr) for c in grp if getattr(c, attr) is not None]
                if mm != m or not vals:
                    continue
                xs.append(n)
                ys.append(1e3 * _mean(vals))
                if key == "classic" and not all(c.classic_solved for c in grp):
                    open_x.append(n)
                    open_y.append(ys[-1])
            ax.plot(xs, ys, marker="o", ms=4, lw=1.5, color=_METHOD_COLOURS[key], label=label)
            if open_x:
                ax.plot(open_x, open_y, ls="", marker="o", ms=9, mfc="none",
                        mec=_METHOD_COLOURS[key], label="MILP hit its time limit")
        ax.set_xscale("log")
        ax.set_yscale("log")
        have = {n for (mm, n) in groups if mm == m}
        ticks = sorted(have & {3, 5, 7, 10, 15, 20, 30, 50, 70, 90}) or sorted(have)
        ax.set_xticks(ticks, [str(n) for n in ticks])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(f"m = {m} UAVs", fontsize=10)
        ax.set_xlabel("targets n")
        ax.grid(True, which="both", color="0.92", lw=0.6)
    axes[0].set_ylabel(f"assignment time, ms (mean of {seeds} instances)")
    handles, labels = axes[0].get_legend_handles_labels()
    seen = dict(zip(labels, handles, strict=True))
    fig.legend(seen.values(), seen.keys(), loc="outside lower center", ncols=3, fontsize=8.5,
               frameon=False)
    fig.suptitle("Figure 10 on our implementation: assignment time against the number of "
                 "targets", fontsize=11)
    save_figure(fig, path)


def figure11(cases: list[VrpCase], path: str, seeds: int, bound: float) -> None:
    """Figure 11: mean Δρ (%) against n with the paper's bound, one panel per fleet size."""
    from gcsplan.report.style import new_figure, save_figure

    ms = sorted({c.m for c in cases if c.opt_max is not None})
    fig = new_figure(4.2 * len(ms) + 0.6, 4.4)
    fig.set_layout_engine("constrained")
    axes = fig.subplots(1, len(ms), sharey=True, squeeze=False)[0]
    groups = _group(cases)
    series = [("insertion", "insertion (paper, adaptive α)", "rho_paper"),
              ("improve", "insertion + improvement", "rho_improved"),
              ("ortools", "OR-Tools, span cost, greedy descent", "rho_ortools")]
    top = 100 * bound
    for ax, m in zip(axes, ms, strict=True):
        for key, label, attr in series:
            pts = [(n, [getattr(c, attr) for c in grp]) for (mm, n), grp in
                   sorted(groups.items()) if mm == m and grp[0].opt_max is not None]
            xs = [n for n, _ in pts]
            ax.plot(xs, [100 * _mean(v) for _, v in pts], marker="o", ms=4, lw=1.5,
                    color=_METHOD_COLOURS[key], label=f"{label}: mean")
            ax.plot(xs, [100 * max(v) for _, v in pts], ls="", marker="v", ms=5, mfc="none",
                    color=_METHOD_COLOURS[key], label=f"{label}: worst instance")
            top = max([top, *(100 * max(v) for _, v in pts)])
        ax.axhline(100 * bound, color="0.3", ls="--", lw=1.0, label="paper: at most 8 %")
        ax.set_title(f"m = {m} UAVs", fontsize=10)
        ax.set_xlabel("targets n")
        ax.grid(True, color="0.92", lw=0.6)
    axes[0].set_ylim(-0.04 * top, 1.08 * top)
    axes[0].set_ylabel(f"Δρ, % over the exact min-max (mean of {seeds})")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=8.5, frameon=False)
    fig.suptitle("Figure 11 on our implementation: longest route against the exact min-max "
                 "optimum", fontsize=11)
    save_figure(fig, path)


def vrp_notes(cases: list[VrpCase], bound: float, milp_max: int) -> list[str]:
    """What matches the paper's Figures 10 and 11 and what does not, from the numbers."""
    groups = _group(cases)
    ns = sorted({c.n for c in cases})
    ms = sorted({c.m for c in cases})

    def mean_t(attr: str, m: int, n: int) -> float:
        vals = [getattr(c, attr) for c in groups.get((m, n), []) if getattr(c, attr) is not None]
        return _mean(vals)

    notes = []
    ins = {m: (1e3 * mean_t("t_insertion", m, ns[0]), 1e3 * mean_t("t_insertion", m, ns[-1]))
           for m in ms}  # fmt: skip
    spread = max(max(mean_t("t_insertion", m, n) for m in ms) /
                 min(mean_t("t_insertion", m, n) for m in ms) for n in ns)  # fmt: skip
    notes.append(
        f"- Insertion: {min(v[0] for v in ins.values()):.1f}-{max(v[0] for v in ins.values()):.1f}"
        f" ms at n = {ns[0]}, {min(v[1] for v in ins.values()):.0f}-"
        f"{max(v[1] for v in ins.values()):.0f} ms at n = {ns[-1]}; the fleet sizes differ by at "
        f"most {spread:.1f}x at one n (paper: almost independent of m, growing with n)."
    )
    for attr, name in (("t_partition", "set-partitioning MILP"), ("t_classic", "three-index MILP")):
        over = [(m, n) for (m, n) in sorted(groups) if mean_t(attr, m, n) > 1.0]
        first = {m: min((n for mm, n in over if mm == m), default=None) for m in ms}
        solved = [n for (m, n), grp in groups.items()
                  if any(getattr(c, attr) is not None for c in grp)]  # fmt: skip
        passes = ", ".join(f"{first[m]} (m = {m})" for m in ms if first[m])
        notes.append(
            f"- {name}: run up to n = {max(solved) if solved else '-'}; its mean time "
            + (f"passes 1 s at n = {passes}" if passes else "stays under 1 s")
            + f" (paper: no MILP solution beyond {milp_max} targets, MMKP time independent of m)."
        )
    fails = [c for c in cases if c.classic_solved is False]
    if fails:
        notes.append(f"- The three-index MILP hit its time limit on {len(fails)} instance(s).")
    same = [c.same_split for c in cases if c.same_split is not None]
    notes.append(
        f"- With a constant high α our insertion split the targets as the exact min-sum MILP did "
        f"in {sum(same)} of {len(same)} instances (paper: the same assignment)."
    )
    for key, name in (("rho_paper", "paper mode"), ("rho_improved", "improved"),
                      ("rho_ortools", "OR-Tools")):
        means = {(m, n): _mean([getattr(c, key) for c in grp])
                 for (m, n), grp in groups.items() if grp[0].opt_max is not None}
        worst_mean = max(means, key=lambda k: means[k])
        worst = max((c for c in cases if c.opt_max is not None), key=lambda c: getattr(c, key))
        above = sum(v > bound for v in means.values())
        notes.append(
            f"- Δρ, {name}: mean per point at most {100 * means[worst_mean]:.1f} % (n = "
            f"{worst_mean[1]}, m = {worst_mean[0]}), {above} of {len(means)} points above the "
            f"paper's {100 * bound:.0f} %; worst single instance {100 * getattr(worst, key):.1f} %"
            f" (n = {worst.n}, m = {worst.m})."
        )
    checks = [c.crosscheck for c in cases if c.crosscheck is not None]
    if checks:
        notes.append(
            f"- The subset DP and the min-max MILP agree to {max(checks):.2g} m on "
            f"{len(checks)} instances (HiGHS stops at a relative gap of 1e-4)."
        )
    return notes
