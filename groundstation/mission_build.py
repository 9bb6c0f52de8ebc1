"""A vehicle's sampled track as MAVLink mission items (docs/outputs.md).

Order: seq 0 home (the vehicle's start, frame 0, altitude AMSL, current 1);
NAV_TAKEOFF when ``mission.takeoff``; one NAV_WAYPOINT (frame 3, altitude relative
to home) per sampled waypoint after the start, with ``param2`` = acceptance
radius on the waypoints that sit on tasks; then the ``end`` item (RTL, or
LOITER_UNLIM at the last waypoint, or nothing). With ``end: land`` the planner's
waypoints end with the approach waypoint and home (:mod:`planner.landing`): those
two become the approach NAV_WAYPOINT and NAV_LAND at home (altitude 0 relative),
the landing pattern ArduPlane and PX4 both fly (see :func:`_landing_items`), with
a DO_LAND_START before them when ``mission.land_start``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mavproto.items import Command, Frame, MissionItem
from planner.scenario import Scenario, Vehicle

TAKEOFF_MIN_PITCH_DEG = 15.0


def build_mission(
    scenario: Scenario,
    vehicle: Vehicle,
    waypoints_xy: np.ndarray,
    task_waypoint_indices: Sequence[int],
) -> list[MissionItem]:
    """Mission items for ``vehicle`` flying ``waypoints_xy`` (local m; row 0 is the start).

    ``task_waypoint_indices`` are the rows of ``waypoints_xy`` that lie on tasks;
    those items get ``param2 = mission.acceptance_radius`` (0 elsewhere). Items
    are numbered from 0 (home) consecutively. Latitude and longitude are rounded to
    1e-7 degree, the resolution of MISSION_ITEM_INT.
    """
    wps = np.asarray(waypoints_xy, dtype=float).reshape(-1, 2)
    mission = scenario.mission
    on_task = set(int(i) for i in task_waypoint_indices)
    if on_task and (min(on_task) < 0 or max(on_task) >= len(wps)):
        raise ValueError(f"task waypoint index out of range 0..{len(wps) - 1}")
    lats, lons = _quantised_geodetic(scenario, vehicle.position, wps)
    alt = float(mission.altitude)
    home = MissionItem(
        seq=0,
        command=Command.NAV_WAYPOINT,
        frame=Frame.GLOBAL,
        current=1,
        x=float(lats[0]),
        y=float(lons[0]),
        z=float(scenario.origin.alt),
    )
    items = [home]
    landing = mission.end == "land" and len(wps) >= 3
    last_row = len(wps) - 2 if landing else len(wps)  # land: approach, home are the last two
    if mission.takeoff:
        items.append(
            MissionItem(
                seq=len(items),
                command=Command.NAV_TAKEOFF,
                param1=TAKEOFF_MIN_PITCH_DEG,
                x=home.x,
                y=home.y,
                z=alt,
            )
        )
    for row in range(1, last_row):
        items.append(
            MissionItem(
                seq=len(items),
                command=Command.NAV_WAYPOINT,
                param2=float(mission.acceptance_radius) if row in on_task else 0.0,
                x=float(lats[row + 1]),
                y=float(lons[row + 1]),
                z=alt,
            )
        )
    if landing:
        approach = (float(lats[-2]), float(lons[-2]))
        pattern = _landing_items(len(items), approach, (home.x, home.y), alt, mission.land_start)
        return [*items, *pattern]
    end = _end_item(mission.end, vehicle, len(items), float(lats[-1]), float(lons[-1]), alt)
    return items if end is None else [*items, end]


def _landing_items(
    seq: int,
    approach: tuple[float, float],
    land: tuple[float, float],
    alt: float,
    land_start: bool,
) -> list[MissionItem]:
    """The landing pattern, numbered from ``seq``: the approach NAV_WAYPOINT at ``alt`` and
    NAV_LAND at ``land`` (0 m above home); with ``land_start`` a DO_LAND_START first.

    - The approach waypoint is the item right before NAV_LAND: ArduPlane's glide slope
      runs from it (``AP_Landing::type_slope_setup_landing_glide_slope``) and PX4 checks
      the slope from it against FW_LND_ANG (``FeasibilityChecker::checkFixedWindLandApproach``,
      which makes the landing valid for MIS_TKO_LAND_REQ; no DO_LAND_START needed).
    - NAV_LAND param1 0: ArduPlane's abort altitude is then the takeoff altitude
      (``Plane::do_land``); param4 0 (PX4: yaw, unused by a fixed wing).
    - DO_LAND_START (only with ``mission.land_start``: ArduPlane refuses to arm with one
      while RTL_AUTOLAND is 0, its default, ``AP_Arming_Plane::mission_checks``) carries
      the approach waypoint's position as ArduPilot stores it (AP_Mission::stored_in_location;
      ``jump_to_landing_sequence`` picks the one nearest the vehicle); PX4 takes it only in
      MAV_FRAME_MISSION without a position (:meth:`mavproto.profiles.AutopilotProfile.to_send`)
      and wants it before the approach waypoint (``checkFixedWingLanding``).
    """
    start = (
        [MissionItem(seq=seq, command=Command.DO_LAND_START, x=approach[0], y=approach[1], z=alt)]
        if land_start
        else []
    )
    seq += len(start)
    return [
        *start,
        MissionItem(seq=seq, command=Command.NAV_WAYPOINT, x=approach[0], y=approach[1], z=alt),
        MissionItem(seq=seq + 1, command=Command.NAV_LAND, x=land[0], y=land[1], z=0.0),
    ]


def _quantised_geodetic(
    scenario: Scenario, start: tuple[float, float], wps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Latitudes and longitudes of the start and then every waypoint, rounded to 1e-7 deg."""
    xs = np.concatenate([[start[0]], wps[:, 0]])
    ys = np.concatenate([[start[1]], wps[:, 1]])
    lats, lons = scenario.frame.to_geodetic(xs, ys)
    # Quantise to what MISSION_ITEM_INT carries (degE7, about 1 cm): the .waypoints file, the
    # .plan file and a download from the vehicle then all hold exactly the same numbers.
    return np.round(np.atleast_1d(lats) * 1e7) / 1e7, np.round(np.atleast_1d(lons) * 1e7) / 1e7


def _end_item(
    end: str, vehicle: Vehicle, seq: int, lat: float, lon: float, alt: float
) -> MissionItem | None:
    """The item after the last waypoint: RTL, LOITER_UNLIM at (lat, lon), or None."""
    if end == "rtl":
        return MissionItem(seq=seq, command=Command.NAV_RETURN_TO_LAUNCH, x=0.0, y=0.0, z=0.0)
    if end == "loiter":
        # A loiter circle tighter than r_min cannot be flown: ask for r_min (param3 > 0
        # is clockwise); ArduPilot would otherwise use its WP_LOITER_RAD.
        return MissionItem(
            seq=seq,
            command=Command.NAV_LOITER_UNLIM,
            param3=float(math.ceil(vehicle.r_min)),
            x=lat,
            y=lon,
            z=alt,
        )
    return None
