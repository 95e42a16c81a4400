"""A MAVLink 2 endpoint on a non-blocking UDP socket: the vehicle's link layer.

:class:`MavPeer` owns the socket, the peers it talks to, an optional seeded lossy link
(:mod:`mission_export.link.lossy`) around the socket, pymavlink's encoder/parser, and the
dispatch of received messages:

1. every datagram goes through the uplink loss channel (if any) and the parser;
2. BAD_DATA (CRC errors, and packets pymavlink's signing refuses) is logged, never dispatched;
3. ``inbound_filters`` (callables msg -> reason or None) may reject a message, e.g. an unsigned
   command on a vehicle with a key; the rejection is logged and counted in ``rejected``;
4. the sender's address becomes a peer; messages for another system or component are dropped;
5. ``handlers[msg type](msg)`` runs; an exception there is logged and the peer goes on.

Everything sent goes to every known peer (at most 8, most recent first kept): with ``udpin``
the peers are whoever talked to us, with ``udpout`` the ground station's address from the start.
"""

from __future__ import annotations

import logging
import socket
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from gcsplan.errors import LinkError

from ..clock import Clock
from ..link.lossy import MAX_DATAGRAM, LossParams, LossyLink
from ..link.mav import mavlink
from .params import parse_endpoint

__all__ = ["MavPeer"]

M = mavlink
_MAX_PEERS = 8
_MISSION_PLANNER_COMPID = 190


class _Writer:
    """File-like sink for pymavlink's encoder."""

    def __init__(self, emit: Callable[[bytes], None]) -> None:
        self.write = emit


class MavPeer:
    """A MAVLink 2 system/component on UDP.

    Parameters
    ----------
    sysid, compid : int
        Our MAVLink identity.
    clock : Clock
        Time of the lossy link's reorder delays and of :meth:`now`.
    listen : str
        ``udpin:HOST:PORT`` (port 0: the OS chooses, see :attr:`port`) or ``udpout:HOST:PORT``.
    log : logging.Logger
        Where link events go.
    uplink_loss, downlink_loss : LossParams or None
        Loss on received and on sent datagrams.
    seed : int
        Seed of the lossy link.
    """

    def __init__(
        self,
        sysid: int,
        compid: int,
        clock: Clock,
        listen: str,
        log: logging.Logger,
        uplink_loss: LossParams | None = None,
        downlink_loss: LossParams | None = None,
        seed: int = 0,
    ) -> None:
        self.sysid, self.compid = sysid, compid
        self.clock = clock
        self.log = log
        self.lock = threading.RLock()
        self.kind, host, port = parse_endpoint(listen)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port) if self.kind == "udpin" else (host, 0))
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"vehicle {sysid}: cannot bind {listen}: {exc.strerror}") from None
        self.sock.setblocking(False)
        self.host, self.port = self.sock.getsockname()[:2]
        self.peers: OrderedDict[tuple[str, int], None] = OrderedDict()
        if self.kind == "udpout":
            self.peers[(host, port)] = None
        self.mav = M.MAVLink(_Writer(self._emit), srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        if uplink_loss is None and downlink_loss is None:
            self.link: LossyLink | None = None
        else:
            self.link = LossyLink(uplink_loss or LossParams(), downlink_loss or LossParams(), seed)
        self.handlers: dict[str, Callable[[Any], None]] = {}
        self.inbound_filters: list[Callable[[Any], str | None]] = []
        self.rejected = 0
        self._boot = clock.monotonic()

    @property
    def url(self) -> str:
        """Where a ground station connects: ``udpout:HOST:PORT`` of this socket."""
        return f"udpout:{self.host}:{self.port}"

    def now(self) -> float:
        """Seconds of the clock since this peer was made (boot)."""
        return self.clock.monotonic() - self._boot

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()

    def inbound_drop_rate(self) -> float:
        """Fraction of received datagrams the lossy link dropped."""
        if self.link is None or not self.link.uplink.stats.pushed:
            return 0.0
        s = self.link.uplink.stats
        return s.dropped / s.pushed

    def _before_input(self, now: float) -> None:
        """Called (under the lock) before received messages are processed."""

    def _flush_link(self, now: float) -> None:
        """Deliver and send the datagrams the lossy link held back and that are now due."""
        if self.link is not None:
            for d, a in self.link.uplink.due(now):
                self._process(d, a)
            for d, a in self.link.downlink.due(now):
                self._sendto(d, a)

    def fileno(self) -> int:
        """The socket's file descriptor (for selectors)."""
        return self.sock.fileno()

    def on_readable(self) -> None:
        """Read every waiting datagram and process the messages in it."""
        with self.lock:
            now = self.now()
            self._before_input(now)
            while True:
                try:
                    data, addr = self.sock.recvfrom(MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # e.g. ICMP port unreachable from a peer that went away
                    continue
                batch = (
                    [(data, addr)]
                    if self.link is None
                    else self.link.uplink.push((data, addr), now)
                )
                for d, a in batch:
                    self._process(d, a)

    def send(self, msg: Any) -> None:
        """Encode and send one message to every known peer."""
        with self.lock:
            self.mav.send(msg)

    def _emit(self, buf: bytes) -> None:
        now = self.now()
        for addr in list(self.peers):
            out = (
                [(buf, addr)]
                if self.link is None
                else self.link.downlink.push((bytes(buf), addr), now)
            )
            for d, a in out:
                self._sendto(d, a)

    def _sendto(self, data: bytes, addr: tuple[str, int]) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError:
            pass  # nobody listening there any more: a lost datagram

    def _process(self, data: bytes, addr: tuple[str, int]) -> None:
        for msg in self.mav.parse_buffer(data) or []:
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                reason = getattr(msg, "reason", "")
                if reason and "signature" in reason.lower():
                    self.rejected += 1
                    self.log.warning("rejected packet from %s:%d: %s", *addr, reason)
                else:
                    self.log.debug("bad data from %s:%d: %s", *addr, reason)
                continue
            rejected = next((r for f in self.inbound_filters if (r := f(msg))), None)
            if rejected:
                self.rejected += 1
                self.log.warning(
                    "rejected %s from %d/%d: %s",
                    mtype,
                    msg.get_srcSystem(),
                    msg.get_srcComponent(),
                    rejected,
                )
                continue
            self._add_peer(addr)
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.sysid):
                continue
            comp = getattr(msg, "target_component", 0)
            if comp not in (0, self.compid, _MISSION_PLANNER_COMPID):
                continue
            handler = self.handlers.get(mtype)
            if handler is None:
                continue
            try:
                handler(msg)
            except Exception:  # a malformed message must never stop the vehicle
                self.log.exception(
                    "%s from %d/%d could not be handled",
                    mtype,
                    msg.get_srcSystem(),
                    msg.get_srcComponent(),
                )

    def _add_peer(self, addr: tuple[str, int]) -> None:
        if addr in self.peers:
            self.peers.move_to_end(addr)
            return
        self.peers[addr] = None
        self.log.info("peer %s:%d", *addr)
        while len(self.peers) > _MAX_PEERS:
            self.peers.popitem(last=False)
