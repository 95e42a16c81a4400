"""MAVLink connections of the ground station: open a URL, hear vehicles, talk to one of them.

A :class:`MavConnection` owns one pymavlink link (UDP out/in or TCP) and one receive thread. The
thread parses every message, remembers which vehicles sent a HEARTBEAT, sends our own GCS
HEARTBEAT at ``ConnectionParams.heartbeat_rate`` (a vehicle behind ``udpin`` only learns where
we are from what we send; PX4 and ArduPilot also use it for their GCS-lost failsafe), and hands
each message to the :class:`VehicleLink` of the system that sent it. A vehicle link is what the
protocol state machines in :mod:`.transfer` talk to: ``send(msg)`` and ``recv(timeout)``, with
every timeout measured on the connection's injectable clock.

URLs are pymavlink's (``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcp:HOST:PORT``,
``tcpin:HOST:PORT``); the MAVSDK spelling with ``://`` is accepted too.

MAVLink 2 signing plugs in with the ``signing`` hook, called with the pymavlink connection
right after it is opened and before anything is sent (for example
``lambda f: f.setup_signing(key, link_id=1)``).

Speed: while nothing is signed, mission-protocol frames are encoded and decoded by
:mod:`.wire` instead of pymavlink, ``udpout`` sockets are read and written directly, and an
upload's in-order item requests are answered in a tight loop of the receive thread
(:mod:`.item_loop`). Signed links and every other message go through pymavlink as before.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

from gcsplan.errors import ParameterError, suggest

from ..clock import Clock, ScaledClock, SystemClock
from . import wire
from .item_loop import ItemPhase
from .mav import mavlink, mavutil
from .results import HeartbeatTimeout
from .sockets import reader as _reader
from .sockets import writer as _writer

__all__ = [
    "SCHEMES",
    "ConnectionParams",
    "Endpoint",
    "MavConnection",
    "VehicleInfo",
    "VehicleLink",
    "parse_url",
]

#: The requests the item loop answers without parsing them.
_REQUESTS = frozenset({"MISSION_REQUEST_INT", "MISSION_REQUEST"})

#: URL schemes a connection may use.
SCHEMES = ("udpout", "udpin", "tcp", "tcpin")

SigningHook = Callable[[Any], None]


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection URL: ``scheme:host:port``."""

    scheme: str
    host: str
    port: int

    @property
    def url(self) -> str:
        """The URL in pymavlink's spelling."""
        return f"{self.scheme}:{self.host}:{self.port}"

    def with_port_offset(self, offset: int) -> Endpoint:
        """The same endpoint ``offset`` ports further (one port per vehicle)."""
        port = self.port + offset
        if not 0 < port < 65536:
            raise ParameterError(
                f"{self.url}: port {port} for vehicle {offset + 1} is out of range"
            )
        return Endpoint(self.scheme, self.host, port)


def parse_url(url: str) -> Endpoint:
    """Parse ``udpout:127.0.0.1:14540`` (or ``udpout://127.0.0.1:14540``).

    Raises
    ------
    ParameterError
        Naming the URL and what is wrong with it.
    """
    text = url.strip()
    scheme, sep, rest = text.partition(":")
    if not sep:
        raise ParameterError(
            f"connection {url!r}: expected SCHEME:HOST:PORT, e.g. udpout:127.0.0.1:14540"
        )
    if scheme not in SCHEMES:
        listed = ", ".join(SCHEMES)
        raise ParameterError(
            f"connection {url!r}: unknown scheme {scheme!r}{suggest(scheme, SCHEMES)}; "
            f"use one of {listed}"
        )
    rest = rest.removeprefix("//")
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise ParameterError(f"connection {url!r}: expected {scheme}:HOST:PORT")
    try:
        port = int(port_text)
    except ValueError:
        raise ParameterError(f"connection {url!r}: port {port_text!r} is not a number") from None
    if not 0 < port < 65536:
        raise ParameterError(f"connection {url!r}: port {port} is out of range 1..65535")
    return Endpoint(scheme, host, port)


@dataclass(frozen=True)
class ConnectionParams:
    """How the ground station shows itself on a link.

    Parameters
    ----------
    source_system : int
        Our MAVLink system id (255, the GCS convention).
    source_component : int
        Our component id (190, MAV_COMP_ID_MISSIONPLANNER).
    heartbeat_rate : float
        GCS HEARTBEAT rate, Hz of the connection's clock; 0 sends none.
    heartbeat_timeout : float
        Seconds to wait for a vehicle's HEARTBEAT before giving up.
    """

    source_system: int = 255
    source_component: int = 190
    heartbeat_rate: float = 1.0
    heartbeat_timeout: float = 5.0

    def __post_init__(self) -> None:
        if not 1 <= self.source_system <= 255:
            raise ParameterError(f"source_system must be in 1..255, got {self.source_system}")
        if not 1 <= self.source_component <= 255:
            raise ParameterError(f"source_component must be in 1..255, got {self.source_component}")
        if not self.heartbeat_rate >= 0:
            raise ParameterError(f"heartbeat_rate must be >= 0 Hz, got {self.heartbeat_rate}")
        if not self.heartbeat_timeout > 0:
            raise ParameterError(f"heartbeat_timeout must be > 0 s, got {self.heartbeat_timeout}")


@dataclass(frozen=True)
class VehicleInfo:
    """What a vehicle's HEARTBEAT said: ids, MAV_AUTOPILOT and MAV_TYPE."""

    sysid: int
    compid: int
    autopilot: int
    mav_type: int


#: The fast codec speaks MAVLink 2 of the common dialect: only when pymavlink does too.
_FAST_CODEC = mavutil.mavlink is mavlink and float(mavlink.WIRE_PROTOCOL_VERSION) == 2.0


def real_seconds(clock: Clock, seconds: float) -> float:
    """Real seconds to block for ``seconds`` of ``clock`` time before looking at the clock again.

    Exact for :class:`SystemClock` and :class:`ScaledClock`; for any other clock (a virtual one
    that a test advances) a short poll, after which the caller reads the clock again.
    """
    if seconds <= 0:
        return 0.0
    if isinstance(clock, SystemClock):
        return seconds
    if isinstance(clock, ScaledClock):
        return seconds / clock.speedup
    return min(seconds, 0.005)


def _is_vehicle_heartbeat(msg: Any) -> bool:
    """Whether a HEARTBEAT comes from something that holds missions (not a GCS, gimbal, ...)."""
    if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
        return False
    return msg.type not in (
        mavlink.MAV_TYPE_GCS,
        mavlink.MAV_TYPE_GIMBAL,
        mavlink.MAV_TYPE_ADSB,
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
    )


class MavConnection:
    """One MAVLink link with a receive thread; use as a context manager or call :meth:`close`.

    Parameters
    ----------
    url : str
        ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcp:HOST:PORT`` or ``tcpin:HOST:PORT``.
    params : ConnectionParams
        Our ids, heartbeat rate and timeout.
    clock : Clock
        Clock of every timeout and of the heartbeat rate.
    signing : callable, optional
        Called with the pymavlink connection before anything is sent (MAVLink 2 signing).
    """

    def __init__(
        self,
        url: str,
        params: ConnectionParams | None = None,
        clock: Clock | None = None,
        signing: SigningHook | None = None,
    ) -> None:
        self.endpoint = parse_url(url)
        self.url = self.endpoint.url
        self.params = params or ConnectionParams()
        self.clock: Clock = clock or SystemClock()
        try:
            self._file = mavutil.mavlink_connection(
                self.url,
                source_system=self.params.source_system,
                source_component=self.params.source_component,
                autoreconnect=False,
                retries=0,
            )
        except OSError as exc:
            raise ParameterError(
                f"connection {url!r}: cannot open: {exc.strerror or exc}"
            ) from None
        if signing is not None:
            signing(self._file)
        self._write = _writer(self._file)
        self._send_lock = threading.Lock()
        self._state = threading.Condition()
        self._vehicles: dict[int, VehicleInfo] = {}
        self._links: dict[int, list[VehicleLink]] = {}
        #: (queue, message types it wants or None for all) per tap.
        self._taps: list[tuple[queue.SimpleQueue[Any], frozenset[str] | None]] = []
        #: Whether a tap wants the mission requests that the item loop answers unparsed.
        self._tap_requests = False
        #: Uploads in their item phase, by the bytes that identify their requests.
        self._phases: dict[bytes, ItemPhase] = {}
        self.sent = 0
        self.received = 0
        self.bad = 0
        #: System ids whose MAVLink 2 frames carry a signature (whether or not we check them).
        self.signed_senders: set[int] = set()
        self.signing = signing is not None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=f"mavlink {self.url}", daemon=True)
        self._thread.start()

    # -- life cycle ---------------------------------------------------------------------------

    def __enter__(self) -> MavConnection:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the receive thread and close the socket (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._file.close()

    @property
    def mavfile(self) -> Any:
        """The underlying pymavlink connection (for signing set-up and tools)."""
        return self._file

    # -- sending ------------------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        """Pack and send one MAVLink message (thread-safe).

        Mission-protocol messages go out through the fast codec of :mod:`.wire` while we do
        not sign; everything else, and everything once signing is on, through pymavlink. Both
        share pymavlink's sequence number, so the frames stay numbered in order.
        """
        with self._send_lock:
            mav = self._file.mav
            if _FAST_CODEC and not mav.signing.sign_outgoing and mav.send_callback is None:
                frame = wire.encode(msg, mav.seq, mav.srcSystem, mav.srcComponent)
                if frame is not None:
                    self._write(frame)
                    mav.seq = (mav.seq + 1) % 256
                    mav.total_packets_sent += 1
                    mav.total_bytes_sent += len(frame)
                    self.sent += 1
                    return
            mav.send(msg)
            self.sent += 1

    def _send_heartbeat(self) -> None:
        self.send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS,
                mavlink.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
                3,
            )
        )

    # -- receiving ----------------------------------------------------------------------------

    def _loop(self) -> None:
        rate = self.params.heartbeat_rate
        period = 1.0 / rate if rate > 0 else None
        clock = self.clock
        next_beat = clock.monotonic()
        stop = self._stop
        wait_readable, read = _reader(self._file)
        parse, dispatch = self._parse, self._dispatch
        phases = self._phases
        while not stop.is_set():
            wait = 0.05
            if period is not None:
                now = clock.monotonic()
                if now >= next_beat:
                    try:
                        self._send_heartbeat()
                    except OSError:
                        pass
                    next_beat = now + period
                wait = min(wait, max(real_seconds(clock, next_beat - now), 0.001))
            # Wait first, then read once: one wake-up and one read per datagram (a read that
            # finds nothing would cost a failed system call and an exception each time).
            # Raw bytes and our parser, not recv_msg(): its per-message bookkeeping is not
            # needed here and costs as much as the parsing.
            try:
                if not wait_readable(wait):
                    continue
                data = read()
            except (OSError, ValueError):
                if stop.is_set():
                    return
                continue
            if not data:
                continue
            # A tap that wants mission requests must see each of them: none skip the parser.
            if phases and not self._tap_requests:
                phase = phases.get(data[5:10])
                if phase is not None and phase.wants(data):
                    mav = self._file.mav
                    if not (mav.signing.sign_outgoing or mav.signing.secret_key is not None):
                        rest, answered = phase.serve(
                            data, wait_readable, read, self._write, mav, self._send_lock
                        )
                        self.sent += answered
                        self.received += answered
                        if rest is None:
                            continue
                        data = rest
            for msg in parse(data):
                dispatch(msg)

    def _parse(self, data: bytes) -> list[Any]:
        """The messages in received bytes: mission-protocol frames by the fast codec while
        nothing is signed and pymavlink's parser holds no partial frame, the rest by pymavlink
        (which checks signatures and knows the whole dialect)."""
        mav = self._file.mav
        msgs: list[Any] = []
        start = 0
        if (
            _FAST_CODEC
            and mav.signing.secret_key is None
            and mav.callback is None
            and mav.buf_len() == 0
        ):
            msgs, start = wire.decode_frames(data)
            if start == len(data):
                return msgs
            data = data[start:]
        try:
            msgs.extend(mav.parse_buffer(data) or ())
        except Exception:  # a malformed frame the parser could not skip
            self.bad += 1
        return msgs

    def _dispatch(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.bad += 1
            return
        self.received += 1
        own_sys, own_comp = self.params.source_system, self.params.source_component
        # Messages addressed to another ground station on a shared link are not ours.
        if getattr(msg, "target_system", 0) not in (0, own_sys):
            return
        if getattr(msg, "target_component", 0) not in (0, own_comp):
            return
        sysid = msg.get_srcSystem()
        buf = getattr(msg, "_msgbuf", None)
        if buf and buf[0] == 0xFD and buf[2] & 0x01:  # MAVLINK_IFLAG_SIGNED
            self.signed_senders.add(sysid)
        if kind == "HEARTBEAT" and _is_vehicle_heartbeat(msg):
            with self._state:
                if sysid not in self._vehicles:
                    self._vehicles[sysid] = VehicleInfo(
                        sysid, msg.get_srcComponent(), msg.autopilot, msg.type
                    )
                    self._state.notify_all()
        for link in self._links.get(sysid, ()):
            link._deliver(msg)
        for q, kinds in self._taps:
            if kinds is None or kind in kinds:
                q.put(msg)

    # -- vehicles -----------------------------------------------------------------------------

    @property
    def vehicles(self) -> dict[int, VehicleInfo]:
        """Vehicles heard so far, by system id."""
        with self._state:
            return dict(self._vehicles)

    def wait_vehicle(self, sysid: int | None = None, timeout: float | None = None) -> VehicleInfo:
        """Wait for a vehicle HEARTBEAT (from ``sysid``, or from any vehicle).

        Raises
        ------
        HeartbeatTimeout
            Naming this connection's URL, after ``timeout`` seconds of the clock (default
            ``params.heartbeat_timeout``).
        """
        limit = self.params.heartbeat_timeout if timeout is None else timeout
        deadline = self.clock.monotonic() + limit
        with self._state:
            while True:
                if sysid is None and self._vehicles:
                    return next(iter(self._vehicles.values()))
                if sysid is not None and sysid in self._vehicles:
                    return self._vehicles[sysid]
                remaining = deadline - self.clock.monotonic()
                if remaining <= 0:
                    raise HeartbeatTimeout(self.url, limit, sysid, self._silence_hint(sysid))
                self._state.wait(real_seconds(self.clock, remaining))

    def signing_hint(self, sysid: int | None) -> str:
        """A hint to append to an error when we do not sign and ``sysid`` signs its frames
        (it may refuse what we send), else ""."""
        if self.signing or sysid is None or sysid not in self.signed_senders:
            return ""
        return (
            " (the vehicle signs its messages and may refuse unsigned ones: give the fleet's "
            "key with --signing-key)"
        )

    def _silence_hint(self, sysid: int | None) -> str:
        """Why a vehicle may be silent, when what we saw suggests it."""
        if self.signing:
            return ""
        if hint := self.signing_hint(sysid):
            return hint
        if self.received == 0:
            return (
                " and nothing else was heard (check the address and port; a vehicle with a "
                "signing key ignores unsigned ground stations: --signing-key)"
            )
        return ""

    def vehicle(self, sysid: int, compid: int = 1, label: str | None = None) -> VehicleLink:
        """A link to one vehicle on this connection (messages from ``sysid`` only)."""
        return VehicleLink(self, sysid, compid, label or f"sysid {sysid} at {self.url}")

    def _subscribe(self, link: VehicleLink) -> None:
        with self._state:
            self._links.setdefault(link.target_system, []).append(link)

    def _unsubscribe(self, link: VehicleLink) -> None:
        with self._state:
            subs = self._links.get(link.target_system, [])
            if link in subs:
                subs.remove(link)

    def tap(self, kinds: Collection[str] | None = None) -> queue.SimpleQueue[Any]:
        """A queue that receives every message for us from any system, or only those whose
        type (``msg.get_type()``, e.g. "GLOBAL_POSITION_INT") is in ``kinds`` (for tools and
        tests). A tap without mission requests in ``kinds`` leaves uploads their fast item
        loop (:mod:`.item_loop`), whose answered requests are never parsed."""
        q: queue.SimpleQueue[Any] = queue.SimpleQueue()
        wanted = None if kinds is None else frozenset(kinds)
        with self._state:
            self._taps.append((q, wanted))
            if wanted is None or wanted & _REQUESTS:
                self._tap_requests = True
        return q


class VehicleLink:
    """The messages of one vehicle on a :class:`MavConnection`, and a way to answer it.

    Attributes
    ----------
    name : str
        How errors name the vehicle ("uav 3 (sysid 3 at udpout:127.0.0.1:14542)").
    target_system, target_component : int
        The vehicle's ids, used as targets of what we send.
    clock : Clock
        The connection's clock.
    transfer_lock : threading.Lock
        Held by a mission operation for its whole exchange: one transfer per vehicle at a time.
    """

    def __init__(self, connection: MavConnection, sysid: int, compid: int, name: str) -> None:
        self.connection = connection
        self.target_system = sysid
        self.target_component = compid
        self.name = name
        self.clock = connection.clock
        self.transfer_lock = threading.Lock()
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._handler: Callable[[Any], None] | None = None
        connection._subscribe(self)

    def _deliver(self, msg: Any) -> None:
        """Called by the receive thread for each message from this vehicle."""
        handler = self._handler
        if handler is not None:
            handler(msg)
        else:
            self._queue.put(msg)

    def exchange(self, machine: Any) -> Any:
        """Run a protocol state machine to its end; raise its error if it failed.

        Messages are fed to the machine on the receive thread as they arrive, and answers go out
        from there, so an item round trip costs no thread switch on our side; this thread only
        wakes for the machine's timeouts (on the connection's clock) and for the end.

        An upload (a machine with ``on_answered``) has its in-order item requests answered
        by the receive thread's tight loop (:class:`~.item_loop.ItemPhase`), which tells the
        machine what it answered at the end of each run; only while nothing is signed.
        """
        clock = self.clock
        lock = threading.Lock()
        ended = threading.Event()
        failure: list[BaseException] = []
        connection = self.connection
        own = (connection.params.source_system, connection.params.source_component)
        phase: ItemPhase | None = None

        def sends(out: list[Any]) -> None:
            for m in out:
                connection.send(m)
            if machine.done:
                ended.set()
            if phase is not None:
                phase.sync(machine)

        def on_message(msg: Any) -> None:
            with lock:
                if machine.done or failure:
                    return
                try:
                    sends(machine.on_message(msg, clock.monotonic()))
                except BaseException as exc:  # a bug must reach the caller, not kill the thread
                    failure.append(exc)
                    ended.set()

        def on_answered(first: int, last: int) -> None:  # receive thread, lock held
            if machine.done or failure:
                return
            try:
                sends(machine.on_answered(first, last, clock.monotonic()))
            except BaseException as exc:
                failure.append(exc)
                ended.set()

        if getattr(machine, "on_answered", None) is not None and _FAST_CODEC:
            if not connection.signing:
                phase = ItemPhase(machine, own, lock, on_answered)

        self.drain()
        with lock:
            self._handler = on_message
            if phase is not None:
                phase.install(connection._phases)
            sends(machine.start(clock.monotonic()))
        try:
            while not ended.is_set():
                with lock:
                    now = clock.monotonic()
                    wait = machine.deadline - now
                    if wait <= 0 and not machine.done:
                        sends(machine.on_timeout(now))
                        continue
                ended.wait(real_seconds(clock, max(wait, 0.0)))
        finally:
            with lock:
                self._handler = None
                if phase is not None:
                    phase.withdraw()
        if failure:
            raise failure[0]
        if machine.error is not None:
            raise machine.error
        return machine

    def send(self, msg: Any) -> None:
        """Send one message (already addressed to this vehicle)."""
        self.connection.send(msg)

    def recv(self, timeout: float) -> Any | None:
        """The next message from this vehicle, or None after ``timeout`` seconds of the clock."""
        try:
            return self._queue.get_nowait()
        except queue.Empty:
            pass
        clock = self.clock
        deadline = clock.monotonic() + timeout
        while True:
            remaining = deadline - clock.monotonic()
            if remaining <= 0:
                return None
            try:
                return self._queue.get(timeout=real_seconds(clock, remaining))
            except queue.Empty:
                continue

    def drain(self) -> int:
        """Drop messages already queued (stale answers of an earlier exchange); return how many."""
        n = 0
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                return n
            n += 1

    def close(self) -> None:
        """Stop receiving this vehicle's messages."""
        self.connection._unsubscribe(self)
