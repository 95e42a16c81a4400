"""MAVLink 2 signing: key files, timestamps, and the receive check against the spec's formula."""

from __future__ import annotations

import hashlib
import itertools
import os
import re
import stat
import struct
from datetime import UTC, datetime
from typing import Any

import numpy as np
import pytest

from gcsplan.errors import FormatError, ParameterError
from mission_export.clock import VirtualClock
from mission_export.link.mav import mavlink as M
from mission_export.link.signing import (
    KEY_ENV,
    MAVLINK_EPOCH,
    Signer,
    SigningParams,
    generate_key,
    read_key,
    resolve_key,
    signing_timestamp,
    write_key,
)

KEY = bytes(range(1, 33))
OTHER = bytes(range(101, 133))


class _Sink:
    def __init__(self) -> None:
        self.out: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.out.append(bytes(buf))


def sender(key: bytes, link_id: int = 1, clock: Any = None, sysid: int = 255) -> Any:
    """A MAVLink encoder signing with our Signer; its packets land in ``.file.out``."""
    mav = M.MAVLink(_Sink(), srcSystem=sysid, srcComponent=190)
    Signer(SigningParams(key, link_id), clock).install(mav, strict=True)
    return mav


def receiver(key: bytes, strict: bool = False, clock: Any = None, **kw: Any) -> tuple[Any, Signer]:
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    return mav, Signer(SigningParams(key, 0, **kw), clock).install(mav, strict=strict)


def command(mav: Any, cmd: int = M.MAV_CMD_COMPONENT_ARM_DISARM) -> bytes:
    mav.send(M.MAVLink_command_long_message(1, 1, cmd, 0, 1, 0, 0, 0, 0, 0, 0))
    return mav.file.out[-1]


def parse(mav: Any, signer: Signer, data: bytes) -> list[tuple[str, str | None]]:
    """(type, our filter's reason) of each message in a datagram."""
    out = []
    for m in mav.parse_buffer(data) or []:
        reason = getattr(m, "reason", None) if m.get_type() == "BAD_DATA" else None
        out.append((m.get_type(), reason or (None if reason else signer.inbound_filter(m))))
    return out


# ------------------------------------------------------------------ key files
def test_keygen_writes_hex_key_0600(tmp_path: Any) -> None:
    """A written key file is 64 lowercase hex digits + LF, mode 0600, and reads back."""
    path = write_key(tmp_path / "fleet.key")
    text = path.read_text()
    assert re.fullmatch(r"[0-9a-f]{64}\n", text)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert read_key(path) == bytes.fromhex(text.strip())
    assert not [p for p in tmp_path.iterdir() if p.name != "fleet.key"]  # no temporary left


def test_keygen_refuses_overwrite_without_force(tmp_path: Any) -> None:
    """An existing file is kept unless force; with force it is replaced by a new key."""
    path = write_key(tmp_path / "k")
    before = path.read_bytes()
    with pytest.raises(ParameterError, match=r"k: exists; refusing"):
        write_key(path)
    assert path.read_bytes() == before
    write_key(path, force=True)
    assert path.read_bytes() != before and stat.S_IMODE(path.stat().st_mode) == 0o600


def test_generated_keys_differ() -> None:
    """Fresh keys are 32 bytes and distinct."""
    keys = {generate_key() for _ in range(50)}
    assert len(keys) == 50 and all(len(k) == 32 for k in keys)


@pytest.mark.parametrize(
    ("content", "mode", "pattern"),
    [
        ("ab" * 31 + "\n", 0o600, "64 hexadecimal"),
        ("zz" * 32 + "\n", 0o600, "64 hexadecimal"),
        ("ab" * 32 + "\r\n", 0o600, "64 hexadecimal"),
        ("ab" * 32 + "\nab\n", 0o600, "64 hexadecimal"),
        ("00" * 32 + "\n", 0o600, "all-zero"),
        ("ab" * 32 + "\n", 0o644, "chmod 600"),
        ("ab" * 32 + "\n", 0o620, "chmod 600"),
    ],
)
def test_bad_key_files(tmp_path: Any, content: str, mode: int, pattern: str) -> None:
    """Malformed or exposed key files are refused with a one-line error naming the file."""
    path = tmp_path / "bad.key"
    path.write_text(content)
    os.chmod(path, mode)
    with pytest.raises((FormatError, ParameterError), match=pattern) as err:
        read_key(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_missing_key_file(tmp_path: Any) -> None:
    """A missing file is a FormatError naming it."""
    with pytest.raises(FormatError, match=r"nope\.key: cannot read"):
        read_key(tmp_path / "nope.key")


def test_resolve_key_argument_then_environment(tmp_path: Any) -> None:
    """--signing-key wins over the environment; the variable names a file; empty is none."""
    a, b = write_key(tmp_path / "a"), write_key(tmp_path / "b")
    assert resolve_key(a, {KEY_ENV: str(b)}) == read_key(a)
    assert resolve_key(None, {KEY_ENV: str(b)}) == read_key(b)
    assert resolve_key(None, {KEY_ENV: ""}) is None
    assert resolve_key(None, {}) is None
    with pytest.raises(FormatError, match=r"\$GCSPLAN_SIGNING_KEY: .*missing"):
        resolve_key(None, {KEY_ENV: str(tmp_path / "missing")})


def test_signing_params_checks() -> None:
    """Key length, the all-zero key and the link id range are checked; repr hides the key."""
    with pytest.raises(ParameterError, match="32 bytes"):
        SigningParams(b"short")
    with pytest.raises(ParameterError, match="all-zero"):
        SigningParams(bytes(32))
    with pytest.raises(ParameterError, match="link_id"):
        SigningParams(KEY, 256)
    assert KEY.hex() not in repr(SigningParams(KEY)) and str(KEY) not in repr(SigningParams(KEY))


# ------------------------------------------------------------------ timestamps
def test_timestamp_units_and_epoch() -> None:
    """10 µs units since 2015-01-01 00:00 UTC (computed here from the calendar)."""
    epoch = datetime(2015, 1, 1, tzinfo=UTC).timestamp()
    assert epoch == MAVLINK_EPOCH
    assert signing_timestamp(epoch) == 0
    assert signing_timestamp(epoch + 1.5) == 150_000
    when = datetime(2025, 6, 1, 10, 0, 0, tzinfo=UTC).timestamp()
    assert signing_timestamp(when) == round((when - epoch) * 1e5)


def test_outgoing_timestamps_follow_wall_clock_and_increase() -> None:
    """Each packet's timestamp is >= the wall clock and > the previous one, even after idling."""
    clock = VirtualClock(epoch=1_750_000_000.0)
    mav = sender(KEY, clock=clock)
    stamps = []
    for _ in range(5):
        stamps.append(_stamp(command(mav)))
    clock.advance(3600.0)  # an hour of silence: the next packet carries the current time
    stamps.append(_stamp(command(mav)))
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert stamps[0] >= signing_timestamp(1_750_000_000.0)
    assert stamps[-1] >= signing_timestamp(clock.time())


def _stamp(pkt: bytes) -> int:
    low, high = struct.unpack("<IH", pkt[-12:-6])
    return low | high << 32


# ------------------------------------------------------------------ wire format
@pytest.mark.parametrize("seed", range(8))
def test_signature_is_the_spec_formula_and_stock_pymavlink_accepts_it(seed: int) -> None:
    """sha256(key + packet up to the timestamp)[:6] (mavlink.io) signs our packets, which a
    stock pymavlink parser with the same key accepts; with another key it refuses them."""
    rng = np.random.default_rng(seed)
    key = rng.bytes(32)
    link = int(rng.integers(0, 256))
    mav = sender(key, link)
    stock = M.MAVLink(None)
    stock.signing.secret_key = key
    wrong = M.MAVLink(None)
    wrong.signing.secret_key = rng.bytes(32)
    wrong.robust_parsing = True
    for _ in range(5):
        pkt = command(mav, int(rng.integers(0, 500)))
        assert pkt[2] & M.MAVLINK_IFLAG_SIGNED and pkt[-13] == link
        assert hashlib.sha256(key + pkt[:-6]).digest()[:6] == pkt[-6:]
        assert stock.parse_buffer(pkt)[0].get_signed()
        assert wrong.parse_buffer(pkt)[0].get_type() == "BAD_DATA"


def test_stock_pymavlink_packets_verify_with_ours() -> None:
    """Packets signed by pymavlink's own setup (another implementation of signing) pass."""
    stock = M.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    stock.signing.secret_key = KEY
    stock.signing.sign_outgoing = True
    stock.signing.link_id = 3
    stock.signing.timestamp = signing_timestamp(datetime.now(UTC).timestamp())
    mav, signer = receiver(KEY)
    assert parse(mav, signer, command(stock)) == [("COMMAND_LONG", None)]
    assert signer.counts["ok"] == 1


# ------------------------------------------------------------------ receive verdicts
def test_unsigned_wrong_key_replayed_and_stale_are_refused_with_reasons() -> None:
    """Each refusal names its cause; a genuine packet still passes afterwards."""
    mav, signer = receiver(KEY)
    good = sender(KEY)
    first = command(good)
    assert parse(mav, signer, first) == [("COMMAND_LONG", None)]
    plain = M.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    [(_, why)] = parse(mav, signer, command(plain))
    assert why is not None and why.startswith("unsigned")
    [(_, why)] = parse(mav, signer, command(sender(OTHER)))
    assert why is not None and why.startswith("bad signature")
    [(_, why)] = parse(mav, signer, first)  # the same bytes again
    assert why is not None and why.startswith("replayed")
    old = VirtualClock(epoch=datetime.now(UTC).timestamp() - 120.0)
    [(_, why)] = parse(mav, signer, command(sender(KEY, link_id=9, clock=old)))
    assert why is not None and why.startswith("stale")
    assert parse(mav, signer, command(good)) == [("COMMAND_LONG", None)]
    assert signer.counts == {
        "ok": 2,
        "unsigned": 1,
        "bad signature": 1,
        "replayed": 1,
        "stale": 1,
    }


def test_forged_future_timestamp_does_not_lock_out_the_genuine_stream() -> None:
    """A wrong-key packet with a far-future timestamp on the genuine stream's link is refused
    and leaves the stream as it was (pymavlink itself records the timestamp before checking)."""
    mav, signer = receiver(KEY)
    good = sender(KEY, link_id=1)
    assert parse(mav, signer, command(good)) == [("COMMAND_LONG", None)]
    future = VirtualClock(epoch=datetime.now(UTC).timestamp() + 10 * 86400)
    [(_, why)] = parse(mav, signer, command(sender(OTHER, link_id=1, clock=future)))
    assert why is not None and why.startswith("bad signature")
    for _ in range(3):
        assert parse(mav, signer, command(good)) == [("COMMAND_LONG", None)]


@pytest.mark.parametrize("seed", range(10))
def test_any_flipped_bit_is_refused(seed: int) -> None:
    """Flipping one bit anywhere in a signed packet never yields an accepted message."""
    rng = np.random.default_rng(seed)
    mav, signer = receiver(KEY)
    pkt = bytearray(command(sender(KEY)))
    i = int(rng.integers(0, len(pkt)))
    pkt[i] ^= 1 << int(rng.integers(0, 8))
    for kind, why in parse(mav, signer, bytes(pkt)):
        assert kind == "BAD_DATA" or why is not None


def test_strict_mode_drops_in_pymavlink_and_allow_unsigned_is_narrow() -> None:
    """Strict (ground links): refused packets never become messages; a type allowed unsigned
    passes unsigned but not with a failed signature."""
    mav, _ = receiver(KEY, strict=True, allow_unsigned=frozenset({"RADIO_STATUS"}))
    plain = M.MAVLink(_Sink(), srcSystem=3, srcComponent=68)
    plain.send(M.MAVLink_radio_status_message(200, 190, 90, 5, 5, 0, 0))
    assert mav.parse_buffer(plain.file.out[-1])[0].get_type() == "RADIO_STATUS"
    assert mav.parse_buffer(command(plain))[0].get_type() == "BAD_DATA"
    forged = sender(OTHER, sysid=3)
    forged.send(M.MAVLink_radio_status_message(200, 190, 90, 5, 5, 0, 0))
    assert mav.parse_buffer(forged.file.out[-1])[0].get_type() == "BAD_DATA"
    assert mav.parse_buffer(command(sender(KEY)))[0].get_type() == "COMMAND_LONG"
