"""Seeded lossy delivery of UDP datagrams: drop, duplicate and reorder, each direction.

Generic and MAVLink-agnostic: it sees opaque datagrams. Two ways to use it:

- :class:`LossyChannel` is one direction of a link. Code that owns a socket passes every datagram
  through :meth:`LossyChannel.push` and sends what it returns; datagrams held back for reordering
  come out of :meth:`LossyChannel.due` later. The simulated autopilot wraps its socket with two
  channels (``--loss P``).
- :class:`LossyUdpProxy` is a UDP relay on loopback between a ground side and one fixed peer (a
  simulated vehicle, MAVSDK's ``MissionRawServer``, ...), each direction through its own channel.
  Point a ground client at ``proxy.url`` instead of the vehicle to test it over a bad link::

      with LossyUdpProxy(("127.0.0.1", vehicle_port), LossParams(drop=0.2), seed=7) as proxy:
          client.connect(proxy.url)       # "udpout:127.0.0.1:<proxy port>"

Determinism: the fate of the k-th datagram in a direction depends only on the seed, the direction
and k (three uniform draws per datagram, always taken), never on timing. Only *when* a held
datagram is released when no later datagram follows depends on the clock.
"""

from __future__ import annotations

import selectors
import socket
import threading
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import numpy as np

from gcsplan.errors import LinkError, ParameterError

from ..clock import Clock, SystemClock

__all__ = ["LossParams", "LossStats", "LossyChannel", "LossyLink", "LossyUdpProxy", "parse_loss"]

#: Largest UDP datagram read from a socket.
MAX_DATAGRAM = 65535

T = TypeVar("T")


@dataclass(frozen=True)
class LossParams:
    """What one direction of a link does to datagrams.

    Parameters
    ----------
    drop : float
        Probability that a datagram is lost, 0 <= drop <= 1.
    duplicate : float
        Probability that a datagram that is not lost is delivered twice, 0..1.
    reorder : float
        Probability that a datagram is held back and delivered after the next one, 0..1.
    reorder_delay : float
        Seconds (of the channel's clock) a held datagram waits at most when no later datagram
        comes to overtake it; > 0.
    """

    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_delay: float = 0.2

    def __post_init__(self) -> None:
        for name in ("drop", "duplicate", "reorder"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not 0.0 <= float(value) <= 1.0:
                raise ParameterError(f"loss {name}: expected a probability in 0..1, got {value!r}")
        if not isinstance(self.reorder_delay, int | float) or not self.reorder_delay > 0:
            raise ParameterError(
                f"loss reorder_delay: expected seconds > 0, got {self.reorder_delay!r}"
            )

    @property
    def lossless(self) -> bool:
        """Whether this direction delivers every datagram once, in order."""
        return self.drop == 0 and self.duplicate == 0 and self.reorder == 0


def parse_loss(text: str) -> LossParams:
    """Parse a command-line loss option: ``P`` (drop only) or ``drop=P,dup=P,reorder=P``.

    >>> parse_loss("0.1")
    LossParams(drop=0.1, duplicate=0.0, reorder=0.0, reorder_delay=0.2)
    >>> parse_loss("drop=0.2,dup=0.05,reorder=0.1").reorder
    0.1
    """
    keys = {"drop": "drop", "dup": "duplicate", "duplicate": "duplicate", "reorder": "reorder"}
    text = text.strip()
    try:
        if "=" not in text:
            return LossParams(drop=float(text))
        values: dict[str, float] = {}
        for part in text.split(","):
            key, _, value = part.partition("=")
            key = key.strip()
            if key not in keys:
                raise ParameterError(
                    f"loss {text!r}: unknown key {key!r}; expected drop, dup or reorder"
                )
            values[keys[key]] = float(value)
        return LossParams(**values)
    except ValueError as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"loss {text!r}: not a number ({exc})") from None


@dataclass
class LossStats:
    """Counters of one channel."""

    pushed: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    delivered: int = 0


@dataclass
class _Held(Generic[T]):
    release_at: float
    copies: list[T] = field(default_factory=list)


class LossyChannel(Generic[T]):
    """One direction of a lossy link.

    Parameters
    ----------
    params : LossParams
        Probabilities for this direction.
    rng : numpy.random.Generator
        Source of the per-datagram draws (see :class:`LossyLink` for a seeded pair).

    Notes
    -----
    A datagram is any object (bytes, or ``(bytes, address)`` for a socket serving several
    peers); it is passed through untouched. Not thread-safe: one owner calls :meth:`push` and
    :meth:`due`.
    """

    def __init__(self, params: LossParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self._held: list[_Held[T]] = []
        self.stats = LossStats()

    def push(self, datagram: T, now: float) -> list[T]:
        """Submit one datagram at time ``now``; return the datagrams to send now, in order."""
        p = self.params
        self.stats.pushed += 1
        if p.lossless and not self._held:
            self.stats.delivered += 1
            return [datagram]
        # Always three draws, so the k-th datagram's fate depends only on the seed and k.
        u_drop, u_dup, u_reorder = self._rng.random(3)
        if u_drop < p.drop:
            self.stats.dropped += 1
            return self.due(now)
        copies = [datagram, datagram] if u_dup < p.duplicate else [datagram]
        if len(copies) == 2:
            self.stats.duplicated += 1
        if u_reorder < p.reorder:
            self.stats.reordered += 1
            self._held.append(_Held(now + p.reorder_delay, copies))
            return self.due(now)
        # This datagram overtakes every held one: they go out right after it.
        out = copies
        for held in self._held:
            out.extend(held.copies)
        self._held.clear()
        self.stats.delivered += len(out)
        return out

    def due(self, now: float) -> list[T]:
        """Held datagrams whose waiting time is over, in the order they were pushed."""
        if not self._held:
            return []
        out: list[T] = []
        keep: list[_Held[T]] = []
        for held in self._held:
            if held.release_at <= now:
                out.extend(held.copies)
            else:
                keep.append(held)
        self._held = keep
        self.stats.delivered += len(out)
        return out

    def next_due(self) -> float | None:
        """The earliest release time of a held datagram, or None."""
        return min((h.release_at for h in self._held), default=None)


class LossyLink:
    """A pair of seeded channels: ``uplink`` (ground to vehicle) and ``downlink`` (back).

    Parameters
    ----------
    uplink, downlink : LossParams
        Probabilities for each direction.
    seed : int
        One seed for both; each direction gets its own independent stream.
    """

    def __init__(self, uplink: LossParams, downlink: LossParams, seed: int = 0) -> None:
        up_seq, down_seq = np.random.SeedSequence(seed).spawn(2)
        self.uplink: LossyChannel[Any] = LossyChannel(uplink, np.random.default_rng(up_seq))
        self.downlink: LossyChannel[Any] = LossyChannel(downlink, np.random.default_rng(down_seq))

    @classmethod
    def symmetric(cls, params: LossParams, seed: int = 0) -> LossyLink:
        """The same probabilities both ways."""
        return cls(params, params, seed)


class LossyUdpProxy:
    """A UDP relay on loopback between a ground side and one fixed peer, lossy each way.

    The ground side sends to ``(host, port)``; the proxy forwards each datagram (through the
    uplink channel) to ``target`` from its own socket, and forwards the target's replies (through
    the downlink channel) to the address the ground side last sent from.

    Parameters
    ----------
    target : tuple[str, int]
        The peer's address, e.g. a simulated vehicle listening with ``udpin``.
    uplink : LossParams
        Ground to target.
    downlink : LossParams or None
        Target to ground; the same as ``uplink`` if None.
    seed : int
        Seed of both channels.
    host, port : str, int
        Where the proxy listens for the ground side; port 0 lets the OS choose (read
        :attr:`port` after construction).
    clock : Clock or None
        Clock of the reorder delays; real time if None.
    """

    def __init__(
        self,
        target: tuple[str, int],
        uplink: LossParams,
        downlink: LossParams | None = None,
        seed: int = 0,
        host: str = "127.0.0.1",
        port: int = 0,
        clock: Clock | None = None,
    ) -> None:
        self.target = (str(target[0]), int(target[1]))
        self.link = LossyLink(uplink, uplink if downlink is None else downlink, seed)
        self.clock: Clock = clock or SystemClock()
        self._ground = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._ground.bind((host, port))
            self._peer.bind((host, 0))
        except OSError as exc:
            self._ground.close()
            self._peer.close()
            raise LinkError(f"lossy proxy: cannot bind {host}:{port}: {exc.strerror}") from None
        self._ground.setblocking(False)
        self._peer.setblocking(False)
        self.host = host
        self.port = int(self._ground.getsockname()[1])
        self._ground_addr: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    @property
    def url(self) -> str:
        """The address a ground client connects to, as ``udpout:HOST:PORT``."""
        return f"udpout:{self.host}:{self.port}"

    def start(self) -> LossyUdpProxy:
        """Start relaying in a background thread; returns self."""
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._run, name=f"lossy-proxy-{self.port}", daemon=True
            )
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop relaying and close both sockets."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._ground.close()
        self._peer.close()

    def __enter__(self) -> LossyUdpProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._ground, selectors.EVENT_READ, "up")
        sel.register(self._peer, selectors.EVENT_READ, "down")
        try:
            while not self._stop.is_set():
                now = self.clock.monotonic()
                pending = [
                    t for t in (self.link.uplink.next_due(), self.link.downlink.next_due()) if t
                ]
                wait = 0.05 if not pending else max(0.0, min(0.05, min(pending) - now))
                for key, _ in sel.select(timeout=wait):
                    sock: socket.socket = key.fileobj  # type: ignore[assignment]
                    try:
                        data, addr = sock.recvfrom(MAX_DATAGRAM)
                    except OSError:
                        continue
                    now = self.clock.monotonic()
                    with self._lock:
                        if key.data == "up":
                            self._ground_addr = addr
                            for d in self.link.uplink.push(data, now):
                                self._send(self._peer, d, self.target)
                        else:
                            for d in self.link.downlink.push(data, now):
                                self._send_down(d)
                now = self.clock.monotonic()
                with self._lock:
                    for d in self.link.uplink.due(now):
                        self._send(self._peer, d, self.target)
                    for d in self.link.downlink.due(now):
                        self._send_down(d)
        finally:
            sel.close()

    def _send_down(self, datagram: bytes) -> None:
        if self._ground_addr is not None:
            self._send(self._ground, datagram, self._ground_addr)

    @staticmethod
    def _send(sock: socket.socket, datagram: bytes, addr: tuple[str, int]) -> None:
        try:
            sock.sendto(datagram, addr)
        except OSError:
            pass  # a peer that went away is a lost datagram, nothing more
