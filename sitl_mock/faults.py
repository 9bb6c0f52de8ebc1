"""Fault injection for a simulated vehicle: what a bad link or a bad autopilot does.

:class:`Faults` is the per-vehicle description (from the CLI or Python);
:class:`FaultyLink` applies the link faults to datagrams: loss in both
directions, a delay, duplicates and reordering on the way out. Randomness is
seeded (``seed`` plus the system id), so a failing test replays exactly.

The autopilot faults are applied by :mod:`sitl_mock.vehicle`: a NACK code at
item k (in the mission server), silence (from the start or after N received
messages), a reboot that forgets every stored list (after T s or on demand),
and MAVLink 2 signing with a shared key (read with
:func:`mavproto.signing.load_signing_key`, the ground station's one rule).
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass

from mavproto.results import MissionResult
from planner.errors import MavplanError


class FaultSpecError(MavplanError):
    """A fault flag or key file that cannot be used."""


@dataclass(frozen=True)
class Faults:
    """What goes wrong with one vehicle. The defaults are a perfect vehicle and link."""

    loss: float = 0.0  # probability of dropping each datagram, each direction
    delay: float = 0.0  # s added to every outgoing datagram
    duplicate: float = 0.0  # probability of sending an outgoing datagram twice
    reorder: float = 0.0  # probability of holding an outgoing datagram behind the next
    nack: tuple[int, int] | None = None  # (MAV_MISSION_RESULT, item seq) for every upload
    silent: bool = False  # never send anything
    silent_after: int | None = None  # go silent after this many received messages
    reboot_after: float | None = None  # s after start: reboot once, forgetting the mission
    reboot_downtime: float = 1.0  # s without any answer while rebooting
    signing_key: bytes | None = None  # 32 bytes: require MAVLink 2 signing with this key
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise FaultSpecError(f"fault {name} must be a probability in [0, 1], got {value}")
        if self.delay < 0:
            raise FaultSpecError(f"fault delay must be >= 0 s, got {self.delay}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise FaultSpecError(f"signing key must be 32 bytes, got {len(self.signing_key)}")


def parse_nack(spec: str) -> tuple[int, int]:
    """``CODE@K`` -> (code, k); CODE is a number or a name such as ``NO_SPACE``."""
    code_text, sep, item_text = spec.partition("@")
    if not sep:
        raise FaultSpecError(f"--nack wants CODE@ITEM (e.g. 4@3 or NO_SPACE@3), got {spec!r}")
    try:
        item = int(item_text)
    except ValueError:
        raise FaultSpecError(f"--nack item must be an integer, got {item_text!r}") from None
    if item < 0:
        raise FaultSpecError(f"--nack item must be >= 0, got {item}")
    text = code_text.strip().upper().removeprefix("MAV_MISSION_")
    if text.isdigit():
        code = int(text)
    elif text in MissionResult.__members__:
        code = int(MissionResult[text])
    else:
        valid = ", ".join(f"{r.name} ({int(r)})" for r in MissionResult if r != 0)
        raise FaultSpecError(
            f"--nack code {code_text!r} is not a MAV_MISSION_RESULT; valid codes: {valid}"
        )
    if not 1 <= code <= 255:
        raise FaultSpecError(f"--nack code must be an error code (1..255), got {code}")
    return code, item


class FaultyLink:
    """Applies loss, delay, duplication and reordering to a vehicle's datagrams."""

    def __init__(self, faults: Faults, sysid: int) -> None:
        self.faults = faults
        self._rng = random.Random(faults.seed * 1000 + sysid)
        self._queue: list[tuple[float, int, bytes]] = []  # (due, order, datagram)
        self._order = 0
        self._held: tuple[float, bytes] | None = None  # (held since, datagram)
        self.dropped_in = 0
        self.dropped_out = 0

    def accept_incoming(self) -> bool:
        """Whether the next received datagram gets through."""
        if self.faults.loss and self._rng.random() < self.faults.loss:
            self.dropped_in += 1
            return False
        return True

    def send(self, datagram: bytes, now: float) -> None:
        """Queue one outgoing datagram (it comes out of :meth:`due`)."""
        f = self.faults
        if f.loss and self._rng.random() < f.loss:
            self.dropped_out += 1
            return
        copies = 2 if f.duplicate and self._rng.random() < f.duplicate else 1
        if f.reorder and self._held is None and self._rng.random() < f.reorder:
            self._held = (now, datagram)  # goes out after the next one
            copies -= 1
        for _ in range(copies):
            self._push(now + f.delay, datagram)
        if self._held is not None and self._held[1] is not datagram:
            self._push(now + f.delay, self._held[1])
            self._held = None

    def due(self, now: float) -> list[bytes]:
        """Datagrams whose time has come, in order."""
        if self._held is not None and now - self._held[0] > 0.05:
            # Nothing followed it for a while: let it go rather than hold it forever.
            self._push(now + self.faults.delay, self._held[1])
            self._held = None
        out = []
        while self._queue and self._queue[0][0] <= now:
            out.append(heapq.heappop(self._queue)[2])
        return out

    @property
    def pending(self) -> bool:
        return bool(self._queue) or self._held is not None

    def clear(self) -> None:
        self._queue.clear()
        self._held = None

    def _push(self, due: float, datagram: bytes) -> None:
        self._order += 1
        heapq.heappush(self._queue, (due, self._order, datagram))
