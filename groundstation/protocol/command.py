"""One COMMAND_LONG until its COMMAND_ACK, as a pure state machine (no socket, no clock).

MAVLink "Command Protocol": the command is sent, and sent again with
``confirmation`` counting up each time ``timeout`` passes without its
COMMAND_ACK; after ``retries`` resends and one more timeout it fails with
:class:`~groundstation.protocol.results.CommandNotAcked`. The first COMMAND_ACK
from the target system for this command ends it with the ACK's MAV_RESULT.

Like the transfers of :mod:`groundstation.protocol.engine`, it is fed the time
and the messages received, and hands back the messages to send; the link only
does the I/O.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.protocol.results import CommandNotAcked

Message = Any  # a pymavlink MAVLink_message


class CommandLong:
    """COMMAND_LONG ``command`` to one vehicle, resent until acknowledged or out of tries."""

    def __init__(
        self,
        target_system: int,
        target_component: int,
        command: int,
        params: tuple[float, ...] = (),
        *,
        timeout: float = 1.5,
        retries: int = 3,
    ) -> None:
        if timeout <= 0 or retries < 0:
            raise ValueError("a command needs timeout > 0 and retries >= 0")
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.command = int(command)
        self.params = (tuple(float(p) for p in params) + (0.0,) * 7)[:7]
        self.timeout = timeout
        self.retries = retries
        self.sent = 0  # COMMAND_LONGs handed out so far (the next one's confirmation)
        self.deadline: float | None = None  # when the one sent last is given up on
        self.result: int | None = None  # MAV_RESULT of the ACK
        self.error: CommandNotAcked | None = None

    @property
    def done(self) -> bool:
        return self.result is not None or self.error is not None

    def start(self, now: float) -> list[Message]:
        """The first COMMAND_LONG (confirmation 0)."""
        return self._send(now)

    def receive(self, msg: Message, now: float) -> list[Message]:
        """Take one received message; a matching COMMAND_ACK ends the command."""
        if (
            not self.done
            and msg.get_type() == "COMMAND_ACK"
            and msg.get_srcSystem() == self.target_system
            and msg.command == self.command
        ):
            self.result = int(msg.result)
            self.deadline = None
        return []

    def poll(self, now: float) -> list[Message]:
        """At the deadline: the next resend, or the end with :class:`CommandNotAcked`."""
        if self.done or self.deadline is None or now < self.deadline:
            return []
        if self.sent > self.retries:
            self.deadline = None
            self.error = CommandNotAcked(
                f"vehicle {self.target_system}: no COMMAND_ACK for command {self.command} "
                f"after {self.sent} tries"
            )
            return []
        return self._send(now)

    def _send(self, now: float) -> list[Message]:
        msg = mavlink.MAVLink_command_long_message(
            self.target_system, self.target_component, self.command, self.sent, *self.params
        )
        self.sent += 1
        self.deadline = now + self.timeout
        return [msg]

    def outcome(self) -> int:
        """The MAV_RESULT; raises the error if it failed (call when :attr:`done`)."""
        if self.error is not None:
            raise self.error
        if self.result is None:
            raise RuntimeError("the command has not ended")
        return self.result
