"""How long a mission transfer waits for the vehicle, and how often it retries."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Timeouts:
    """Per-transfer timing (seconds), the mission protocol's defaults.

    ``ack`` bounds the wait for an answer to a command-like message
    (MISSION_COUNT, MISSION_REQUEST_LIST, MISSION_CLEAR_ALL) and for the
    final MISSION_ACK; ``item`` bounds the wait for the next item or request
    once items flow. A timeout is retried (the last message is sent again)
    until ``retries`` consecutive timeouts have passed without progress; any
    progress resets the count.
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
