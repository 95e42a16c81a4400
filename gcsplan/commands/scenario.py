"""``gcsplan scenario``: check a scenario folder and list the shipped scenarios."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "scenario",
        help="check a scenario folder, list the shipped scenarios",
        description="Load and check scenarios (scenario.toml + features.geojson + OSM buildings).",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    check = actions.add_parser(
        "check",
        help="load a scenario, check it and print what is in it",
        description="Load a scenario folder, check it, and print its name, area, buildings "
        "(with where their heights came from), obstacles, challenging zones, targets, depot, "
        "fleet and attribution. A problem with the input is one line on stderr and exit 2.",
    )
    check.add_argument(
        "dir",
        nargs="?",
        default=None,
        help="scenario folder (or its scenario.toml), or the name of a shipped scenario; "
        "default: the shipped helsinki-centre",
    )
    check.set_defaults(run=run)
    lister = actions.add_parser(
        "list",
        help="list the scenarios shipped with gcsplan",
        description="List the scenarios shipped with gcsplan and where they are installed.",
    )
    lister.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from ..scenario.describe import describe_scenario
    from ..scenario.load import DEFAULT_SCENARIO, load_scenario, shipped_scenarios

    if args.action == "list":
        for name, path in shipped_scenarios().items():
            mark = " (default)" if name == DEFAULT_SCENARIO else ""
            print(f"{name:<20} {path}{mark}")
        return 0
    print(describe_scenario(load_scenario(args.dir)))
    return 0
