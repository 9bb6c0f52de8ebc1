"""One parameter read (PARAM_REQUEST_READ until its PARAM_VALUE), as a pure state machine.

MAVLink "Parameter Protocol": PARAM_REQUEST_READ by name (``param_index`` -1) is
answered with PARAM_VALUE; it is sent again every ``timeout`` s, ``retries`` times,
then the read ends with no value (:attr:`ParamRead.value` None) — a parameter the
vehicle does not have is not answered at all.

PARAM_VALUE carries every value in a float. ArduPilot converts an integer parameter to
it (a C cast); PX4 copies its bytes (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
MIS_TKO_LAND_REQ 2, an INT32, arrives as the float whose bits are 2, 2.8e-45).
:func:`mavproto.param_encoding.decode_value` undoes either.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from mavproto.param_encoding import decode_value, encode_value

__all__ = ["ParamRead", "decode_value", "encode_value"]

Message = Any


def _name(param_id: Any) -> str:
    if isinstance(param_id, bytes | bytearray):
        param_id = bytes(param_id).decode("ascii", "replace")
    return str(param_id).split("\0", 1)[0]


class ParamRead:
    """PARAM_REQUEST_READ of ``name`` from one vehicle until its PARAM_VALUE or out of tries."""

    def __init__(
        self,
        target_system: int,
        target_component: int,
        name: str,
        *,
        bytewise: bool = False,
        timeout: float = 0.5,
        retries: int = 2,
    ) -> None:
        if timeout <= 0 or retries < 0 or not 0 < len(name) <= 16:
            raise ValueError("a parameter read needs a name of 1..16 characters")
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.name = name
        self.bytewise = bytewise
        self.timeout = timeout
        self.retries = retries
        self.sent = 0
        self.deadline: float | None = None
        self.value: float | None = None
        self.param_type: int | None = None
        self.gave_up = False

    @property
    def done(self) -> bool:
        return self.value is not None or self.gave_up

    def start(self, now: float) -> list[Message]:
        return self._send(now)

    def receive(self, msg: Message, now: float) -> list[Message]:
        """Take one message; the PARAM_VALUE of this name from the target ends the read."""
        if (
            not self.done
            and msg.get_type() == "PARAM_VALUE"
            and msg.get_srcSystem() == self.target_system
            and _name(msg.param_id) == self.name
        ):
            self.param_type = int(msg.param_type)
            self.value = decode_value(msg.param_value, msg.param_type, self.bytewise)
            self.deadline = None
        return []

    def poll(self, now: float) -> list[Message]:
        """At the deadline: the next resend, or the end with no value."""
        if self.done or self.deadline is None or now < self.deadline:
            return []
        if self.sent > self.retries:
            self.deadline = None
            self.gave_up = True
            return []
        return self._send(now)

    def _send(self, now: float) -> list[Message]:
        msg = mavlink.MAVLink_param_request_read_message(
            self.target_system, self.target_component, self.name.encode(), -1
        )
        self.sent += 1
        self.deadline = now + self.timeout
        return [msg]
