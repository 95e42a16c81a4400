"""The experiments of Causa & Fasano (Sensors 2018, Section 7) on our implementation.

Writes ``bench/results/paper.md`` (``bench/results/quick/`` with ``--quick``) with the
paper's numbers beside ours, and PNG figures next to it:

- Table 1 and Figures 14-16: the report of ``paper-synthetic`` with m = 3 (paper mode);
- Table 2: ``paper-synthetic``, m = 3..20, compute time per stage and mission time;
- Table 3: target distribution per m and the saturation point;
- Table 4: random targets in the same district, n = 30..90, m = 3, 9, 15, 20;
- Figures 10 and 11: assignment time and Δρ (eq. 11) on random instances against
  exact MILPs and OR-Tools (``paper_vrp.py``);

each with the improvement phase off (the paper's insertion) and on. Times are seconds
in-process on this machine; the paper's were MATLAB on a 2.2 GHz PC, so only the shapes
compare. Nothing is asserted. Run ``python bench/paper.py [--quick]``.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import paper_data as paper
from paper_vrp import (
    FIG10_HEADERS,
    FIG11_HEADERS,
    VrpConfig,
    fig10_rows,
    fig11_rows,
    figure10,
    figure11,
    run_vrp,
    vrp_notes,
)
from shapely.geometry import Point

from gcsplan.errors import PlanningError
from gcsplan.planning.model import FleetPlan
from gcsplan.planning.obstacles import ObstacleField
from gcsplan.planning.pipeline import build_plan, run_stages
from gcsplan.planning.trajectory import build_trajectories
from gcsplan.report import write_report
from gcsplan.report.tables import markdown_table as md_table
from gcsplan.scenario.load import load_scenario
from gcsplan.scenario.model import Scenario, Target

RESULTS = Path(__file__).resolve().parent / "results"


# ---------------------------------------------------------------------- one planning run
@dataclass
class Run:
    """One full planning run: stage times (s), mission time (s), the plan, any refusal."""

    timings: dict[str, float]
    schedule_time: float
    plan: FleetPlan
    trajectory_error: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def mission_time(self) -> float:
        """Trajectory mission time, or the schedule's when the trajectory stage refused."""
        return self.plan.mission_time

    @property
    def total(self) -> float:
        return sum(self.timings.values())


def plan_once(scenario: Scenario, improve: bool) -> Run:
    """Every stage up to trajectories, timed; a refused trajectory stage keeps the schedule."""
    st = run_stages(scenario, improve=improve)
    plan = build_plan(st)
    run = Run(dict(st.timings), plan.mission_time, plan)
    t0 = time.perf_counter()
    try:
        run.plan = build_trajectories(scenario, plan)
    except PlanningError as exc:
        run.trajectory_error = str(exc)
    run.timings["trajectory"] = time.perf_counter() - t0
    return run


def best_of(scenario: Scenario, improve: bool, repeats: int) -> Run:
    """The run with the smallest total compute time of ``repeats`` (plans are deterministic)."""
    runs = [plan_once(scenario, improve) for _ in range(repeats)]
    return min(runs, key=lambda r: r.total)


def refusal_summary(runs: list[Run]) -> str:
    """Trajectory-stage refusals grouped by kind (numbers and ids blanked), commonest first."""
    kinds: dict[str, int] = {}
    for r in runs:
        if r.trajectory_error:
            text = re.sub(r"UAV \d+", "UAV k", r.trajectory_error.split(" at ")[0])
            text = re.sub(r"\d+(\.\d+)?", "#", text)
            kinds[text] = kinds.get(text, 0) + 1
    return "; ".join(f"{n} x '{k}'" for k, n in sorted(kinds.items(), key=lambda kv: -kv[1]))


def _mission(run: Run) -> str:
    return f"{run.mission_time:.2f}" if run.trajectory_error is None else (
        f"{run.schedule_time:.2f}*")


# ---------------------------------------------------------------------- Table 1 + report
def table1(run: Run) -> str:
    """The paper's Table 1 beside ours (zones in the order they are flown)."""
    ours = sorted((z for z in run.plan.zones if z.son is not None), key=lambda z: z.entry or 0)
    rows = []
    for k in range(max(len(ours), len(paper.TABLE1))):
        pz = list(paper.TABLE1.items())[k] if k < len(paper.TABLE1) else None
        oz = ours[k] if k < len(ours) else None
        rows.append([
            pz[0] if pz else "-", ",".join(map(str, pz[1][0])) if pz else "-",
            pz[1][1] if pz else "-", f"{pz[1][2]:.2f} / {pz[1][3]:.2f}" if pz else "-",
            oz.id if oz else "-", ",".join(map(str, oz.father_ids)) if oz else "-",
            oz.son if oz else "-", f"{oz.entry:.2f} / {oz.exit:.2f}" if oz else "-",
        ])
    return md_table(["paper: zone", "fathers", "son", "arrival / exit, s", "ours: zone",
                     "fathers", "son", "arrival / exit, s"], rows, "lllrlllr")


# ---------------------------------------------------------------------- Table 2
def table2(base: Scenario, ms: list[int], repeats: int) -> tuple[str, dict[bool, dict[int, Run]]]:
    """Compute time per stage and mission time for every m, improvement off and on."""
    runs: dict[bool, dict[int, Run]] = {False: {}, True: {}}
    for m in ms:
        for imp in (False, True):
            runs[imp][m] = best_of(base.with_uavs(m), imp, repeats)
        print(f"  table 2: m = {m}", flush=True)
    rows = []
    for m in ms:
        r, ri = runs[False][m], runs[True][m]
        p = paper.TABLE2.get(m)
        t = r.timings
        assign = t["assignment"] + t.get("fathers", 0.0)
        timing = t.get("slots", 0.0) + t["timing"]
        rows.append([
            m,
            f"{p[0]:.2f} / {t['edges']:.3f}" if p else f"- / {t['edges']:.3f}",
            f"{p[1]:.2f} / {assign:.3f}" if p else f"- / {assign:.3f}",
            f"{p[2]:.2f} / {timing:.3f}" if p else "-",
            f"{p[3]:.2f} / {t['trajectory']:.3f}" if p else "-",
            f"{p[4]:.2f} / {r.total:.3f}" if p else f"- / {r.total:.3f}",
            f"{ri.timings.get('improve', 0.0):.3f}", f"{ri.total:.3f}",
            f"{p[5]:.2f}" if p else "-", _mission(r), _mission(ri),
        ])
    text = md_table(["m", "edge cost, s: paper / ours", "assignment (+ fathers)",
                     "timing (+ slots)",
                     "trajectory", "total", "improve, s", "total with improve, s",
                     "mission time, s: paper", "ours (paper mode)", "ours (improved)"],
                    rows, "r" * 11)
    return text, runs


def _flat_from(values: dict[int, float], rel: float = 0.01) -> int:
    """Smallest m from which the value stays within ``rel`` of its final value."""
    ms = sorted(values)
    last = values[ms[-1]]
    for m in ms:
        if all(abs(values[k] - last) <= rel * last for k in ms if k >= m):
            return m
    return ms[-1]


def table2_notes(runs: dict[bool, dict[int, Run]]) -> list[str]:
    """What matches the paper's Table 2 and what does not, from the numbers."""
    notes = []
    for imp, label in ((False, "paper mode"), (True, "improved")):
        tot = [r.total for r in runs[imp].values()]
        mt = {m: r.mission_time if r.trajectory_error is None else r.schedule_time
              for m, r in runs[imp].items()}
        ms = sorted(mt)
        refused = [m for m, r in runs[imp].items() if r.trajectory_error]
        notes.append(
            f"- {label}: total compute time {min(tot):.2f}-{max(tot):.2f} s over m = {ms[0]}.."
            f"{ms[-1]} (paper: 0.94-1.21 s, flat in m); mission time {mt[ms[0]]:.0f} s at "
            f"m = {ms[0]} falling to {mt[ms[-1]]:.0f} s, within 1 % of its final value from "
            f"m = {_flat_from(mt)} (paper: 496 s falling to 266 s, flat from m = "
            f"{paper.MISSION_TIME_FLAT_FROM})."
            + (f" Trajectory stage refused at m = {', '.join(map(str, refused))} (* = schedule "
               f"time shown): {refusal_summary(list(runs[imp].values()))}." if refused else "")
        )
    return notes


# ---------------------------------------------------------------------- Table 3
def sequence(plan: FleetPlan, uav_id: int) -> str:
    """A UAV's waypoints in the paper's notation: 1 start, target numbers, F<zone>, 16 end."""
    items = ["1"]
    for w in plan.uav(uav_id).waypoints:
        if w.kind == "target" and w.id:
            items.append(str(int(w.id[1:])) if w.id[1:].isdigit() else w.id)
        elif w.kind == "father":
            items.append(f"F{w.zone or w.id}")
    return "-".join([*items, "16"])


def distribution(plan: FleetPlan) -> tuple[str, ...]:
    """The routes that do something (not just start-end), sorted: the target distribution."""
    return tuple(sorted(s for u in plan.uavs if (s := sequence(plan, u.id)) != "1-16"))


def saturation(dist: dict[int, tuple[str, ...]]) -> int | None:
    """Smallest m from which the distribution no longer changes (None if it still does)."""
    ms = sorted(dist)
    for m in ms[:-1]:
        if all(dist[k] == dist[m] for k in ms if k >= m):
            return m
    return None


def table3(runs: dict[bool, dict[int, Run]]) -> tuple[str, list[str]]:
    """Busy UAVs per m, the saturation point, and the full distribution at chosen m."""
    dist = {imp: {m: distribution(r.plan) for m, r in runs[imp].items()} for imp in runs}
    sat = {imp: saturation(dist[imp]) for imp in dist}
    ms = sorted(dist[False])
    rows = [[m, len(dist[False][m]), "same" if k and dist[False][m] == dist[False][ms[k - 1]]
             else "changed", len(dist[True][m]),
             "same" if k and dist[True][m] == dist[True][ms[k - 1]] else "changed"]
            for k, m in enumerate(ms)]  # fmt: skip
    out = [md_table(["m", "busy UAVs (paper mode)", "vs m - 1", "busy UAVs (improved)",
                     "vs m - 1"], rows, "rrlrl"), ""]
    out.append(f"Saturation point: paper m = {paper.SATURATION_M}; ours m = {sat[False]} "
               f"(paper mode), m = {sat[True]} (improved).")
    shown = [m for m in (8, 11) if m in dist[False]]
    if sat[False] and sat[False] not in shown:
        shown.append(sat[False])
    for m in shown:
        col = "11" if m == 11 else str(m) if str(m) in paper.TABLE3 else "11-20"
        pseq = paper.TABLE3[col] if m >= 8 else ()
        ours = [sequence(runs[False][m].plan, u.id) for u in runs[False][m].plan.uavs]
        imp = [sequence(runs[True][m].plan, u.id) for u in runs[True][m].plan.uavs]
        n = max(len(pseq), len(ours))
        rows3 = [[k + 1, pseq[k] if k < len(pseq) else ("1-16" if m > 11 else "-"),
                  ours[k] if k < len(ours) else "-", imp[k] if k < len(imp) else "-"]
                 for k in range(n)]  # fmt: skip
        out += ["", f"m = {m} (paper column {col}; 1 = start, 16 = end, F<zone> = father point, "
                "the paper numbers its father points 17-21):", "",
                md_table(["UAV", "paper", "ours (paper mode)", "ours (improved)"], rows3,
                         "rlll")]  # fmt: skip
    return "\n".join(out), [f"{sat[False]}", f"{sat[True]}"]


# ---------------------------------------------------------------------- Table 4
def district_scenario(base: Scenario, n: int, m: int, seed: int) -> Scenario:
    """``base`` with n - 2 targets (the paper counts start and end): its zone targets kept,
    the rest drawn uniformly in the district, 10-50 m up, outside every inflated obstacle,
    5 m clear of the zones' footprints (at any height), 15 m from the depot and 4 m from
    each other."""
    rng = np.random.default_rng(seed)
    field_ = ObstacleField.from_scenario(base)
    keep = [t for t in base.targets if t.zone]
    fps = [b.footprint.bounds for b in base.obstacles]
    x0, y0 = min(b[0] for b in fps), min(b[1] for b in fps)
    x1, y1 = max(b[2] for b in fps), max(b[3] for b in fps)
    depot = np.asarray(base.depot.position)
    pts = [np.asarray(t.position) for t in keep]
    clear = base.planning.safety_margin + 2.0
    near_zone = [z.footprint.buffer(clear) for z in base.zones]
    new: list[Target] = []
    while len(keep) + len(new) < n - 2:
        cand = np.column_stack([rng.uniform(x0, x1, 64), rng.uniform(y0, y1, 64),
                                rng.uniform(10.0, 50.0, 64)])
        free = [w is None for w in field_.which(cand)]
        for p, ok in zip(cand, free, strict=True):
            if not ok or np.linalg.norm(p[:2] - depot[:2]) < 15.0:
                continue
            if any(poly.contains(Point(p[0], p[1])) for poly in near_zone):
                continue  # not over a zone either: a flyover father's leg is cut there
            if any(np.linalg.norm(p - q) < 4.0 for q in pts):
                continue
            pts.append(p)
            new.append(Target(f"r{len(new) + 1:02d}", (float(p[0]), float(p[1]), float(p[2]))))
            if len(keep) + len(new) >= n - 2:
                break
    return replace(base, name=f"{base.name}-n{n}-s{seed}",
                   targets=tuple(keep + new)).with_uavs(m)


def _district_run(base: Scenario, n: int, m: int, seed: int, improve: bool,
                  skipped: list[str]) -> Run:  # fmt: skip
    """``plan_once`` on a district instance; an instance the planner refuses before the
    trajectory stage is recorded in ``skipped`` and replaced by the next seed."""
    for attempt in range(10):
        sc = district_scenario(base, n, m, seed + 1000 * attempt)
        try:
            return plan_once(sc, improve)
        except PlanningError as exc:
            skipped.append(f"n = {n}, m = {m}, seed {seed + 1000 * attempt}: {exc}")
    raise PlanningError(f"n = {n}, m = {m}: ten instances in a row refused")


def table4(base: Scenario, ns: list[int], ms: list[int], seeds: int) -> tuple[str, list[str]]:
    """Total compute time (s, mean of seeds) per (n, m), paper beside ours, both modes."""
    cells: dict[tuple[int, int, bool], list[Run]] = {}
    skipped: list[str] = []
    for n in ns:
        for m in ms:
            for imp in (False, True):
                cells[(n, m, imp)] = [_district_run(base, n, m, s, imp, skipped)
                                      for s in range(seeds)]  # fmt: skip
            print(f"  table 4: n = {n}, m = {m}", flush=True)
    rows = []
    refused = 0
    for n in ns:
        row: list[object] = [n]
        for m in ms:
            p = paper.TABLE4.get(n, (None,) * 4)[paper.TABLE4_M.index(m)] \
                if m in paper.TABLE4_M else None
            t_p = statistics.mean(r.total for r in cells[(n, m, False)])
            t_i = statistics.mean(r.total for r in cells[(n, m, True)])
            refused += sum(bool(r.trajectory_error) for imp in (False, True)
                           for r in cells[(n, m, imp)])
            row.append(f"{p:.2f} / {t_p:.2f} / {t_i:.2f}" if p is not None
                       else f"- / {t_p:.2f} / {t_i:.2f}")
        rows.append(row)
    heads = ["n"] + [f"m = {m}: paper / ours / ours improved, s" for m in ms]
    text = md_table(heads, rows, "r" * len(heads))
    by_n = {n: statistics.mean(r.total for m in ms for r in cells[(n, m, False)]) for n in ns}
    spread = max(
        (max(statistics.mean(r.total for r in cells[(n, m, False)]) for m in ms)
         / min(statistics.mean(r.total for r in cells[(n, m, False)]) for m in ms))
        for n in ns
    )
    notes = [
        f"- Paper mode, mean over the fleet sizes: {by_n[ns[0]]:.2f} s at n = {ns[0]} rising "
        f"to {by_n[ns[-1]]:.2f} s at n = {ns[-1]} (paper: 7.4 s to 595 s, growing about as "
        f"n^4); at a given n the slowest fleet size takes {spread:.1f}x the fastest (paper: "
        "within 10 %).",
        f"- The trajectory stage refused {refused} of {len(cells) * seeds} runs (their time "
        "up to the refusal is counted): "
        f"{refusal_summary([r for runs in cells.values() for r in runs]) or 'none'}.",
        "- Compute time per run (s, median / max over every run): "
        + "; ".join(
            f"{stage} {statistics.median(v):.2f} / {max(v):.2f}"
            for stage in ("total", "improve", "trajectory")
            if (v := [r.total if stage == "total" else r.timings.get(stage, 0.0)
                      for runs in cells.values() for r in runs])
        )
        + ".",
    ]
    if skipped:
        notes.append(f"- {len(skipped)} random instance(s) refused before the trajectory stage "
                     "were replaced by another seed:")
        notes += [f"  - {msg}" for msg in skipped]
    return text, notes


# ---------------------------------------------------------------------- Table 2 figure
def figure_table2(runs: dict[bool, dict[int, Run]], path: Path) -> None:
    """Mission time and total compute time against m: the paper's Table 2 beside ours."""
    from gcsplan.report.style import new_figure, save_figure

    fig = new_figure(10.0, 4.2)
    fig.set_layout_engine("constrained")
    a, b = fig.subplots(1, 2)
    ms = sorted(runs[False])
    pm = [m for m in ms if m in paper.TABLE2]
    for imp, colour, label in ((False, "#0072B2", "ours, paper mode"),
                               (True, "#009E73", "ours, improved")):
        mt = [runs[imp][m].mission_time if not runs[imp][m].trajectory_error
              else runs[imp][m].schedule_time for m in ms]
        a.plot(ms, mt, marker="o", ms=4, color=colour, label=label)
        b.plot(ms, [runs[imp][m].total for m in ms], marker="o", ms=4, color=colour,
               label=label)
    a.plot(pm, [paper.TABLE2[m][5] for m in pm], marker="s", ms=4, color="#D55E00",
           ls="--", label="paper (Table 2)")
    b.plot(pm, [paper.TABLE2[m][4] for m in pm], marker="s", ms=4, color="#D55E00",
           ls="--", label="paper (Table 2, MATLAB)")
    a.set_xlabel("UAVs m")
    a.set_ylabel("mission time, s")
    b.set_xlabel("UAVs m")
    b.set_ylabel("total compute time, s")
    b.set_yscale("log")
    for ax in (a, b):
        ax.grid(True, color="0.92", lw=0.6)
        ax.legend(fontsize=8.5, frameon=False)
        ax.set_xticks(ms[::2] if len(ms) > 10 else ms)
    fig.suptitle("Table 2 on paper-synthetic (n = 16): mission time and compute time against m",
                 fontsize=11)
    save_figure(fig, path)


# ---------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="fewer instances and sizes (a few minutes); writes results/quick/")
    ap.add_argument("--out", type=Path, help="results folder (default bench/results[/quick])")
    ap.add_argument("--table4-only", action="store_true",
                    help="run Table 4 alone (n = 30, 50, 70, 90; m = 3, 9, 15, 20; 2 seeds) "
                    "and print it with its refusals and compute times; writes nothing")
    args = ap.parse_args(argv)
    if args.table4_only:
        t4, notes4 = table4(load_scenario("paper-synthetic"), [30, 50, 70, 90], [3, 9, 15, 20], 2)
        print("\n".join([t4, "", *notes4]))
        return 0
    out = args.out or (RESULTS / "quick" if args.quick else RESULTS)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    base = load_scenario("paper-synthetic")
    q = args.quick
    md: list[str] = [
        "# The paper's experiments on our implementation",
        "",
        "Causa & Fasano, *Multi-UAV Path Planning for Autonomous Missions in Mixed GNSS "
        "Coverage Scenarios*, Sensors 2018, Section 7, reproduced by `bench/paper.py"
        + (" --quick`" if q else "`") + " on `paper-synthetic` (a synthetic district set up "
        "like the paper's, not its real buildings). Our times are seconds in one Python "
        "process on this machine; the paper's were MATLAB on a 2.2 GHz PC, so compare shapes, "
        "not values. *Paper mode* is the insertion alone (`improve = false`); *improved* adds "
        "the local search. Every run includes the trajectory stage.",
        "",
    ]

    print("Table 1 / Figures 14-16", flush=True)
    run3 = plan_once(base.with_uavs(3), improve=False)
    write_report(run3.plan, out / "paper-synthetic-m3", force=True)
    md += ["## Table 1 and Figures 14-16: paper-synthetic, m = 3, paper mode", "",
           table1(run3), "",
           f"Mission time: paper {paper.TABLE2[3][5]:.2f} s, ours {_mission(run3)} s. Zone "
           "ids are the paper's; the buildings are not, so the order, roles and times differ. "
           "The full report: [paper-synthetic-m3/report.md](paper-synthetic-m3/report.md).",
           "", "![Top view](paper-synthetic-m3/top_view.png)", "",
           "![3D view](paper-synthetic-m3/view_3d.png)", "",
           "![Speed](paper-synthetic-m3/speed.png)", ""]
    if run3.trajectory_error:
        md += [f"Trajectory stage refused: {run3.trajectory_error}", ""]
    hel = plan_once(load_scenario("helsinki-centre"), improve=True)
    write_report(hel.plan, out / "helsinki-centre", force=True)
    md += ["The same report for the OpenStreetMap scenario `helsinki-centre` (default "
           "settings, improvement on): [helsinki-centre/report.md](helsinki-centre/report.md)"
           + (f"; its trajectory stage refused: {hel.trajectory_error}" if hel.trajectory_error
              else "") + ".", ""]

    print("Table 2", flush=True)
    ms = list(range(3, 21)) if not q else [3, 4, 5, 7, 9, 11, 14, 17, 20]
    t2, runs = table2(base, ms, 1 if q else 3)
    figure_table2(runs, out / "table2.png")
    md += ["## Table 2: paper-synthetic, n = 16, m = 3..20", "",
           "Compute time per stage (s, paper / ours, paper mode, best of "
           f"{1 if q else 3}) and mission time (s, longest flight of the trajectories; * = "
           "the trajectory stage refused, schedule time shown).", "", t2, "",
           *table2_notes(runs), "", "![Table 2](table2.png)", ""]

    print("Table 3", flush=True)
    t3, _ = table3(runs)
    md += ["## Table 3: target distribution per m, saturation point", "", t3, ""]

    print("Table 4", flush=True)
    ns4 = [30, 60, 90] if q else [30, 35, 40, 50, 60, 70, 80, 90]
    ms4 = [3, 20] if q else [3, 9, 15, 20]
    t4, notes4 = table4(base, ns4, ms4, 1 if q else 2)
    md += ["## Table 4: random targets in the same district", "",
           "n counts the start and the end as the paper does (n - 2 targets: the 5 zone "
           "targets of the scenario plus random ones); total compute time of every stage, "
           f"mean of {1 if q else 2} seed(s).", "", t4, "", *notes4, ""]

    print("Figures 10 and 11", flush=True)
    cfg = (VrpConfig(ns=(3, 5, 7, 9, 12, 20, 50, 90), ms=(2, 3), seeds=3, exact_max_n=9,
                     classic_max_n=8, classic_limit=5.0, crosscheck_max_n=6) if q else
           VrpConfig(ns=(3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 15, 20, 30, 50, 70, 90),
                     ms=(2, 3, 5), seeds=10, exact_max_n=12, classic_max_n=11,
                     classic_limit=20.0, crosscheck_max_n=7))  # fmt: skip
    cases = run_vrp(cfg)
    figure10(cases, str(out / "fig10_assignment_time.png"), cfg.seeds)
    figure11(cases, str(out / "fig11_delta_rho.png"), cfg.seeds, paper.DELTA_RHO_BOUND)
    md += ["## Figure 10: assignment time against n", "",
           f"Random instances without zones, {cfg.seeds} per point, n targets (depot "
           "excluded). Mean ms; the three-index MILP column gives how many it solved within "
           f"{cfg.classic_limit:g} s; the last column is how often our insertion with a "
           "constant high α split the targets exactly as the min-sum optimum (the paper: "
           "always).", "", md_table(FIG10_HEADERS, fig10_rows(cases), "rr" + "r" * 6), "",
           *vrp_notes(cases, paper.DELTA_RHO_BOUND, paper.MILP_MAX_TARGETS), "",
           "![Figure 10](fig10_assignment_time.png)", "",
           "## Figure 11: Δρ against n", "",
           "Δρ = (longest route - exact min-max) / exact min-max (eq. 11), adaptive α; "
           "the last column is the largest difference between our subset DP and the min-max "
           "set-partitioning MILP where both ran.", "",
           md_table(FIG11_HEADERS, fig11_rows(cases), "rrrrrr"), "",
           "![Figure 11](fig11_delta_rho.png)", ""]

    elapsed = time.perf_counter() - t_start
    md += [f"_bench/paper.py{' --quick' if q else ''} ran {elapsed / 60:.1f} min._", ""]
    (out / "paper.md").write_text("\n".join(md), encoding="utf-8")
    print(f"\nwrote {out / 'paper.md'} ({elapsed / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
