"""Offboard streaming to many vehicles from one process; prints a table.

    python bench/stream.py [--vehicles N] [--rate HZ] [--seconds S] [--signed]

One process streams SET_POSITION_TARGET_LOCAL_NED to ``--vehicles`` endpoints at ``--rate`` Hz
each for ``--seconds`` through the product's own streamer (:meth:`FleetStreamer.dry_run`: the
same scheduler, setpoint tracks, MAVLink encoding, one connection with its receive thread and
GCS heartbeat per vehicle). The endpoints are plain UDP sockets in another process that read
the kernel's receive timestamp of every datagram (SO_TIMESTAMPNS), so the intervals measured
are when the setpoints reached the machine's network stack, not when a busy reader woke up.

Per vehicle: achieved rate, and the intervals between consecutive setpoints (p50, p99, max);
the table gives their spread over the vehicles. CPU is the streamer process's CPU time over the
wall time of the stream (100 % = one core). Target: p99 interval at most 5 ms above nominal.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import platform
import selectors
import socket
import struct
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mission_export.link.mav import mavlink as M
from mission_export.link.offboard import FleetStreamer, StreamParams
from mission_export.link.offboard_source import track_through
from mission_export.link.signing import SigningParams, generate_key

_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)


def sink(n: int, ports: Any, done: Any, out: Any) -> None:
    """``n`` UDP sockets; record each datagram's kernel arrival time until ``done`` is set."""
    socks = []
    sel = selectors.DefaultSelector()
    for i in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, i)
        socks.append(s)
    ports.put([s.getsockname()[1] for s in socks])
    stamps: list[list[int]] = [[] for _ in range(n)]
    while not done.is_set():
        for key, _ in sel.select(timeout=0.05):
            s, i = key.fileobj, key.data
            while True:
                try:
                    data, anc, _, _ = s.recvmsg(2048, socket.CMSG_SPACE(16))  # type: ignore[union-attr]
                except BlockingIOError:
                    break
                if len(data) < 10 or data[7] | data[8] << 8 | data[9] << 16 != 84:
                    continue  # not a SET_POSITION_TARGET_LOCAL_NED (heartbeats)
                ns = time.time_ns()
                for level, kind, raw in anc:
                    if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS:
                        sec, nsec = struct.unpack("qq", raw[:16])
                        ns = sec * 1_000_000_000 + nsec
                stamps[i].append(ns)
    out.put([np.asarray(x, dtype=np.int64) for x in stamps])


def run(vehicles: int, rate: float, seconds: float, signed: bool) -> dict[str, Any]:
    ctx = multiprocessing.get_context("spawn")
    ports_q, out_q, done = ctx.Queue(), ctx.Queue(), ctx.Event()
    proc = ctx.Process(target=sink, args=(vehicles, ports_q, done, out_q), daemon=True)
    proc.start()
    ports = ports_q.get(timeout=30)
    pts = [(0, 0, 0), (0, 0, -10), (200, 0, -10), (200, 100, -10), (0, 0, -10)]
    tracks = [
        track_through(i + 1, pts, [5.0, 20.0, 15.0, 25.0], sysid=i + 1) for i in range(vehicles)
    ]
    urls = [f"udpout:127.0.0.1:{p}" for p in ports]
    signing = SigningParams(generate_key()) if signed else None
    streamer = FleetStreamer(tracks, urls, StreamParams(rate=rate), signing=signing)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    report = streamer.dry_run(seconds)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    time.sleep(0.2)
    done.set()
    stamps = out_q.get(timeout=60)
    proc.join(timeout=10)
    rates, p50, p99, worst, counts = [], [], [], [], []
    for st in stamps:
        counts.append(len(st))
        if len(st) < 3:
            continue
        dt = np.diff(np.sort(st)) / 1e6  # ms
        rates.append((len(st) - 1) / ((st.max() - st.min()) / 1e9))
        p50.append(float(np.percentile(dt, 50)))
        p99.append(float(np.percentile(dt, 99)))
        worst.append(float(dt.max()))
    return {
        "rates": np.array(rates),
        "p50": np.array(p50),
        "p99": np.array(p99),
        "max": np.array(worst),
        "received": int(sum(counts)),
        "sent": sum(v.sent for v in report.vehicles),
        "cpu": 100.0 * cpu / wall,
        "wall": wall,
        "skipped": report.skipped,
        "late": report.max_late * 1000,
        "ticks": report.ticks,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", type=int, default=50)
    ap.add_argument("--rate", type=float, default=50.0, help="Hz per vehicle; default 50")
    ap.add_argument("--seconds", type=float, default=60.0, help="stream length; default 60")
    ap.add_argument("--signed", action="store_true", help="sign every message (MAVLink 2)")
    args = ap.parse_args()
    r = run(args.vehicles, args.rate, args.seconds, args.signed)
    nominal = 1000.0 / args.rate
    print(
        f"bench/stream.py: {args.vehicles} vehicles x {args.rate:g} Hz for {args.seconds:g} s"
        f"{', signed' if args.signed else ''}; {platform.python_implementation()} "
        f"{platform.python_version()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}"
    )
    print()

    def row(name: str, a: np.ndarray, unit: str) -> str:
        return f"{name:<26} {np.min(a):>9.2f} {np.median(a):>9.2f} {np.max(a):>9.2f}  {unit}"

    print(f"{'per vehicle':<26} {'min':>9} {'median':>9} {'max':>9}")
    print("-" * 60)
    print(row("achieved rate", r["rates"], "Hz"))
    print(row("interval p50", r["p50"], "ms"))
    print(row("interval p99", r["p99"], "ms"))
    print(row("interval max", r["max"], "ms"))
    print()
    worst99 = float(np.max(r["p99"]))
    verdict = "met" if worst99 <= nominal + 5.0 else "NOT met"
    target = f"target p99 <= {nominal + 5:.2f} ms: {verdict}"
    print(f"nominal interval            {nominal:.2f} ms; {target}")
    print(f"setpoints sent / received   {r['sent']} / {r['received']}")
    crc = "fastcrc" if M.x25crc.__name__ == "_x25crc_fast" else "pure-Python CRC (no fastcrc)"
    print(f"pymavlink packing           {crc}")
    print(f"streamer CPU                {r['cpu']:.1f} % of one core over {r['wall']:.1f} s")
    late = f"latest {r['late']:.1f} ms late"
    print(f"scheduler                   {r['ticks']} ticks, {r['skipped']} skipped, {late}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
