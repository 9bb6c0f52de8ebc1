"""Before a mission goes to a PX4 vehicle: will PX4 fly it? (MIS_TKO_LAND_REQ)

PX4 accepts and stores a mission that lacks the takeoff or landing its parameter
MIS_TKO_LAND_REQ asks for, then refuses to arm with it (:mod:`mavproto.px4_feasibility`).
So before sending, the vehicle's value is read (PARAM_REQUEST_READ; the default for its
vehicle type if it does not answer) and checked against the mission as it will be sent.
``mavplan upload --start`` refuses such a mission before anything is sent; a plain upload
sends it and warns.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from groundstation.link import Link, VehicleInfo
from mavproto.items import MissionItem
from mavproto.profiles import MAV_AUTOPILOT_PX4, AutopilotProfile
from mavproto.px4_feasibility import (
    MEANING,
    PARAM,
    default_requirement,
    fix_for,
    requirement_problem,
)
from planner.errors import MavplanError

_ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED


class MissionNotFlyable(MavplanError):
    """The vehicle would accept the mission but refuse to fly it; nothing was sent."""


@dataclass(frozen=True)
class RequirementCheck:
    """MIS_TKO_LAND_REQ of one vehicle and what the mission lacks for it (None: nothing)."""

    value: int
    read: bool  # read from the vehicle (else the default for its vehicle type)
    problem: str | None

    def message(self, who: str) -> str:
        """One line: the parameter, its value, what PX4 will say and the fix."""
        where = "" if self.read else ", PX4's default for this vehicle type"
        meaning = MEANING.get(self.value, "unknown value")
        return (
            f"{who}: PX4 will refuse to arm with this mission: {PARAM} is {self.value} "
            f'({meaning}{where}) and PX4 says "Mission rejected: {self.problem}"; '
            f"{fix_for(self.problem or '')}"
        )


def check_takeoff_landing(
    link: Link,
    info: VehicleInfo,
    items: Sequence[MissionItem],
    profile: AutopilotProfile,
    *,
    read_timeout: float = 0.5,
) -> RequirementCheck | None:
    """The check of ``items`` (as they are sent, no home line) for a PX4 vehicle, None for
    another autopilot. Reads MIS_TKO_LAND_REQ from the vehicle (PX4 sends integers
    bytewise); if it does not answer, takes PX4's default for its MAV_TYPE."""
    if profile.autopilot != MAV_AUTOPILOT_PX4:
        return None
    value = link.param_read(info, PARAM, bytewise=True, timeout=read_timeout, retries=1)
    read = value is not None
    requirement = int(value) if value is not None else default_requirement(info.vehicle_type)
    hb = link.latest(info.system_id, "HEARTBEAT")
    landed = hb is None or not hb.base_mode & _ARMED
    problem = requirement_problem(items, requirement, info.vehicle_type, landed=landed)
    return RequirementCheck(requirement, read, problem)
