"""Mission upload speed: our client against MAVSDK's own, and a whole fleet; prints tables.

    python bench/link.py [--items N] [--runs R] [--loss P] [--fleet U] [--fleet-items N]

1. A mission of ``--items`` items is uploaded to MAVSDK's ``MissionRawServer`` (a vehicle-side
   implementation in C++) by our client and by MAVSDK's ``mission_raw`` client, side by side in
   one run, on a clean loopback link (straight to the server) and through a lossy UDP proxy (in
   its own process) dropping ``--loss`` of the datagrams each way, same seeds for both clients.
   Both sides use their default timeouts. The server is MAVSDK in this process.
   "ours" is the protocol upload alone (what MAVSDK's client does); "ours + verify" adds the
   read-back and comparison that ``gcsplan upload`` always does.
   Every upload gets a vehicle of its own, started before the clock starts: a MAVSDK vehicle
   answers every ground station it has ever heard from with the same system id, so one that
   lives across uploads makes each later client pay for all earlier ones (and ours, run twice
   per round, twice as much). The clients take turns in a rotating order, so that neither
   always follows the other; on a shared machine the per-round ratio is the figure to read.
   ``--loss 0`` skips the lossy rows, ``--fleet 0`` the fleet table.
2. ``--fleet`` simulated autopilots (one process, real time) each get a ``--fleet-items`` mission
   and a fence; the whole fleet is uploaded and verified in parallel, clean and lossy.

Times are wall-clock seconds (median, min and max over the runs).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import multiprocessing
import platform
import socket
import statistics
import sys
import time
from dataclasses import replace
from typing import Any

import mavsdk
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw import mission_raw as mraw
from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer

from mission_export.autopilot import Fleet, VehicleParams
from mission_export.items import MavCmd, MavFrame, MissionItem
from mission_export.link.connection import MavConnection
from mission_export.link.fleet_upload import FleetUploadParams, VehiclePlan, upload_fleet
from mission_export.link.lossy import LossParams, LossyUdpProxy
from mission_export.link.transfer import MissionClient

#: Why runs failed, printed under the tables.
FAILURES: list[str] = []


def mission(n: int, lat: float = 47.397, lon: float = 8.545) -> list[MissionItem]:
    """Takeoff, waypoints with a speed change every tenth item, landing; item 0 current."""
    items = [replace(MissionItem.at(0, MavCmd.NAV_TAKEOFF, lat, lon, 20.0), current=1)]
    for i in range(1, n - 1):
        if i % 10 == 0:
            items.append(
                MissionItem(
                    seq=i,
                    frame=MavFrame.MISSION,
                    command=MavCmd.DO_CHANGE_SPEED,
                    param1=1,
                    param2=5.0 + i % 7,
                    param3=-1,
                )
            )
        else:
            items.append(
                MissionItem.at(
                    i,
                    MavCmd.NAV_WAYPOINT,
                    lat + 1e-5 * i,
                    lon + 2e-5 * (i % 13),
                    20.0 + i % 30,
                    param2=2.0,
                    param4=math.nan,
                )
            )
    items.append(MissionItem.at(n - 1, MavCmd.NAV_LAND, lat, lon, 0.0))
    return items


def fence(n: int, lat: float = 47.397, lon: float = 8.545) -> list[MissionItem]:
    """An n-vertex exclusion polygon."""
    return [
        replace(
            MissionItem.at(
                i,
                MavCmd.FENCE_POLYGON_VERTEX_EXCLUSION,
                lat + 2e-4 * math.cos(i),
                lon + 2e-4 * math.sin(i),
                0.0,
                param1=n,
            ),
            mission_type=1,
        )
        for i in range(n)
    ]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class MavsdkServerVehicle:
    """MAVSDK as an autopilot (sysid 1) with MissionRawServer, listening on udpin."""

    def __init__(self) -> None:
        self.port = free_port()
        config = Configuration.create_manual(1, 1, True)
        self.mavsdk = Mavsdk(config)
        config.destroy()
        self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{self.port}")
        self.server = MissionRawServer(self.mavsdk.server_component())
        self.results: list[str] = []
        self.server.subscribe_incoming_mission(lambda res, plan, ud: self.results.append(res.name))

    def close(self) -> None:
        self.mavsdk.destroy()


def _proxy_main(port: int, drop: float, seed: int, conn: Any) -> None:
    """Child process: a lossy proxy in front of ``port`` until told to stop."""
    with LossyUdpProxy(("127.0.0.1", port), LossParams(drop=drop), seed=seed).start() as proxy:
        conn.send(proxy.url)
        conn.recv()


class ProxyProcess:
    """A lossy UDP proxy in its own process, so that its relaying takes no time (or GIL) from
    the client being measured."""

    def __init__(self, port: int, drop: float, seed: int) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_proxy_main, args=(port, drop, seed, child), daemon=True)
        self._proc.start()
        self.url: str = self._conn.recv()

    def __enter__(self) -> ProxyProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self._conn.send("stop")
        self._proc.join(timeout=5)


def ours_upload(url: str, items: list[MissionItem], verify: bool) -> tuple[float, bool]:
    with MavConnection(url) as conn:
        info = conn.wait_vehicle(1, timeout=10)
        client = MissionClient(conn.vehicle(1, info.compid))
        t0 = time.perf_counter()
        try:
            if verify:
                client.upload_verified(items)
            else:
                client.upload(items)
            ok = True
        except Exception as exc:  # a failed run counts, with its time
            FAILURES.append(f"ours: {exc}")
            ok = False
        return time.perf_counter() - t0, ok


def mavsdk_upload(url: str, items: list[MissionItem]) -> tuple[float, bool]:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    gcs = Mavsdk(config)
    config.destroy()
    try:
        gcs.add_any_connection(url.replace("udpout:", "udpout://"))
        system = gcs.first_autopilot(10.0)
        if system is None:
            raise RuntimeError("MAVSDK client found no autopilot")
        client = mraw.MissionRaw(system)
        raw = [mraw.MissionItem(*it.fields()) for it in items]
        t0 = time.perf_counter()
        try:
            client.upload_mission(raw)
            ok = True
        except mraw.MissionRawError as exc:
            FAILURES.append(f"MAVSDK mission_raw: {exc.result.name}")
            ok = False
        return time.perf_counter() - t0, ok
    finally:
        gcs.destroy()


def row(name: str, link: str, runs: list[tuple[float, bool]]) -> str:
    times = [t for t, _ in runs]
    good = sum(ok for _, ok in runs)
    return (
        f"| {name:<14} | {link:<10} | {f'{good}/{len(runs)}':>5} | {statistics.median(times):8.3f} "
        f"| {min(times):8.3f} | {max(times):8.3f} |"
    )


CLIENTS = ("ours", "MAVSDK", "ours + verify")


def one_upload(name: str, items: list[MissionItem], loss: float, seed: int) -> tuple[float, bool]:
    """One timed upload by client ``name`` to a vehicle of its own (clean or through a proxy)."""
    vehicle = MavsdkServerVehicle()
    try:
        with contextlib.ExitStack() as stack:
            url = f"udpout:127.0.0.1:{vehicle.port}"  # clean: straight to the server
            if loss > 0:
                url = stack.enter_context(ProxyProcess(vehicle.port, loss, seed)).url
            if name == "MAVSDK":
                return mavsdk_upload(url, items)
            return ours_upload(url, items, name != "ours")
    finally:
        vehicle.close()


def bench_mavsdk(n: int, runs: int, loss: float) -> None:
    print(f"\nUpload of a {n}-item mission to MAVSDK MissionRawServer (wall seconds)\n")
    items = mission(n)
    links = [("clean", 0.0)] + ([(f"{loss:.0%} loss", loss)] if loss > 0 else [])
    tables: list[str] = []
    rounds: list[str] = []
    for link_name, p in links:
        results: dict[str, list[tuple[float, bool]]] = {name: [] for name in CLIENTS}
        ratios: list[float] = []
        for run in range(runs):
            order = CLIENTS[run % len(CLIENTS) :] + CLIENTS[: run % len(CLIENTS)]
            for name in order:
                results[name].append(one_upload(name, items, p, run))
            ours, theirs = results["ours"][-1], results["MAVSDK"][-1]
            # A round only one client completed: the other was not faster, whatever its time.
            if ours[1] and not theirs[1]:
                ratio = 0.0
            elif theirs[1] and not ours[1]:
                ratio = math.inf
            else:
                ratio = ours[0] / theirs[0]
            ratios.append(ratio)
            shown = (
                f"{ratio:6.2f}"
                if ours[1] and theirs[1]
                else "  only" + (" ours" if ours[1] else " MAVSDK" if theirs[1] else " none")
            )
            rounds.append(
                f"| {link_name:<10} | {run + 1:>5} | {ours[0]:8.3f} | {theirs[0]:8.3f} "
                f"| {shown:>6} | {results['ours + verify'][-1][0]:8.3f} |"
            )
        tables.extend(row(name, link_name, r) for name, r in results.items())
        median = statistics.median(ratios)
        verdict = "met" if median <= 1.0 else "not met"
        tables.append(
            f"| ours / MAVSDK  | {link_name:<10} |       | {median:8.2f} "
            f"| {min(ratios):8.2f} | {max(ratios):8.2f} |  <- median of per-round ratios "
            f"(0 = only ours completed): target ours no slower {verdict}"
        )
    print("| client         | link       |    ok |   median |      min |      max |")
    print("|----------------|------------|-------|----------|----------|----------|")
    for line in tables:
        print(line)
    print("\nRound by round (seconds; ratio = ours / MAVSDK, same round)\n")
    print("| link       | round |     ours |   MAVSDK |  ratio | ours + verify |")
    print("|------------|-------|----------|----------|--------|---------------|")
    for line in rounds:
        print(line)


def bench_fleet(count: int, n: int, loss: float) -> None:
    print(
        f"\nUpload and verify of a {count}-UAV fleet, {n}-item missions and 8-vertex fences, "
        "simulated autopilots in this process (wall seconds)\n"
    )
    print("| link       | vehicles verified | seconds | items / s |")
    print("|------------|-------------------|---------|-----------|")
    for link_name, p in (("clean", 0.0), (f"{loss:.0%} loss", loss)):
        lossy = LossParams(drop=p) if p > 0 else None
        template = VehicleParams(uplink_loss=lossy, downlink_loss=lossy)
        with Fleet.launch(count, template, speedup=1.0) as fleet:
            plans = [
                VehiclePlan(f"uav{i + 1}", v.sysid, v.url, tuple(mission(n)), tuple(fence(8)))
                for i, v in enumerate(fleet.vehicles)
            ]
            t0 = time.perf_counter()
            out = upload_fleet(plans, FleetUploadParams(), fleet.clock)
            dt = time.perf_counter() - t0
        good = sum(o.ok for o in out)
        rate = count * (n + 8) / dt
        print(f"| {link_name:<10} | {good:>8} of {count:<6} | {dt:7.2f} | {rate:9.0f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--items", type=int, default=500)
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--loss", type=float, default=0.1)
    ap.add_argument("--fleet", type=int, default=20)
    ap.add_argument("--fleet-items", type=int, default=200)
    args = ap.parse_args()
    if isinstance(sys.stdout, io.TextIOWrapper):
        sys.stdout.reconfigure(line_buffering=True)  # rows appear as they are measured
    mavsdk.log_subscribe(lambda level, message, file, line: True)
    print(
        f"bench/link.py on {platform.node()} ({platform.processor() or platform.machine()}), "
        f"Python {platform.python_version()}, MAVSDK {mavsdk.__version__}"
    )
    bench_mavsdk(args.items, args.runs, args.loss)
    if args.fleet > 0:
        bench_fleet(args.fleet, args.fleet_items, args.loss)
    for line in FAILURES:
        print(f"failed run: {line}")


if __name__ == "__main__":
    main()
