"""MAVLink 2 message signing: key files, timestamps, and a receive check stricter than pymavlink's.

After mavlink.io (guide, "Message signing"): a signed packet carries 13 more bytes, a link id
(8 bits), a timestamp (48 bits, 10 µs units since 2015-01-01 00:00 UTC) and a signature (the
first 48 bits of SHA-256 over secret key + header + payload + CRC + link id + timestamp). The
secret key is 32 bytes. Per stream, i.e. per (link id, system id, component id), the timestamp
must increase; a stream not seen before is accepted when its timestamp is at most one minute
behind the receiver's own.

Keys live in files (:mod:`.signing_keys`: 64 hex digits and a newline, mode 0600); the
``GCSPLAN_SIGNING_KEY`` environment variable names such a file.

What pymavlink (``MAVLink.check_signature``) checks, and what :class:`Signer` adds
    pymavlink verifies the signature and the per-stream timestamp order, but

    - it records a stream's timestamp *before* verifying the signature: one forged packet with
      a far-future timestamp (any key) makes every genuine packet of that stream look replayed.
      :class:`Signer` verifies first and records only verified timestamps;
    - its outgoing timestamp starts at the wall time of ``setup_signing`` and then grows by one
      per packet, so after an hour a ground station signs an hour in the past and a vehicle that
      rebooted (every stream new to it) refuses it as stale. :class:`Signer` signs with
      ``max(last + 1, wall clock)``;
    - ``allow_unsigned_callback`` is also asked about packets whose signature *failed*, so a
      permissive callback lets wrong-key packets in. A vehicle here accepts only verified
      packets (and the unsigned message types named in ``allow_unsigned``, none by default);
    - its rejections are one anonymous "Invalid signature". :class:`Signer` says why (unsigned,
      bad signature, replayed, stale) so a vehicle logs "rejected COMMAND_LONG from 255/190:
      replayed ...".

    Replays across links: the link id is inside the signed bytes, so a packet captured on one
    link cannot be relabelled; replayed into another parser it is a new stream and is accepted
    only if less than ``new_stream_window`` seconds old, and a command replayed to another
    vehicle of the fleet still names its original target system, which the others drop. The
    residual risk is a packet younger than the window replayed to a vehicle that has just
    rebooted (its stream table is empty); shorten the window where clocks are good.

Timestamps use the wall clock (``Clock.time()``, real by default) even on a fast-forwarded
simulated vehicle: signing is about real time on the link, and a ground station on real time must
agree with a vehicle running at 20 times real time.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from gcsplan.errors import ParameterError

from ..clock import Clock, SystemClock
from .mav import mavlink
from .signing_keys import (
    KEY_BYTES,
    KEY_ENV,
    check_key,
    generate_key,
    key_fingerprint,
    read_key,
    resolve_key,
    write_key,
)

__all__ = [
    "KEY_BYTES",
    "KEY_ENV",
    "MAVLINK_EPOCH",
    "Signer",
    "SigningParams",
    "connection_signing",
    "enable_vehicle_signing",
    "generate_key",
    "key_fingerprint",
    "read_key",
    "resolve_key",
    "setup_vehicle_signing",
    "signing_timestamp",
    "write_key",
]

#: POSIX time of 2015-01-01 00:00:00 UTC, the origin of signing timestamps.
MAVLINK_EPOCH = 1_420_070_400
_UNITS = 100_000  # timestamp units (10 µs) per second
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_MAX_VERDICTS = 256


def signing_timestamp(posix_seconds: float) -> int:
    """Signing timestamp (10 µs units since 2015-01-01 UTC) of a POSIX time, 48 bits."""
    return max(0, int((posix_seconds - MAVLINK_EPOCH) * _UNITS)) & 0xFFFF_FFFF_FFFF


@dataclass(frozen=True)
class SigningParams:
    """Signing on one MAVLink endpoint.

    Parameters
    ----------
    key : bytes
        The 32-byte secret (not shown by ``repr``).
    link_id : int
        Link id written into our signatures (0..255); one per connection of a system.
    new_stream_window : float
        Oldest first timestamp a new stream may have, seconds behind our own (spec: 60).
    allow_unsigned : frozenset of str
        Message types accepted unsigned (e.g. ``{"RADIO_STATUS"}`` from a radio); none by
        default. A packet whose signature fails is never accepted.
    """

    key: bytes = field(repr=False)
    link_id: int = 0
    new_stream_window: float = 60.0
    allow_unsigned: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        check_key(bytes(self.key), "signing key")
        if not (isinstance(self.link_id, int) and 0 <= self.link_id <= 255):
            raise ParameterError(f"signing link_id: expected 0..255, got {self.link_id!r}")
        if not self.new_stream_window >= 0:
            raise ParameterError(
                f"signing new_stream_window: expected seconds >= 0, got {self.new_stream_window!r}"
            )

    def with_link_id(self, link_id: int) -> SigningParams:
        """The same key and rules on another link id."""
        return SigningParams(self.key, link_id, self.new_stream_window, self.allow_unsigned)


class _ClockedSigning(mavlink.MAVLinkSigning):
    """pymavlink's signing state whose outgoing timestamp never falls behind the wall clock."""

    def __init__(self, clock: Clock) -> None:
        super().__init__()
        self._clock = clock

    @property
    def timestamp(self) -> int:
        return max(self._stored, signing_timestamp(self._clock.time()))

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._stored = int(value)

    _stored = 0


class Signer:
    """Signs what one MAVLink parser sends and checks what it receives (see module docstring).

    Parameters
    ----------
    params : SigningParams
        Key, link id and rules.
    clock : Clock, optional
        Wall clock of the timestamps (real time by default).

    Attributes
    ----------
    counts : dict of str to int
        Received packets by verdict: ``"ok"``, ``"unsigned"``, ``"bad signature"``,
        ``"replayed"``, ``"stale"``.
    """

    def __init__(self, params: SigningParams, clock: Clock | None = None) -> None:
        self.params = params
        self.clock: Clock = clock or SystemClock()
        self.counts: dict[str, int] = dict.fromkeys(
            ("ok", "unsigned", "bad signature", "replayed", "stale"), 0
        )
        self._verdicts: OrderedDict[int, str] = OrderedDict()
        self._mav: Any = None
        self._failed = False

    @property
    def rejected(self) -> int:
        """Received packets refused so far."""
        return sum(n for k, n in self.counts.items() if k != "ok")

    def install(self, mav: Any, strict: bool) -> Signer:
        """Take over signing of pymavlink parser ``mav`` (a ``MAVLink`` object); returns self.

        ``strict``: pymavlink itself drops every packet that is not verified (it becomes
        BAD_DATA; for ground links that have no filter). Otherwise pymavlink lets everything
        through and :meth:`inbound_filter` must reject (a vehicle, which logs why).
        """
        state = _ClockedSigning(self.clock)
        state.secret_key = bytes(self.params.key)
        state.link_id = self.params.link_id
        state.sign_outgoing = True
        state.timestamp = signing_timestamp(self.clock.time())
        allowed = {mavlink.mavlink_map[i].msgname: i for i in mavlink.mavlink_map}
        ids = {allowed[n] for n in self.params.allow_unsigned if n in allowed}
        if not strict:
            state.allow_unsigned_callback = lambda m, msg_id: True
        elif ids:
            state.allow_unsigned_callback = lambda m, msg_id: self._unsigned_ok(msg_id, ids)
        mav.signing = state
        mav.check_signature = self._check  # instance attribute: decode() calls it
        self._mav = mav
        return self

    def _unsigned_ok(self, msg_id: int, ids: set[int]) -> bool:
        # pymavlink also asks about packets whose signature just failed: never let those in.
        failed, self._failed = self._failed, False
        return msg_id in ids and not failed

    def _check(self, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        """Replacement of ``MAVLink.check_signature``: signature first, then timestamp."""
        link_id = msgbuf[-13]
        tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        stamp = tlow | (thigh << 32)
        expected = hashlib.sha256(bytes(self.params.key) + bytes(msgbuf[:-6])).digest()[:6]
        state = self._mav.signing
        key = (link_id, src_system, src_component)
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            verdict = "bad signature"
        elif key in state.stream_timestamps and stamp <= state.stream_timestamps[key]:
            verdict = "replayed"
        elif (
            key not in state.stream_timestamps
            and stamp + self.params.new_stream_window * _UNITS < state.timestamp
        ):
            verdict = "stale"
        else:
            verdict = "ok"
            state.stream_timestamps[key] = stamp
            state.timestamp = max(state.timestamp, stamp)
        self.counts[verdict] += 1
        self._failed = verdict != "ok"
        if verdict != "ok":
            self._verdicts[id(msgbuf)] = _describe(verdict, link_id, stamp, state, key)
            while len(self._verdicts) > _MAX_VERDICTS:
                self._verdicts.popitem(last=False)
        return verdict == "ok"

    def inbound_filter(self, msg: Any) -> str | None:
        """Why a parsed message must be refused, or None (for ``Vehicle.inbound_filters``)."""
        if msg.get_signed():
            return None
        if not msg.get_header().incompat_flags & _SIGNED:
            if msg.get_type() in self.params.allow_unsigned:
                return None
            self.counts["unsigned"] += 1
            return "unsigned (this vehicle requires MAVLink 2 signing)"
        return self._verdicts.pop(id(msg.get_msgbuf()), "bad signature")


def _describe(verdict: str, link_id: int, stamp: int, state: Any, key: tuple[int, int, int]) -> str:
    if verdict == "bad signature":
        return f"bad signature on link {link_id} (signed with another key, or corrupted)"
    if verdict == "replayed":
        last = state.stream_timestamps[key]
        return (
            f"replayed or reordered on link {link_id}: timestamp {stamp} is not after "
            f"{last} ({(last - stamp) / _UNITS:.3f} s older than the last accepted)"
        )
    age = (state.timestamp - stamp) / _UNITS
    return f"stale timestamp on new link {link_id}: {age:.1f} s old"


def connection_signing(params: SigningParams, clock: Clock | None = None) -> Callable[[Any], None]:
    """The ``signing`` hook of :class:`~.connection.MavConnection` for ``params``.

    The hook installs a strict :class:`Signer` on the pymavlink connection (kept as its
    ``gcsplan_signer`` attribute, for counts in error messages).
    """

    def hook(mavfile: Any) -> None:
        mavfile.gcsplan_signer = Signer(params, clock).install(mavfile.mav, strict=True)

    return hook


def enable_vehicle_signing(
    vehicle: Any, params: SigningParams, clock: Clock | None = None
) -> Signer:
    """Sign everything a simulated vehicle sends and refuse what is not verified.

    ``vehicle`` is a :class:`~mission_export.autopilot.peer.MavPeer`: the signer takes over
    ``vehicle.mav`` and puts its filter first in ``vehicle.inbound_filters``, so a refused
    message is logged as "rejected TYPE from s/c: reason" and nothing it asks for happens.
    """
    signer = Signer(params, clock).install(vehicle.mav, strict=False)
    vehicle.inbound_filters.insert(0, signer.inbound_filter)
    vehicle.signer = signer
    vehicle.log.info("signing on: link id %d, key %s", params.link_id, key_fingerprint(params.key))
    return signer


def _disable_vehicle_signing(vehicle: Any) -> None:
    signer = getattr(vehicle, "signer", None)
    if signer is None:
        return
    if signer.inbound_filter in vehicle.inbound_filters:
        vehicle.inbound_filters.remove(signer.inbound_filter)
    vehicle.mav.signing = mavlink.MAVLinkSigning()
    vehicle.mav.__dict__.pop("check_signature", None)  # pymavlink's own again
    vehicle.signer = None


def setup_vehicle_signing(vehicle: Any, msg: Any) -> str | None:
    """A simulated vehicle's handling of SETUP_SIGNING (common.xml): the 32-byte
    ``secret_key`` becomes its key (all zeros: signing off), its outgoing timestamps start no
    earlier than ``initial_timestamp``; returns what it did, or None if the message was for
    another system. On a vehicle that signs, the message got here only if it verified with
    the old key (its inbound filter refuses the rest); one that does not sign takes it from
    anyone, as over the trusted link (USB) the autopilots expect it on."""
    if int(msg.target_system) not in (0, vehicle.sysid):
        return None
    key = bytes(msg.secret_key)
    old = getattr(vehicle, "signer", None)
    link_id = old.params.link_id if old is not None else 0
    _disable_vehicle_signing(vehicle)
    if not any(key):
        vehicle.log.info("signing off (SETUP_SIGNING with an all-zero key)")
        return "signing off"
    enable_vehicle_signing(vehicle, SigningParams(key=key, link_id=link_id))
    state = vehicle.mav.signing
    state.timestamp = max(state.timestamp, int(msg.initial_timestamp))
    return f"signing key {key_fingerprint(key)} installed"
