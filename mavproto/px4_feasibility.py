"""PX4's takeoff/landing requirement for a mission (parameter MIS_TKO_LAND_REQ).

PX4 checks every mission when it changes (navigator's FeasibilityChecker). A mission
that does not meet MIS_TKO_LAND_REQ is accepted by the mission protocol (MISSION_ACK
ACCEPTED, it verifies) but marked invalid, so arming in mission mode is refused
(COMMAND_ACK TEMPORARILY_REJECTED, STATUSTEXT "Arming denied: Resolve system health
failures first"); the reason, "Mission rejected: Landing waypoint/pattern required",
goes to PX4's console only (seen on PX4 SITL v1.17, SIH airplane). A changed parameter
is applied at the next mission check, i.e. the next upload. So a ground station has
to tell before it sends.

The rule (``FeasibilityChecker::checkTakeoffLandAvailable``, src/modules/navigator/
MissionFeasibility/FeasibilityChecker.cpp):

== ==========================================================================
0  no requirement
1  a takeoff (NAV_TAKEOFF or NAV_VTOL_TAKEOFF) is required
2  a landing is required
3  both are required
4  both or neither
5  in the air without a VTOL approach: a landing is required; else as 4
== ==========================================================================

A landing, for a fixed wing or VTOL, is a NAV_LAND or NAV_VTOL_LAND that is not the
first item (``FeasibilityChecker::checkLandPatternValidity``: ``_landing_valid`` is
``_landing_approach_index >= 0``); for a multicopter any NAV_LAND
(``FeasibilityChecker::doMulticopterChecks``).

The default: 0 in ``src/modules/navigator/mission_params.yaml``; the fixed-wing and VTOL
airframes set 2 (``ROMFS/px4fmu_common/init.d/rc.fw_defaults`` and ``rc.vtol_defaults``:
``param set-default MIS_TKO_LAND_REQ 2``), which the SIH airplane (airframe 10041,
``. ${R}etc/init.d/rc.fw_defaults``) and every PX4 plane inherit; the quad (10040) keeps 0.
"""

from __future__ import annotations

from collections.abc import Sequence

from mavproto.items import Command, MissionItem

PARAM = "MIS_TKO_LAND_REQ"
NAV_VTOL_TAKEOFF = 84
NAV_VTOL_LAND = 85

# MAV_TYPE of fixed wings and of the VTOL types PX4 reports (vehicle_status.is_vtol).
_FIXED_WING = frozenset({1})
_VTOL = frozenset({19, 20, 21, 22, 23, 24, 25})

MEANING = {
    0: "no requirement",
    1: "require a takeoff",
    2: "require a landing",
    3: "require a takeoff and a landing",
    4: "require both a takeoff and a landing, or neither",
    5: "as 4 on the ground, a landing in the air",
}


def default_requirement(vehicle_type: int) -> int:
    """MIS_TKO_LAND_REQ as a PX4 vehicle of MAV_TYPE ``vehicle_type`` has it by default:
    2 for fixed wings and VTOLs (rc.fw_defaults, rc.vtol_defaults), else 0."""
    return 2 if vehicle_type in _FIXED_WING | _VTOL else 0


def has_takeoff(items: Sequence[MissionItem]) -> bool:
    """FeasibilityChecker::checkTakeoff: a NAV_TAKEOFF or NAV_VTOL_TAKEOFF anywhere."""
    return any(int(it.command) in (Command.NAV_TAKEOFF, NAV_VTOL_TAKEOFF) for it in items)


def has_landing(items: Sequence[MissionItem], vehicle_type: int) -> bool:
    """Whether PX4 counts a landing in ``items`` (numbered as PX4 holds them, seq 0 the
    first real item): NAV_LAND / NAV_VTOL_LAND after item 0 for a fixed wing or VTOL
    (checkLandPatternValidity), any NAV_LAND for a multicopter (doMulticopterChecks)."""
    if vehicle_type in _FIXED_WING | _VTOL:
        return any(int(it.command) in (Command.NAV_LAND, NAV_VTOL_LAND) for it in list(items)[1:])
    return any(int(it.command) == Command.NAV_LAND for it in items)


def requirement_problem(
    items: Sequence[MissionItem], requirement: int, vehicle_type: int, *, landed: bool = True
) -> str | None:
    """What the mission lacks for MIS_TKO_LAND_REQ ``requirement`` (PX4's words), or None.

    ``items`` as they are sent to PX4 (no home line). ``landed``: the vehicle is on the
    ground (value 5 is then as 4; mavplan cannot see a VTOL approach, so in the air 5
    asks for a landing)."""
    takeoff, landing = has_takeoff(items), has_landing(items, vehicle_type)
    if requirement == 5:
        requirement = 4 if landed else 2
    if requirement == 1 and not takeoff:
        return "Takeoff waypoint required"
    if requirement == 2 and not landing:
        return "Landing waypoint/pattern required"
    if requirement == 3 and not (takeoff and landing):
        return "Takeoff or Landing item missing"
    if requirement == 4 and takeoff != landing:
        if takeoff:
            return "Add Landing item or remove Takeoff"
        return "Add Takeoff item or remove Landing"
    return None


_TAKEOFF = "add a takeoff (`mission.takeoff: true` in the scenario)"
_LANDING = "end the mission with a landing (`mission.end: land` in the scenario)"
_FIX = {
    "Takeoff waypoint required": _TAKEOFF,
    "Landing waypoint/pattern required": _LANDING,
    "Takeoff or Landing item missing": "give the mission a takeoff and a landing "
    "(`mission.takeoff: true`, `mission.end: land` in the scenario)",
    "Add Landing item or remove Takeoff": _LANDING,
    "Add Takeoff item or remove Landing": _TAKEOFF,
}


def fix_for(problem: str) -> str:
    """What to change, in mavplan's terms, for a :func:`requirement_problem` answer."""
    return f"{_FIX.get(problem, 'change the mission')}, or set {PARAM} 0 on the vehicle"
