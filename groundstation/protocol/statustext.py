"""What a vehicle said lately (STATUSTEXT), kept so a refusal can say why.

Both autopilots explain a refusal in a STATUSTEXT rather than in the COMMAND_ACK or
MISSION_ACK itself: ArduPilot "PreArm: ..." before its ACK, PX4 "Arming denied: ..."
just before or up to a few hundred ms after. :class:`StatusTexts` keeps the recent
texts of one vehicle; :func:`said` formats the ones around a refusal for an error
message. Pure: fed the messages and the time, like the transfers.

MAVLink 2 STATUSTEXT carries at most 50 characters; a longer text comes as chunks with
the same ``id`` and ``chunk_seq`` counting up, the last one shorter than 50 (PX4 splits
"Arming denied: Resolve system health failures first" so, and numbers its texts from 0,
so id 0 is chunked too, against the spec's "0: not chunked"). Chunks are joined here.
PX4 ends texts that it also sends as events with a tab; it is dropped.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

MAX_TEXT = 50  # STATUSTEXT.text, char[50]
MAV_SEVERITY_NOTICE = 5  # texts up to this severity (EMERGENCY 0 .. NOTICE 5) are kept
KEEP = 32  # texts per vehicle
CHUNK_TIMEOUT = 1.0  # s: a chunked text whose last chunk never came is taken as it is


@dataclass(frozen=True)
class StatusText:
    time: float  # when it (its last chunk) arrived
    severity: int
    text: str


class StatusTexts:
    """The last :data:`KEEP` texts of one vehicle at severity NOTICE or worse."""

    def __init__(self, keep: int = KEEP) -> None:
        self.texts: deque[StatusText] = deque(maxlen=keep)
        self._chunks: dict[int, tuple[float, int, list[str]]] = {}  # id -> (t, severity, parts)

    def receive(self, msg: Any, now: float) -> None:
        """Take one STATUSTEXT (other messages are ignored)."""
        if msg.get_type() != "STATUSTEXT":
            return
        severity = int(msg.severity)
        raw = _text(msg.text)
        # PX4 numbers its texts from 0 and chunks text 0 too, so ``id`` 0 is a key like
        # any other: a text of 50 characters may go on in the next chunk
        ident = int(getattr(msg, "id", 0) or 0)
        chunk = int(getattr(msg, "chunk_seq", 0) or 0)
        self._expire(now)
        pending = self._chunks.pop(ident, None)
        if pending is not None and chunk == 0:
            self._add(pending[0], pending[1], "".join(pending[2]))  # a new text: the old one ends
            pending = None
        if pending is None:
            pending = (now, severity, [])
        pending[2].append(raw)
        if len(raw) < MAX_TEXT:
            self._add(now, severity, "".join(pending[2]))
        else:
            self._chunks[ident] = pending

    def since(self, t0: float, now: float | None = None) -> list[StatusText]:
        """The texts that arrived at ``t0`` or later, a text whose chunks are still coming
        as far as it came."""
        if now is not None:
            self._expire(now)
        partial = [
            StatusText(t, severity, "".join(parts).strip())
            for t, severity, parts in self._chunks.values()
            if severity <= MAV_SEVERITY_NOTICE
        ]
        texts = [t for t in [*self.texts, *partial] if t.time >= t0]
        return sorted(texts, key=lambda t: t.time)

    def _expire(self, now: float) -> None:
        for ident, (t, severity, parts) in list(self._chunks.items()):
            if now - t > CHUNK_TIMEOUT:
                del self._chunks[ident]
                self._add(t, severity, "".join(parts))

    def _add(self, now: float, severity: int, text: str) -> None:
        text = text.strip()
        if text and severity <= MAV_SEVERITY_NOTICE:
            self.texts.append(StatusText(now, severity, text))


def _text(value: Any) -> str:
    if isinstance(value, bytes | bytearray):
        value = bytes(value).decode("utf-8", "replace")
    return str(value).split("\0", 1)[0]


def said(texts: list[StatusText], limit: int = 3) -> str:
    """`` (vehicle said: "A"; "B")`` for the last ``limit`` distinct texts, "" if none."""
    distinct: list[str] = []
    for t in reversed(texts):
        if t.text not in distinct:
            distinct.append(t.text)
        if len(distinct) == limit:
            break
    if not distinct:
        return ""
    return " (vehicle said: " + "; ".join(f'"{t}"' for t in reversed(distinct)) + ")"
