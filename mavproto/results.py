"""MAV_MISSION_RESULT (common.xml): the one enum both the ground station and the simulator use."""

from __future__ import annotations

from enum import IntEnum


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
