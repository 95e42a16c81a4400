"""Time loading each shipped scenario, in-process, by stage; prints a table.

    python bench/load.py [--runs N]

Stages: parse (TOML, GeoJSON, OSM file), convert (projection to ENU, repairs,
parts, clipping, heights), prisms (merging buildings, no-fly prisms), validate
(cross-checks), total. Each figure is the median of N runs after one warm-up
run; "first" is the warm-up's total (first-use set-up included, imports not).
Target: total below 0.5 s for helsinki-centre.
"""

from __future__ import annotations

import argparse
import platform
import statistics

from gcsplan.scenario.load import load_with_timings, shipped_scenarios

STAGES = ("parse", "convert", "prisms", "validate", "total")


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="timed runs per scenario")
    args = parser.parse_args()
    print(f"scenario load time, median of {args.runs} runs, ms "
          f"(python {platform.python_version()}, {platform.machine()})")  # fmt: skip
    header = f"{'scenario':<18}" + "".join(f"{s:>10}" for s in STAGES)
    header += f"{'first':>10}{'buildings':>11}{'prisms':>8}"
    print(header)
    print("-" * len(header))
    for name, folder in shipped_scenarios().items():
        scenario, first = load_with_timings(folder)  # warm-up
        runs = [load_with_timings(folder)[1] for _ in range(args.runs)]
        cells = "".join(f"{1000 * statistics.median(r[s] for r in runs):>10.1f}" for s in STAGES)
        print(
            f"{name:<18}{cells}{1000 * first['total']:>10.1f}"
            f"{len(scenario.buildings):>11}{len(scenario.obstacles):>8}"
        )


if __name__ == "__main__":
    main()
