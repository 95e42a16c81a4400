"""Install a MAVLink 2 signing key on vehicles (SETUP_SIGNING), and prove it took.

SETUP_SIGNING (common.xml) carries the target, the 32-byte secret key and an initial timestamp;
the vehicle does not answer it. So each vehicle is sent the message (signed with the old key if
it already signs, else unsigned) and then listened to on a second connection that accepts only
messages signed with the *new* key: a HEARTBEAT heard there shows that the vehicle signs with
it. Not heard within ``verify_timeout``, the message is sent again, up to ``attempts`` times.

Autopilots take SETUP_SIGNING only where they trust the link: PX4 on USB by default
(``MAV_SIGN_CFG``), ArduPilot from a link that is unsigned or signed with the current key. Send it
over that link; the key file is then used on every other link (``--signing-key``).
"""

from __future__ import annotations

from dataclasses import dataclass

from gcsplan.errors import GcsplanError, ParameterError

from ..clock import Clock, SystemClock
from .connection import ConnectionParams, MavConnection
from .mav import mavlink
from .signing import SigningParams, connection_signing, key_fingerprint, signing_timestamp
from .signing_keys import check_key

__all__ = ["KeyInstall", "KeyInstallParams", "install_key"]


@dataclass(frozen=True)
class KeyInstallParams:
    """How a key is installed.

    Parameters
    ----------
    heartbeat_timeout : float
        Seconds to wait for the vehicle's first HEARTBEAT on the old link.
    verify_timeout : float
        Seconds to wait, after each SETUP_SIGNING, for a HEARTBEAT signed with the new key.
    attempts : int
        SETUP_SIGNING messages sent at most.
    link_id : int
        Link id of our signatures (0..255).
    """

    heartbeat_timeout: float = 5.0
    verify_timeout: float = 3.0
    attempts: int = 3
    link_id: int = 1

    def __post_init__(self) -> None:
        for name in ("heartbeat_timeout", "verify_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0):
                raise ParameterError(f"key install {name}: expected seconds > 0, got {value!r}")
        if not (isinstance(self.attempts, int) and self.attempts >= 1):
            raise ParameterError(f"key install attempts: expected >= 1, got {self.attempts!r}")
        if not (isinstance(self.link_id, int) and 0 <= self.link_id <= 255):
            raise ParameterError(f"key install link_id: expected 0..255, got {self.link_id!r}")


@dataclass(frozen=True)
class KeyInstall:
    """What happened on one vehicle."""

    name: str
    sysid: int
    url: str
    verified: bool
    sent: int
    detail: str

    def line(self) -> str:
        """``uav 1 sysid 1: verified (key 479dc2d0, 1 SETUP_SIGNING sent)`` or FAILED: why."""
        head = f"{self.name} sysid {self.sysid}"
        if self.verified:
            return f"{head}: verified ({self.detail}, {self.sent} SETUP_SIGNING sent)"
        return f"{head}: FAILED: {self.detail}"


def install_key(
    url: str,
    sysid: int,
    key: bytes,
    name: str | None = None,
    old_key: bytes | None = None,
    params: KeyInstallParams | None = None,
    clock: Clock | None = None,
) -> KeyInstall:
    """Send vehicle ``sysid`` at ``url`` SETUP_SIGNING with ``key`` until it signs with it.

    ``old_key``: the key the vehicle signs with now (our messages to it are signed with it),
    None if it does not sign. An all-zero ``key`` is refused: it means "signing off" to the
    autopilots. Link errors (no heartbeat, a bad URL) come back as a failed
    :class:`KeyInstall`, not raised.
    """
    p = params or KeyInstallParams()
    clk = clock or SystemClock()
    label = name or f"sysid {sysid}"
    check_key(bytes(key), "new signing key")  # refuses the all-zero key ("signing off")
    new = SigningParams(bytes(key), p.link_id)
    old = None if old_key is None else SigningParams(bytes(old_key), p.link_id)
    cparams = ConnectionParams(heartbeat_timeout=p.heartbeat_timeout)
    detail = f"key {key_fingerprint(bytes(key))}"
    sent = 0
    try:
        for _ in range(p.attempts):
            with MavConnection(
                url, cparams, clk, signing=None if old is None else connection_signing(old, clk)
            ) as conn:
                info = conn.wait_vehicle(sysid)
                conn.send(
                    mavlink.MAVLink_setup_signing_message(
                        sysid,
                        info.compid,
                        list(bytes(key)),
                        signing_timestamp(clk.time()),
                    )
                )
                sent += 1
            with MavConnection(url, cparams, clk, signing=connection_signing(new, clk)) as conn:
                try:
                    conn.wait_vehicle(sysid, timeout=p.verify_timeout)
                    return KeyInstall(label, sysid, url, True, sent, detail)
                except GcsplanError:
                    continue
    except GcsplanError as exc:
        return KeyInstall(label, sysid, url, False, sent, str(exc))
    return KeyInstall(
        label,
        sysid,
        url,
        False,
        sent,
        f"no HEARTBEAT signed with {detail} within {p.verify_timeout:g} s of each of "
        f"{sent} SETUP_SIGNING (is this link one the autopilot takes keys on?)",
    )
