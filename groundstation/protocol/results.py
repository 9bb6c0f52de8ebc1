"""MAV_MISSION_RESULT codes and the errors a mission transfer can end with.

Every error names the vehicle (its label and MAVLink system id), the mission
type, the operation and, where one is involved, the item, so one line tells an
operator what to do: "vehicle 2 (sysid 2): mission upload rejected at item 17:
MAV_MISSION_NO_SPACE (vehicle has no space for the mission)".
"""

from __future__ import annotations

from enum import IntEnum

from planner.errors import MavplanError


class MissionResult(IntEnum):
    """MAV_MISSION_RESULT (common.xml), carried by MISSION_ACK.type."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15

    @property
    def mavlink_name(self) -> str:
        """The name common.xml gives the code, e.g. ``MAV_MISSION_NO_SPACE``."""
        return "MAV_MISSION_" + self.name

    @property
    def description(self) -> str:
        return _DESCRIPTIONS[self]

    @classmethod
    def describe(cls, code: int) -> str:
        """``MAV_MISSION_NO_SPACE (vehicle has no space for the mission)``; unknown codes too."""
        try:
            result = cls(code)
        except ValueError:
            return f"unknown MAV_MISSION_RESULT {code}"
        return f"{result.mavlink_name} ({result.description})"


_DESCRIPTIONS = {
    MissionResult.ACCEPTED: "mission accepted",
    MissionResult.ERROR: "generic error, the vehicle gave no reason",
    MissionResult.UNSUPPORTED_FRAME: "vehicle does not support the coordinate frame",
    MissionResult.UNSUPPORTED: "vehicle does not support the command or mission type",
    MissionResult.NO_SPACE: "vehicle has no space for the mission",
    MissionResult.INVALID: "one of the parameters is invalid",
    MissionResult.INVALID_PARAM1: "param1 is invalid",
    MissionResult.INVALID_PARAM2: "param2 is invalid",
    MissionResult.INVALID_PARAM3: "param3 is invalid",
    MissionResult.INVALID_PARAM4: "param4 is invalid",
    MissionResult.INVALID_PARAM5_X: "x (param5, latitude) is invalid",
    MissionResult.INVALID_PARAM6_Y: "y (param6, longitude) is invalid",
    MissionResult.INVALID_PARAM7: "z (param7, altitude) is invalid",
    MissionResult.INVALID_SEQUENCE: "item received out of sequence",
    MissionResult.DENIED: "vehicle denied the operation (busy, armed, or another transfer)",
    MissionResult.OPERATION_CANCELLED: "operation cancelled",
}


MISSION_TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally", 255: "all"}


def mission_type_name(mission_type: int) -> str:
    """``mission``, ``fence``, ``rally`` or ``all`` (``type N`` if unknown)."""
    return MISSION_TYPE_NAMES.get(int(mission_type), f"type {int(mission_type)}")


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


class VerificationMismatch(TransferError):
    """The mission read back after upload differs from what was sent."""


class VehicleNotFound(MavplanError):
    """No HEARTBEAT from the expected vehicle on a connection."""


class LinkError(MavplanError):
    """A connection could not be opened or broke."""


class CommandFailed(MavplanError):
    """A COMMAND_LONG was refused or never acknowledged."""
