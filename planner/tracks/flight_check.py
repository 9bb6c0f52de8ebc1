"""The plan-time flight check: fly a vehicle's waypoints with its guidance model.

A track that meets the turn radius on paper is not what an autopilot flies:
ArduPlane's L1 guidance (:mod:`planner.tracks.flight`) cuts and overshoots turns taken
at r_min. The check flies the mission's NAV waypoints as the autopilot would
and measures, per task, how close the flown path passes (and when), and per
vehicle the flown length and the flown clearance to every zone.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import shapely

from planner.assignment.objective import values_from_legs
from planner.assignment.problem import Problem
from planner.errors import PlanningError
from planner.frame import LocalFrame
from planner.plan_result import PlanResult, TaskFlight, VehicleFlight, VehiclePlan
from planner.scenario import Scenario
from planner.tracks.flight import fly


def check_flight(scenario: Scenario, problem: Problem, i: int, plan: VehiclePlan) -> VehicleFlight:
    """Fly vehicle i's waypoints (rows after the start, as its mission's NAV items) with
    its guidance, its tasks' acceptance radius as their param2 (0 elsewhere, as
    :func:`groundstation.mission_build.build_mission` writes them).

    A task must be passed within the mission's acceptance radius (the guidance's
    WP_RADIUS when that is 0).
    """
    vehicle = plan.vehicle
    mission = scenario.mission
    g = vehicle.guidance
    # Fly the mission as the vehicle holds it: positions at MISSION_ITEM_INT resolution, in
    # the vehicle's own frame around its home (seq 0, its start), as the simulator does.
    lat, lon = scenario.frame.to_geodetic(*np.asarray(plan.waypoints, dtype=float).T)
    lat, lon = _deg_e7(lat), _deg_e7(lon)
    home = LocalFrame(float(lat[0]), float(lon[0]))
    items = np.column_stack(home.to_local(lat[1:], lon[1:]))
    rows = [k - 1 for k in plan.task_waypoint_indices]  # NAV item index of each task
    param2 = np.zeros(len(items))
    param2[rows] = mission.acceptance_radius
    heading = vehicle.heading
    if heading is None:  # no heading given: it points at the first item
        heading = math.degrees(math.atan2(items[0][0], items[0][1])) % 360.0
    path = fly(items, (0.0, 0.0), heading, vehicle.speed, vehicle.max_turn_rate, g, param2)
    # The flown path back in the scenario's frame, for clearance and maps: the two frames
    # differ by a rotation, a scale and a shift to well under a metre over a mission's
    # extent, fitted on the waypoints (cheaper than projecting every sample).
    home_xy = np.vstack([[0.0, 0.0], items])
    to_scenario = _similarity(home_xy, np.asarray(plan.waypoints, dtype=float))
    path = dataclasses.replace(path, positions=to_scenario(path.positions))
    radius = mission.acceptance_radius if mission.acceptance_radius > 0 else g.wp_radius
    tasks = tuple(
        TaskFlight(
            task_id=tid,
            miss_m=_finite_or_inf(path.miss_m[r]),
            time_s=_finite_or_inf(path.closest_time_s[r]),
            radius_m=float(radius),
            completed_by=path.completed_by[r],
        )
        for tid, r in zip(plan.task_ids, rows, strict=True)
    )
    clearance = zone_clearance(scenario.zones, path.positions)
    return VehicleFlight(
        tasks=tasks,
        length_m=path.length,
        duration_s=path.duration,
        clearance_m=min(clearance.values(), default=math.inf),
        zone_clearance_m=clearance,
        objective=_flown_objective(problem, i, plan, tasks),
        completed=path.completed,
        path=path,
    )


def _flown_objective(
    problem: Problem, i: int, plan: VehiclePlan, tasks: tuple[TaskFlight, ...]
) -> float:
    """The objective of the tasks passed within their radius, at the flown arrival times
    (0 when a task is never reached)."""
    times = np.array([t.time_s for t in tasks])
    if not np.all(np.isfinite(times)):
        return 0.0
    legs = np.diff(np.concatenate([[0.0], times])) * plan.vehicle.speed
    values = values_from_legs(problem, i, plan.task_indices, legs)
    return float(sum(v for v, t in zip(values, tasks, strict=True) if t.within))


def _similarity(src: np.ndarray, dst: np.ndarray):
    """The least-squares map z -> a z + b (complex a: rotation and scale) taking src to dst."""
    zs = src[:, 0] + 1j * src[:, 1]
    zd = dst[:, 0] + 1j * dst[:, 1]
    if len(zs) < 2:
        a, b = 1.0 + 0j, zd[0] - zs[0]
    else:
        (a, b), *_ = np.linalg.lstsq(np.column_stack([zs, np.ones_like(zs)]), zd, rcond=None)

    def apply(xy: np.ndarray) -> np.ndarray:
        z = a * (xy[:, 0] + 1j * xy[:, 1]) + b
        return np.column_stack([z.real, z.imag])

    return apply


def _deg_e7(deg: np.ndarray) -> np.ndarray:
    """Degrees rounded to 1e-7, what MISSION_ITEM_INT carries (as the mission files do)."""
    return np.round(np.atleast_1d(deg) * 1e7) / 1e7


def _finite_or_inf(value: float) -> float:
    return float(value) if np.isfinite(value) else math.inf


def zone_clearance(zones: Sequence, positions: np.ndarray) -> dict[str, float]:
    """Min distance of the flown polyline ``positions`` to each zone (scenario zones, by
    id), m (0 where it enters one)."""
    if not zones or len(positions) == 0:
        return {}
    line = shapely.LineString(positions) if len(positions) > 1 else shapely.Point(positions[0])
    polys = [shapely.Polygon(z.polygon) for z in zones]
    return {z.id: float(d) for z, d in zip(zones, shapely.distance(line, polys), strict=True)}


def clearance_floor(scenario: Scenario) -> float:
    """The least distance (m) the flown path must keep from every zone (issue 11):
    ``safety_distance - max_deviation`` (the waypoint chords may lie ``max_deviation``
    inside the track, and the autopilot flies about the chords)."""
    return scenario.safety_distance - scenario.mission.max_deviation


@dataclasses.dataclass(frozen=True)
class ClearanceCut:
    """A zone a vehicle's flown path passes closer than the clearance floor."""

    vehicle_id: str
    zone_id: str
    clearance_m: float  # flown, m
    floor_m: float


def clearance_cuts(result: PlanResult, scenario: Scenario) -> tuple[ClearanceCut, ...]:
    """Every (vehicle, zone) whose flown clearance (``vehicles[].flight``) is below
    :func:`clearance_floor`, in vehicle then zone order."""
    floor = clearance_floor(scenario)
    return tuple(
        ClearanceCut(p.vehicle.id, zid, c, floor)
        for p in result.vehicles
        if p.flight is not None
        for zid, c in p.flight.zone_clearance_m.items()
        if c < floor
    )


class FlightCheckError(PlanningError):
    """The flight check found tasks passed outside their acceptance radius, or a flown
    path inside a zone's clearance floor."""


def flight_check_error(result: PlanResult, scenario: Scenario) -> str | None:
    """The one-line refusal of a plan the flight check fails (None when it passes): missed
    tasks first (:func:`misses_message`), then zones flown inside the floor
    (:func:`cuts_message`)."""
    if result.misses:
        cuts = clearance_cuts(result, scenario)
        n = len(cuts)
        more = f"; {n} zone{'s' if n > 1 else ''} flown inside the clearance floor too" if n else ""
        return misses_message(result.misses, more)
    cuts = clearance_cuts(result, scenario)
    return cuts_message(cuts) if cuts else None


def cuts_message(cuts: Sequence[ClearanceCut]) -> str:
    """One line naming the closest cut (vehicle, zone, flown clearance vs the floor) and how
    many there are."""
    worst = min(cuts, key=lambda c: c.clearance_m)
    more = f"; {len(cuts)} zones cut in all" if len(cuts) > 1 else ""
    return (
        f"vehicle {worst.vehicle_id}: flown {worst.clearance_m:.0f} m from zone {worst.zone_id}, "
        f"inside the clearance floor of {worst.floor_m:g} m (safety distance - max_deviation) "
        f"when its waypoints are flown by its guidance{more}; "
        "use --allow-misses to write the plan anyway"
    )


def misses_message(misses: Sequence[tuple[str, TaskFlight]], also: str = "") -> str:
    """One line naming the worst missed task (vehicle, task, miss) and how many there are."""
    vid, worst = max(misses, key=lambda m: m[1].miss_m)
    how = (
        f"passed {worst.miss_m:.0f} m from it" if math.isfinite(worst.miss_m) else "never flown to"
    )
    more = f"; {len(misses)} tasks missed in all" if len(misses) > 1 else ""
    return (
        f"vehicle {vid}: task {worst.task_id} {how} (acceptance radius "
        f"{worst.radius_m:g} m) when its waypoints are flown by its guidance{more}{also}; "
        "use --allow-misses to write the plan anyway"
    )
