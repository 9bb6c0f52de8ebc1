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
    """
    if source is None:
        source = os.environ.get(ENV_VAR)
        if not source:
            return None
    if isinstance(source, bytes):
        return source if len(source) == 32 else hashlib.sha256(source).digest()
    path = Path(source)
    if path.is_file():
        raw = path.read_bytes()
        if len(raw) == 32:
            return raw
        text = raw.decode(errors="replace").strip()
    else:
        text = source.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode()).digest()


def enable_signing(conn: Any, key: bytes) -> None:
    """Sign everything ``conn`` (a mavutil connection) sends; drop unsigned or badly signed input.

    pymavlink checks every received signature against ``key`` (and the
    timestamp against replay); with no callback allowing unsigned messages,
    those are rejected too, so the transfer engines never see them.
    """
    conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=_reject_unsigned)


def _reject_unsigned(mav: Any, msg_id: int) -> bool:
    return False
