"""The errors a mission transfer can end with (the MAV_MISSION_RESULT codes: mavproto.results).

Every error names the vehicle (its label and MAVLink system id), the mission
type, the operation and, where one is involved, the item, so one line tells an
operator what to do: "vehicle 2 (sysid 2): mission upload rejected at item 17:
MAV_MISSION_NO_SPACE (vehicle has no space for the mission)".
"""

from __future__ import annotations

from mavproto.items import MissionType
from planner.errors import MavplanError


def mission_type_name(mission_type: int) -> str:
    """``mission``, ``fence``, ``rally`` or ``all`` (``type N`` if unknown): MissionType's name."""
    try:
        return MissionType(int(mission_type)).name.lower()
    except ValueError:
        return f"type {int(mission_type)}"


class TransferError(MavplanError):
    """A mission transfer failed. Subclasses say how; all carry where it happened."""

    def __init__(
        self,
        detail: str,
        *,
        vehicle: str,
        system_id: int,
        mission_type: int,
        operation: str,
        item: int | None = None,
    ) -> None:
        self.detail = detail
        self.vehicle = vehicle
        self.system_id = system_id
        self.mission_type = int(mission_type)
        self.operation = operation
        self.item = item
        super().__init__(
            f"vehicle {vehicle} (sysid {system_id}): {mission_type_name(mission_type)} "
            f"{operation} {detail}"
        )

    def append(self, text: str) -> None:
        """Add ``text`` to the end of the message (e.g. what the vehicle said)."""
        if text:
            self.detail += text
            self.args = (str(self) + text, *self.args[1:])


class TransferTimeout(TransferError):
    """The vehicle stopped answering and every retry ran out."""


class TransferRejected(TransferError):
    """The vehicle answered with an error MISSION_ACK (``result`` says which)."""

    def __init__(self, detail: str, *, result: int, **where) -> None:
        self.result = int(result)
        super().__init__(detail, **where)


class TransferCancelled(TransferError):
    """The transfer was cancelled (by us, e.g. Ctrl-C, or by the vehicle)."""


class ProtocolViolation(TransferError):
    """The vehicle broke the mission protocol (out-of-range request, early ACK, ...)."""


class MissionTypeMismatch(ProtocolViolation):
    """The vehicle answered about another mission type (it may not support this one)."""


class TransferBusy(TransferError):
    """Another transfer with the same vehicle is still running; refused."""


class ItemRefused(TransferError):
    """An item cannot be sent or stored as meant; refused before anything was sent."""


class VerificationMismatch(TransferError):
    """The mission read back after upload differs from what was sent."""


class VehicleNotFound(MavplanError):
    """No HEARTBEAT from the expected vehicle on a connection."""


class LinkError(MavplanError):
    """A connection could not be opened or broke."""


class CommandFailed(MavplanError):
    """A COMMAND_LONG was refused or never acknowledged."""


class CommandNotAcked(CommandFailed):
    """A COMMAND_LONG got no COMMAND_ACK at all (the vehicle may not know it)."""
