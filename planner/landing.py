"""The landing approach of ``mission.end: land``: a straight final leg into each vehicle's home.

A fixed-wing autopilot lands along the line from the item before NAV_LAND (the approach
waypoint) to the landing point:

- ArduPlane glides from the previous waypoint's altitude to the landing point along that line
  (``AP_Landing::type_slope_setup_landing_glide_slope``: slope = sink height / distance, TECS
  follows it; the L1 target is kept 200 m ahead on the landing bearing,
  ``type_slope_verify_land``), so the approach waypoint sets both the direction and the slope.
- PX4 refuses a fixed-wing mission whose approach is steeper than ``FW_LND_ANG`` (default 5 deg)
  (``FeasibilityChecker::checkFixedWindLandApproach``: glide slope = approach altitude above the
  landing point / distance of the NAV_WAYPOINT before NAV_LAND, at most tan(FW_LND_ANG + 0.1)).

So the approach waypoint is ``approach_length`` metres out from home at the mission altitude,
a glide of ``GLIDE_SLOPE_DEG`` (about 14 times the altitude away: shallower than PX4's default
limit, an easy descent for ArduPlane's TECS). Its direction is chosen so that the final leg, and
room to turn onto it at the approach waypoint, keeps ``safety_distance`` from every zone.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from planner.errors import PlanningError
from planner.scenario import Point, Scenario, Vehicle

#: The approach's glide slope, degrees: under PX4's FW_LND_ANG default of 5 (its feasibility
#: check allows up to FW_LND_ANG + 0.1 deg).
GLIDE_SLOPE_DEG = 4.0
#: Directions tried, degrees off the first choice (the bearing from home to the last task):
#: that one, then alternately either side in 15 degree steps round to its opposite.
DIRECTION_STEP_DEG = 15.0
#: Room to turn onto the final leg, in turn radii, around the approach waypoint.
TURN_ROOM_R_MIN = 2.0


def approach_length(altitude: float) -> float:
    """Distance (m) of the approach waypoint from the landing point for a glide of
    ``GLIDE_SLOPE_DEG`` from ``altitude`` m above it (at least 1 m)."""
    return max(abs(float(altitude)) / math.tan(math.radians(GLIDE_SLOPE_DEG)), 1.0)


def approach_point(scenario: Scenario, vehicle: Vehicle, toward: Point) -> Point:
    """The approach waypoint of ``vehicle``'s landing at its start (local m).

    Directions are tried from the bearing of ``toward`` (the last task: the vehicle then flies
    straight in) and then either side of it; the first whose final leg keeps
    ``safety_distance`` from every zone, with ``TURN_ROOM_R_MIN`` turn radii of room around
    the approach waypoint too, is taken; failing that, the first whose final leg alone is
    clear (the flight check then measures the turn). PlanningError (naming the vehicle) when
    no direction is clear.
    """
    home = np.asarray(vehicle.position, dtype=float)
    length = approach_length(scenario.mission.altitude)
    first = _bearing(home, np.asarray(toward, dtype=float))
    zones = [shapely.Polygon(z.polygon) for z in scenario.zones]
    union = shapely.union_all(zones) if zones else None
    clear = scenario.safety_distance
    fallback: Point | None = None
    for offset in _offsets():
        angle = math.radians(first + offset)
        point = home + length * np.array([math.sin(angle), math.cos(angle)])
        if union is None:
            return (float(point[0]), float(point[1]))
        leg = shapely.LineString([home, point])
        if float(shapely.distance(leg, union)) < clear:
            continue
        room = shapely.Point(point).buffer(TURN_ROOM_R_MIN * vehicle.r_min)
        if float(shapely.distance(room, union)) >= clear:
            return (float(point[0]), float(point[1]))
        if fallback is None:
            fallback = (float(point[0]), float(point[1]))
    if fallback is not None:
        return fallback
    raise PlanningError(
        f"vehicle {vehicle.id}: no straight landing approach of {length:.0f} m into its start "
        f"keeps {clear:g} m from the no-fly zones in any direction (mission.end: land; a lower "
        "mission.altitude shortens the approach)"
    )


def _bearing(origin: np.ndarray, target: np.ndarray) -> float:
    """Compass bearing (deg) from ``origin`` to ``target``; north when they coincide."""
    dx, dy = target - origin
    if math.hypot(dx, dy) < 1e-9:
        return 0.0
    return math.degrees(math.atan2(dx, dy))


def _offsets() -> list[float]:
    """0, +step, -step, +2 step, ... up to 180 degrees (each direction once)."""
    out = [0.0]
    k = 1
    while k * DIRECTION_STEP_DEG < 180.0:
        out += [k * DIRECTION_STEP_DEG, -k * DIRECTION_STEP_DEG]
        k += 1
    return [*out, 180.0]
