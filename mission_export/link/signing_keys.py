"""Signing key files: 64 hexadecimal characters and a newline, mode 0600.

:func:`write_key` (``gcsplan keygen FILE``) writes a fresh key from the operating system's
CSPRNG; :func:`read_key` refuses a file that others may read or write, or that is not exactly a
key; :func:`resolve_key` picks ``--signing-key FILE`` or the file named by
``$GCSPLAN_SIGNING_KEY`` (a path, never the key itself: a process environment is inherited by
every child process and readable in ``/proc`` by the same user, a file's mode is not).
"""

from __future__ import annotations

import hashlib
import os
import secrets
import tempfile
from collections.abc import Mapping
from pathlib import Path

from gcsplan.errors import FormatError, ParameterError

__all__ = [
    "KEY_BYTES",
    "KEY_ENV",
    "check_key",
    "generate_key",
    "key_fingerprint",
    "read_key",
    "resolve_key",
    "write_key",
]

#: Environment variable holding the path of a key file.
KEY_ENV = "GCSPLAN_SIGNING_KEY"
KEY_BYTES = 32


def generate_key() -> bytes:
    """A fresh random 32-byte key from the operating system's CSPRNG."""
    return secrets.token_bytes(KEY_BYTES)


def key_fingerprint(key: bytes) -> str:
    """First 8 hex digits of SHA-256(key): tells keys apart in logs without revealing them."""
    return hashlib.sha256(key).hexdigest()[:8]


def write_key(path: str | os.PathLike[str], key: bytes | None = None, force: bool = False) -> Path:
    """Write a key file (64 hex digits + newline) with mode 0600; returns the path.

    The file appears complete or not at all (a temporary file, created 0600, then linked or
    renamed into place). Without ``force`` an existing file is never replaced, even one that
    appears between the check and the write.

    Raises
    ------
    ParameterError
        The file exists (and not ``force``) or cannot be written.
    """
    p = Path(path)
    key = generate_key() if key is None else bytes(key)
    check_key(key, str(p))
    if p.is_dir():
        raise ParameterError(f"{p}: is a directory, not a key file")
    if p.exists() and not force:
        raise ParameterError(f"{p}: exists; refusing to overwrite a key without --force")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent or ".")
    except OSError as exc:
        raise ParameterError(f"{p}: cannot write a key there ({exc.strerror})") from None
    try:
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "w", encoding="ascii", newline="\n") as fh:
            fh.write(key.hex() + "\n")
        if force:
            os.replace(tmp, p)
        else:
            os.link(tmp, p)  # fails if the name was taken meanwhile: never clobber
            os.unlink(tmp)
    except FileExistsError:
        Path(tmp).unlink(missing_ok=True)
        raise ParameterError(f"{p}: exists; refusing to overwrite a key without --force") from None
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise ParameterError(f"{p}: cannot write the key ({exc.strerror})") from None
    return p


def read_key(path: str | os.PathLike[str]) -> bytes:
    """Read a key file written by :func:`write_key`.

    Raises
    ------
    FormatError
        Naming the file: unreadable, readable or writable by group or others, or not exactly
        64 hex digits and a newline.
    """
    p = Path(path)
    try:
        st = p.stat()
        raw = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"{p}: cannot read the signing key ({exc.strerror})") from None
    if os.name == "posix" and st.st_mode & 0o077:
        raise FormatError(
            f"{p}: signing key is accessible to other users (mode {st.st_mode & 0o777:04o}); "
            f"run: chmod 600 {p}"
        )
    text = raw.decode("ascii", errors="replace")
    body = text[:-1] if text.endswith("\n") else text
    if len(body) != 2 * KEY_BYTES or any(c not in "0123456789abcdefABCDEF" for c in body):
        raise FormatError(
            f"{p}: not a signing key: expected 64 hexadecimal characters and a newline "
            f"(write one with 'gcsplan keygen {p}')"
        )
    key = bytes.fromhex(body)
    check_key(key, str(p))
    return key


def resolve_key(
    path: str | os.PathLike[str] | None, environ: Mapping[str, str] | None = None
) -> bytes | None:
    """The key of ``--signing-key PATH``, else of the file named by ``$GCSPLAN_SIGNING_KEY``.

    Returns None when neither is given (an empty variable counts as not given).
    """
    if path is not None:
        return read_key(path)
    env = os.environ if environ is None else environ
    named = env.get(KEY_ENV, "").strip()
    if not named:
        return None
    try:
        return read_key(named)
    except FormatError as exc:
        raise FormatError(f"${KEY_ENV}: {exc}") from None


def check_key(key: bytes, where: str) -> None:
    """ParameterError naming ``where`` unless ``key`` is 32 bytes and not all zero."""
    if len(key) != KEY_BYTES:
        raise ParameterError(f"{where}: a signing key is {KEY_BYTES} bytes, got {len(key)}")
    if not any(key):
        # SETUP_SIGNING with an all-zero key means "signing off": never use it as a key.
        raise ParameterError(f"{where}: the all-zero key is not a key (it disables signing)")
