"""MAVLink 2 message signing for the ground station: the key, and turning it on.

A signing key is 32 bytes shared by the ground station and the vehicle. It
comes from a file (32 raw bytes, or hex text, or a passphrase), from the
command line as hex or a passphrase, or from the MAVPLAN_SIGNING_KEY
environment variable. A passphrase becomes SHA-256(passphrase), as MAVProxy's
``signing setup`` does, so the same words give the same key in both tools.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

ENV_VAR = "MAVPLAN_SIGNING_KEY"


def load_signing_key(source: str | bytes | None) -> bytes | None:
    """A 32-byte MAVLink 2 signing key from a key file, hex, or a passphrase.

    ``source`` is a path to a file holding 32 raw bytes (or hex text, or a
    passphrase), 64 hex digits, or any other text: a passphrase, hashed with
    SHA-256 as MAVProxy's ``signing setup`` does. None reads the
    MAVPLAN_SIGNING_KEY environment variable; returns None if that is unset too.
    A value that looks like a path (``/``, ``~``, a leading ``.``, ``.key``/``.bin``/``.txt``)
    but is no regular file raises :class:`SigningKeyError` instead of becoming a passphrase.
    """
    if source is None:
        source = os.environ.get(ENV_VAR)
        if not source:
            return None
    if isinstance(source, bytes):
        return source if len(source) == 32 else hashlib.sha256(source).digest()
    path = Path(source).expanduser()
    if path.is_file():
        if path.stat().st_size > MAX_KEY_FILE_BYTES:
            raise SigningKeyError(
                f"signing key file {source}: more than {MAX_KEY_FILE_BYTES} bytes"
            )
        raw = path.read_bytes()
        if len(raw) == 32:
            return raw
        text = raw.decode(errors="replace").strip()
    elif _looks_like_path(source):
        # A mistyped key file must not silently become a passphrase.
        why = "is not a regular file" if path.exists() else "does not exist"
        raise SigningKeyError(f"signing key file {source} {why}")
    else:
        text = source.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode()).digest()


class SigningKeyError(ValueError):
    """The signing key names a file that is missing or unreadable."""


#: A key file holds 32 bytes, 64 hex digits or a passphrase: anything bigger is not one.
MAX_KEY_FILE_BYTES = 4096


def _looks_like_path(text: str) -> bool:
    """A value that names a file (a directory part, ``~``, or a key-file extension)."""
    return (
        "/" in text
        or "\\" in text
        or text.startswith(("~", "."))
        or text.lower().endswith((".key", ".bin", ".txt"))
    )


def enable_signing(conn: Any, key: bytes) -> None:
    """Sign everything ``conn`` (a mavutil connection) sends; drop unsigned or badly signed input.

    pymavlink checks every received signature against ``key`` (and the
    timestamp against replay); with no callback allowing unsigned messages,
    those are rejected too, so the transfer engines never see them.
    """
    conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=_reject_unsigned)


def _reject_unsigned(mav: Any, msg_id: int) -> bool:
    return False
