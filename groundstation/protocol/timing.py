"""How long a mission transfer waits for the vehicle, and how often it retries."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Timeouts:
    """Per-transfer timing (seconds), the mission protocol's defaults.

    ``ack`` is the wait for an answer to a command-like message
    (MISSION_COUNT, MISSION_REQUEST_LIST, MISSION_CLEAR_ALL) and for the
    final MISSION_ACK before it is sent again; ``item`` the same once items
    flow (the last item or request is sent again). A transfer gives up when
    it has made no progress for ``ack * (retries + 1)`` seconds (9 s by
    default): that is ``retries`` resends of a command-like message, and
    covers a vehicle that re-requests items at its own pace (ArduPilot about
    every second, MAVSDK every 0.5 s) over a lossy link.
    """

    ack: float = 1.5
    item: float = 0.25
    retries: int = 5

    def __post_init__(self) -> None:
        if not (self.ack > 0 and self.item > 0):
            raise ValueError("timeouts must be positive")
        if self.retries < 0:
            raise ValueError("retries must be >= 0")

    @classmethod
    def for_link(cls, timeout: float | None = None, retries: int | None = None) -> Timeouts:
        """Defaults, or a slow link's: ``timeout`` sets ``ack`` and scales ``item`` with it."""
        base = cls()
        ack = base.ack if timeout is None else float(timeout)
        item = base.item * ack / base.ack
        return cls(ack=ack, item=item, retries=base.retries if retries is None else int(retries))

    def give_up_after(self) -> float:
        """Longest time a silent vehicle can keep a transfer waiting, seconds."""
        return self.ack * (self.retries + 1)
