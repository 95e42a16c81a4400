"""Cost of simulated vehicles: how many, how fast, in one process; prints a table.

    python bench/autopilot.py [--seconds S]

For each fleet size N and speedup K, N vehicles (one runner thread, one shared ScaledClock)
fly a long mission while sending their default telemetry (10 Hz position, 1 Hz status) to a
sink socket for S real seconds. Columns: CPU share of one core used by the process, simulated
seconds achieved per real second (K when the loop keeps up), worst physics lag behind the
clock (simulated s) sampled during the run, and datagrams sent per real second.
"""

from __future__ import annotations

import argparse
import platform
import socket
import threading
import time

from mission_export.autopilot import FlightMode, Vehicle, VehicleParams, VehicleRunner
from mission_export.clock import ScaledClock
from mission_export.items import MavCmd, MissionItem

CASES = [(1, 1), (1, 50), (5, 20), (20, 1), (20, 20), (50, 5), (50, 20)]


def _mission(lat: float, lon: float) -> list[MissionItem]:
    items = [MissionItem.at(0, MavCmd.NAV_TAKEOFF, lat, lon, 20.0)]
    for i in range(1, 40):  # a long zig-zag, never finished within the run
        items.append(
            MissionItem.at(i, MavCmd.NAV_WAYPOINT, lat + i * 9e-4, lon + (i % 2) * 1e-3, 20.0)
        )
    return items


def _sink() -> tuple[socket.socket, list[int], threading.Event]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.1)
    count = [0]
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set():
            try:
                s.recv(65535)
                count[0] += 1
            except TimeoutError:
                pass
            except OSError:
                return

    threading.Thread(target=drain, daemon=True).start()
    return s, count, stop


def run_case(n: int, speedup: float, seconds: float) -> tuple[float, float, float, float]:
    sink, count, stop = _sink()
    clock = ScaledClock(speedup)
    vehicles = []
    for i in range(n):
        p = VehicleParams(sysid=i + 1)
        v = Vehicle(p, clock, f"udpout:127.0.0.1:{sink.getsockname()[1]}")
        with v.lock:
            v.store.load(_mission(*p.home[:2]))
            v.arm()
            v.set_mode(FlightMode.MISSION)
        vehicles.append(v)
    runner = VehicleRunner(vehicles).start()
    cpu0, real0, sim0, sent0 = time.process_time(), time.monotonic(), clock.monotonic(), count[0]
    lag = 0.0
    while time.monotonic() - real0 < seconds:
        time.sleep(0.05)
        for v in vehicles:
            with v.lock:
                lag = max(lag, v.now() - v._t)
    cpu, real = time.process_time() - cpu0, time.monotonic() - real0
    sim_done = min(v._t for v in vehicles) - (sim0 - 0)  # physics time since start
    runner.stop()
    stop.set()
    sink.close()
    return cpu / real, sim_done / real, lag, (count[0] - sent0) / real


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="real seconds per case")
    args = parser.parse_args()
    print(f"simulated vehicles, {args.seconds:g} s per case "
          f"(python {platform.python_version()}, {platform.machine()})")  # fmt: skip
    print(f"{'vehicles':>8} {'speedup':>8} {'cpu %':>7} {'sim s/s':>8} {'lag s':>7} {'dgram/s':>9}")
    for n, k in CASES:
        cpu, rate, lag, dgrams = run_case(n, k, args.seconds)
        print(f"{n:>8} {k:>8g} {100 * cpu:>7.0f} {rate:>8.1f} {lag:>7.2f} {dgrams:>9.0f}")


if __name__ == "__main__":
    main()
