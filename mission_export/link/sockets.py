"""The receive and send primitives of a ground-station connection, per pymavlink transport.

For ``udpout`` (one fixed peer) the socket is read and written directly, which skips
pymavlink's per-datagram bookkeeping; every other transport goes through pymavlink's own
``recv``/``write``/``select``.
"""

from __future__ import annotations

import select
import socket
from collections.abc import Callable
from typing import Any

from .mav import mavutil

__all__ = ["is_udpout", "reader", "writer"]


def is_udpout(f: Any) -> bool:
    """Whether ``f`` is pymavlink's UDP link to one fixed address (``udpout``)."""
    return isinstance(f, mavutil.mavudp) and not f.udp_server and not f.broadcast


def reader(f: Any) -> tuple[Callable[[float], bool], Callable[[], bytes]]:
    """``(wait, read)`` for the receive loop of pymavlink connection ``f``.

    ``wait(seconds)`` blocks until there is something to read, at most ``seconds`` (real
    time); ``read()`` returns what there is (b"" if nothing). A UDP socket stays the same for
    the connection's life, so it is polled directly; a TCP one may be replaced (tcpin accepts
    a new client), so pymavlink's select() looks up the current one. From ``udpout`` we read
    the socket directly; ``udpin`` goes through pymavlink, which remembers who sent what (it
    answers them).
    """
    if not isinstance(f, mavutil.mavudp):
        return f.select, f.recv
    fd = f.port.fileno()
    if hasattr(select, "poll"):
        poller = select.poll()
        poller.register(fd, select.POLLIN | select.POLLERR)

        def wait(seconds: float) -> bool:
            return bool(poller.poll(seconds * 1000.0))

    else:  # no poll() on this platform

        def wait(seconds: float) -> bool:
            return bool(select.select([fd], [], [], seconds)[0])

    if not is_udpout(f):
        return wait, f.recv
    recv = f.port.recv

    def read() -> bytes:
        try:
            return recv(65535)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            return b""  # ICMP port unreachable (no one there yet) is not an error here

    return wait, read


def writer(f: Any) -> Callable[[bytes], None]:
    """``write(frame)`` for pymavlink connection ``f``: the socket itself for ``udpout``
    (its address resolved once), pymavlink's ``write`` for everything else."""
    if not is_udpout(f):
        return f.write
    host, port = f.destination_addr
    address = (socket.gethostbyname(host), port)
    sendto = f.port.sendto

    def write(frame: bytes) -> None:
        try:
            sendto(frame, address)
        except OSError:
            pass  # as pymavlink: a datagram that cannot go out now is lost, like on the air

    return write
