"""A lossy UDP proxy for loopback tests: client ⇄ proxy ⇄ vehicle.

Each direction drops, duplicates and delays (reorders) datagrams with its own seeded random
generator, and a ``drop`` predicate can remove chosen MAVLink messages (say every MISSION_ACK
from the vehicle). The client talks to ``proxy.url`` (``udpout:127.0.0.1:PORT``); the proxy
forwards to the vehicle's UDP port and sends answers back to whoever talked to it last.
"""

from __future__ import annotations

import heapq
import itertools
import select
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from mission_export.link.mav import mavlink

__all__ = ["LossyProxy"]

UP, DOWN = "up", "down"  # up: client → vehicle, down: vehicle → client


class LossyProxy:
    """Seeded lossy UDP relay between a ground station and a vehicle on 127.0.0.1.

    Parameters
    ----------
    vehicle_port : int
        UDP port the vehicle listens on.
    seed : int
        Seed of both directions' random generators.
    loss, duplicate, reorder : float
        Probabilities per datagram, each direction.
    delay : float
        Extra delay of a reordered datagram, seconds (uniform in [delay/4, delay]).
    drop : callable, optional
        ``drop(direction, messages) -> bool`` removes a datagram whose parsed MAVLink messages
        it returns True for (``direction`` is ``"up"`` or ``"down"``).
    """

    def __init__(
        self,
        vehicle_port: int,
        seed: int = 0,
        loss: float = 0.0,
        duplicate: float = 0.0,
        reorder: float = 0.0,
        delay: float = 0.02,
        drop: Callable[[str, list[Any]], bool] | None = None,
    ) -> None:
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.loss, self.duplicate, self.reorder, self.delay = loss, duplicate, reorder, delay
        self.drop = drop
        self.rng = {UP: np.random.default_rng([seed, 1]), DOWN: np.random.default_rng([seed, 2])}
        self.parser = {UP: mavlink.MAVLink(None), DOWN: mavlink.MAVLink(None)}
        for p in self.parser.values():
            p.robust_parsing = True
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.client: tuple[str, int] | None = None
        self.counts = {UP: [0, 0], DOWN: [0, 0]}  # [forwarded, dropped]
        self._held: list[tuple[float, int, str, bytes]] = []
        self._n = itertools.count()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="lossy proxy", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """Where the ground station connects."""
        return f"udpout:127.0.0.1:{self.port}"

    def _send(self, direction: str, data: bytes) -> None:
        if direction == UP:
            self.back.sendto(data, self.vehicle)
        elif self.client is not None:
            self.front.sendto(data, self.client)

    def _relay(self, direction: str, data: bytes) -> None:
        rng = self.rng[direction]
        if self.drop is not None:
            msgs = [
                m
                for m in (self.parser[direction].parse_buffer(data) or [])
                if m.get_type() != "BAD_DATA"
            ]
            if msgs and self.drop(direction, msgs):
                self.counts[direction][1] += 1
                return
        if rng.random() < self.loss:
            self.counts[direction][1] += 1
            return
        copies = 2 if rng.random() < self.duplicate else 1
        for _ in range(copies):
            self.counts[direction][0] += 1
            if rng.random() < self.reorder:
                due = time.monotonic() + rng.uniform(self.delay / 4, self.delay)
                heapq.heappush(self._held, (due, next(self._n), direction, data))
            else:
                self._send(direction, data)

    def _loop(self) -> None:
        while not self._stop.is_set():
            wait = 0.05
            if self._held:
                wait = max(0.0, min(wait, self._held[0][0] - time.monotonic()))
            ready, _, _ = select.select([self.front, self.back], [], [], wait)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65536)
                except OSError:
                    continue
                if sock is self.front:
                    self.client = addr
                    self._relay(UP, data)
                else:
                    self._relay(DOWN, data)
            now = time.monotonic()
            while self._held and self._held[0][0] <= now:
                _, _, direction, data = heapq.heappop(self._held)
                self._send(direction, data)

    def close(self) -> None:
        """Stop relaying and close both sockets."""
        self._stop.set()
        self._thread.join(timeout=2)
        self.front.close()
        self.back.close()

    def __enter__(self) -> LossyProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
