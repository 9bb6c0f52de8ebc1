"""The planning pipeline, the paper's three layers in order, on one scenario.

1. path prediction: the cost matrix of safe shortest paths (paper section 2);
2. task assignment: who does which task in which order (section 3);
3. track smoothing and sampling: a flyable B-spline per vehicle (section 4),
   sampled into as few waypoints as keep within ``mission.max_deviation``;
4. the flight check: each vehicle's waypoints flown by its autopilot's guidance
   (:mod:`planner.flight_check`), per task the miss distance and arrival time.

Pure computation: no files, no MAVLink. :func:`plan_scenario` returns a
:class:`planner.plan_result.PlanResult`; the ground station writes it out.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import time
from collections.abc import Callable

import numpy as np
import shapely

from planner.assignment import registry, solve
from planner.assignment.budget import check_time_limit
from planner.assignment.objective import leg_lengths, objective_from_legs
from planner.assignment.problem import Problem
from planner.errors import PlanningError, UnreachableError
from planner.flight import WP_RADIUS, FlownPath, Guidance, fly
from planner.flight_check import check_flight, clearance_floor, zone_clearance
from planner.paths import CostMatrix, PathPlanner, scenario_planner, unreachable_message
from planner.plan_result import PlanResult, VehiclePlan
from planner.sample import sample_waypoints
from planner.scenario import Scenario, Vehicle
from planner.smooth import smooth_route
from planner.track import Track
from planner.turns import planned_radius, run_in_length

STAGES = ("paths", "assign", "smooth", "fly")


def plan_scenario(
    scenario: Scenario,
    solver: str = "auto",
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    time_limit_s: float | None = None,
) -> PlanResult:
    """Plan ``scenario`` end to end; the same scenario, solver and seed give the same plan.

    ``progress(stage)`` is called as each stage of :data:`STAGES` starts.
    Raises :class:`planner.errors.UnreachableError` / :class:`PlanningError`
    (naming the vehicle) when no valid plan can be made, e.g. a smoothed track
    longer than its vehicle's range.
    """
    registry.get(solver)  # an unknown solver or bad time limit fails before any work
    if time_limit_s is not None:
        check_time_limit(time_limit_s)
    timings: dict[str, float] = {}
    t_start = time.perf_counter()

    def stage(name: str) -> float:
        if progress is not None:
            progress(name)
        return time.perf_counter()

    t0 = stage("paths")
    # Keep the planner (its grown zones and visibility graph) for the smoothing stage.
    planner = scenario_planner(scenario)
    matrix = planner.cost_matrix(scenario.points)
    why = unreachable_message(scenario, matrix)
    if why is not None:
        raise UnreachableError(why)
    timings["paths"] = time.perf_counter() - t0

    t0 = stage("assign")
    problem = Problem.from_scenario(scenario, matrix)  # with the turn model of its routes
    assignment = solve(problem, solver=solver, seed=seed, time_limit_s=time_limit_s)
    timings["assign"] = time.perf_counter() - t0

    t0 = stage("smooth")
    plans = tuple(
        _vehicle_plan(scenario, problem, matrix, planner, i, assignment.routes[i])
        for i in range(len(scenario.vehicles))
    )
    timings["smooth"] = time.perf_counter() - t0

    t0 = stage("fly")
    plans = tuple(
        dataclasses.replace(p, flight=check_flight(scenario, problem, i, p)) if p.has_tasks else p
        for i, p in enumerate(plans)
    )
    timings["fly"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start

    unassigned = sorted(assignment.unassigned)
    return PlanResult(
        scenario_name=scenario.name,
        assignment=assignment,
        vehicles=plans,
        predicted_objective=float(assignment.objective),
        flown_objective=float(sum(p.flown_objective for p in plans)),
        unassigned=tuple(scenario.tasks[j].id for j in unassigned),
        unassigned_reasons={scenario.tasks[j].id: assignment.unassigned[j] for j in unassigned},
        timings_s=timings,
        problem=problem,
    )


def _vehicle_plan(
    scenario: Scenario,
    problem: Problem,
    matrix: CostMatrix,
    planner: PathPlanner,
    i: int,
    route: tuple[int, ...],
) -> VehiclePlan:
    vehicle = scenario.vehicles[i]
    n = len(scenario.vehicles)
    if not route:
        start = np.array([vehicle.position], dtype=float)
        return VehiclePlan(
            vehicle=vehicle,
            task_indices=(),
            task_ids=(),
            route_points=start,
            predicted_length=0.0,
            predicted_objective=0.0,
            waypoints=start,
        )
    # Point indices in scenario.points order: vehicle starts, then tasks.
    stops = [i, *(n + j for j in route)]
    flies_home = scenario.mission.flies_home
    if flies_home:
        stops.append(i)
    legs = [matrix.route(a, b) for a, b in itertools.pairwise(stops)]
    predicted_legs = [float(leg.length) for leg in legs]
    route_points = _join([np.asarray(leg.points, dtype=float) for leg in legs])

    track, waypoints, on_task, _misses = flyable_track(
        scenario, vehicle, legs, planner, flies_home, route
    )
    waypoints = np.asarray(waypoints, dtype=float)
    on_task = tuple(int(k) for k in on_task)
    if len(on_task) != len(route):
        raise PlanningError(
            f"vehicle {vehicle.id}: sampling placed {len(on_task)} waypoints on its "
            f"{len(route)} tasks"
        )
    seg = np.hypot(*np.diff(waypoints, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(seg)])
    flown_legs = np.diff(np.concatenate([[0.0], along[list(on_task)]]))
    waypoint_length = float(along[-1])
    # The aircraft flies about the curve, which is longer than the chords between waypoints.
    flown_length = max(waypoint_length, float(track.length))
    if flown_length > vehicle.range:
        raise PlanningError(
            f"vehicle {vehicle.id}: its flyable track is {flown_length / 1000:.2f} km, "
            f"longer than its range of {vehicle.range / 1000:.2f} km "
            f"(predicted route {sum(predicted_legs) / 1000:.2f} km)"
        )
    return VehiclePlan(
        vehicle=vehicle,
        task_indices=tuple(route),
        task_ids=tuple(scenario.tasks[j].id for j in route),
        route_points=route_points,
        predicted_length=float(sum(predicted_legs)),
        # with the turns flown on the legs (assignment.turn_cost), as the assignment saw them
        predicted_objective=objective_from_legs(problem, i, route, leg_lengths(problem, i, route)),
        track=track,
        waypoints=waypoints,
        task_waypoint_indices=on_task,
        waypoint_length=waypoint_length,
        flown_leg_lengths=tuple(float(x) for x in flown_legs),
        flown_objective=objective_from_legs(problem, i, route, flown_legs),
        notes=tuple(track.notes),
    )


#: A task flown farther off than this fraction of its acceptance radius gets a longer run-in.
RETRY_MISS_FRACTION = 0.8
#: Factor on a task's run-in per retry, and the retries (a closed loop: fly, lengthen, re-smooth).
RETRY_RUN_IN_FACTOR = 1.6
MAX_RETRIES = 3
#: Time step of the closed loop's flights, s: twice the flight check's 0.1 s, measured within
#: 8 m of it on the paper and 20x200 scenarios (hence the retry margins), at a third the cost.
LOOP_DT = 0.2
#: A zone the loop's flight passes closer than the clearance floor plus this (m) gets more
#: clearance: the loop's coarser flight and the check's differ by a few metres.
LOOP_CLEARANCE_MARGIN = 10.0
#: Where the flown path cuts the floor, the track is rebuilt keeping its clearance at the cut
#: plus this factor times the shortfall (the flown path moves out by less than the track),
#: and at least LOOP_CLEARANCE_MARGIN more than the round before.
RETRY_CLEARANCE_FACTOR = 1.5
#: The way home is flown by the loop where its waypoint line comes within this many L1
#: distances of a zone's clearance floor (measured: the flown path keeps within 0.25 L1 of
#: the waypoint line on the paper and random scenarios).
HOME_FLY_L1 = 1.0


@dataclasses.dataclass(frozen=True)
class _Attempt:
    """One round of the closed loop: the track, its waypoints and how they were flown."""

    track: Track
    waypoints: np.ndarray
    on_task: tuple[int, ...]
    miss: np.ndarray  # closest approach per task, m
    clearance: dict[str, float]  # zone id -> flown clearance, m
    score: tuple[int, float, float]  # failures, shortfall below the floors (m), worst miss


def flyable_track(
    scenario: Scenario,
    vehicle: Vehicle,
    legs: list,
    planner: PathPlanner,
    flies_home: bool,
    route: tuple[int, ...],
) -> tuple[Track, np.ndarray, tuple[int, ...], np.ndarray]:
    """The vehicle's track, its waypoints, the waypoint index on each task, and each task's
    closest approach when the vehicle's guidance flies them (:func:`planner.flight.fly` at
    ``LOOP_DT``, up to the item after the last task, and the way home too where it passes
    near a zone (:func:`_flight_end`); task items with param2 = ``mission.acceptance_radius``).

    Closed loop (at most ``MAX_RETRIES`` re-smoothings; the best flight is kept: fewest
    tasks outside the radius plus zones flown inside the clearance floor
    (:func:`planner.flight_check.clearance_floor` + ``LOOP_CLEARANCE_MARGIN``), then the
    smallest shortfall below the floor, then the smallest worst miss):

    - where a task is flown farther off than ``RETRY_MISS_FRACTION`` of the acceptance
      radius, its run-in is lengthened by ``RETRY_RUN_IN_FACTOR``;
    - where the flown path comes closer to a zone than the floor (the autopilot cuts the
      corners of the waypoint polyline around a zone, or overshoots a turn near one, and
      the chords already lie up to ``max_deviation`` inside the curve), the track is
      rebuilt keeping more clearance from the zones: the track's clearance at the cut plus
      ``RETRY_CLEARANCE_FACTOR`` times the shortfall, at least ``LOOP_CLEARANCE_MARGIN``
      more each round, as far as the stops leave room.

    A task still passed outside its radius, or a zone still flown inside the floor, is named
    in the track's notes with the flown numbers (the flight check then refuses the plan).
    """
    mission = scenario.mission
    floor = clearance_floor(scenario) + LOOP_CLEARANCE_MARGIN
    polys = [shapely.Polygon(z.polygon) for z in scenario.zones]
    union = shapely.union_all(polys) if polys else None
    guidance = getattr(vehicle, "guidance", None) or Guidance()
    reach = HOME_FLY_L1 * guidance.l1_distance(vehicle.speed)  # how far the flight may stray
    room = _clearance_room(scenario, vehicle, route, union)
    scale = [1.0] * len(route)
    extra = 0.0
    best: _Attempt | None = None
    for attempt in range(MAX_RETRIES + 1):
        try:
            track = _smooth(scenario, vehicle, legs, planner, flies_home, route, scale, extra)
        except PlanningError:
            if best is None:
                raise
            break  # a retry asked for more than the geometry allows: keep the best so far
        waypoints, on_task = sample_waypoints(track, mission.max_deviation)
        upto = _flight_end(waypoints, on_task, union, floor + reach)
        miss, flown = _loop_flight(vehicle, waypoints[:upto], on_task, mission.acceptance_radius)
        # Only zones near the waypoint line can be flown inside the floor (cheaper than all).
        line = shapely.LineString(np.asarray(waypoints, dtype=float)[:upto])
        near = shapely.distance(line, polys) < floor + reach if polys else []
        clearance = zone_clearance(
            [z for z, close in zip(scenario.zones, near, strict=True) if close], flown.positions
        )
        cut = {z: c for z, c in clearance.items() if c < floor}
        score = (
            int((miss > mission.acceptance_radius).sum()) + len(cut),
            float(sum(floor - c for c in cut.values())),
            float(miss.max(initial=0.0)),
        )
        if best is None or score < best.score:
            best = _Attempt(track, waypoints, on_task, miss, clearance, score)
        late = miss > RETRY_MISS_FRACTION * mission.acceptance_radius
        wider = extra
        if cut:
            # The track's own clearance where the flown path cuts, plus the shortfall: the
            # cut may be an overshoot on a turn that passes the zone with room to spare.
            want = max(
                _track_clearance_at(scenario, z, flown.positions, track.points)
                + RETRY_CLEARANCE_FACTOR * (floor - c)
                for z, c in cut.items()
            )
            base = scenario.safety_distance + mission.max_deviation
            wider = min(room, max(extra + LOOP_CLEARANCE_MARGIN, want - base))
        if (not late.any() and wider <= extra) or attempt == MAX_RETRIES:
            break
        scale = [s * RETRY_RUN_IN_FACTOR if bad else s for s, bad in zip(scale, late, strict=True)]
        extra = max(extra, wider)
    track, miss = best.track, best.miss
    off = [
        f"task {scenario.tasks[j].id} is flown {m:.0f} m off (acceptance radius "
        f"{mission.acceptance_radius:g} m): no room for a run-in the guidance settles on"
        for j, m in zip(route, miss, strict=True)
        if m > mission.acceptance_radius
    ]
    off += [
        f"zone {z} is flown {c:.0f} m from (floor {clearance_floor(scenario):g} m): the "
        "autopilot cuts the waypoints' corners and no wider track fits"
        for z, c in best.clearance.items()
        if c < clearance_floor(scenario)
    ]
    if off:
        track = dataclasses.replace(track, notes=(*track.notes, *off))
    return track, np.asarray(best.waypoints, dtype=float), tuple(int(k) for k in best.on_task), miss


def _clearance_room(
    scenario: Scenario, vehicle: Vehicle, route: tuple[int, ...], union: shapely.Geometry | None
) -> float:
    """How much clearance (m) the track may keep beyond ``safety_distance + max_deviation``:
    the track passes exactly through the start and the tasks, so no more than the stop
    nearest a zone leaves (inf without zones)."""
    if union is None:
        return math.inf
    stops = [vehicle.position, *(scenario.tasks[j].position for j in route)]
    closest = float(min(shapely.distance(union, shapely.points(stops))))
    return max(0.0, closest - scenario.safety_distance - scenario.mission.max_deviation)


def _flight_end(
    waypoints: np.ndarray,
    on_task: tuple[int, ...],
    union: shapely.Geometry | None,
    near: float,
) -> int:
    """How many waypoint rows the loop flies: up to the item after the last task (what comes
    later cannot change how the tasks are passed), or all of them (the way home) where the
    rest of the waypoint line comes within ``near`` m of the zones ``union`` (the floor plus
    ``HOME_FLY_L1`` L1 distances: the flown path keeps within about 0.25 L1 of its waypoint
    line)."""
    end = min(len(waypoints), on_task[-1] + 2) if on_task else len(waypoints)
    if end >= len(waypoints) or union is None:
        return end
    rest = shapely.LineString(np.asarray(waypoints, dtype=float)[end - 1 :])
    return len(waypoints) if float(shapely.distance(rest, union)) < near else end


def _track_clearance_at(
    scenario: Scenario, zone_id: str, flown: np.ndarray, track_points: np.ndarray
) -> float:
    """The track's distance (m) to zone ``zone_id`` where the flown path comes closest to it:
    at the track sample nearest that flown point."""
    zone = shapely.Polygon(next(z.polygon for z in scenario.zones if z.id == zone_id))
    x = flown[int(np.argmin(shapely.distance(shapely.points(flown), zone)))]
    q = track_points[int(np.argmin(np.hypot(*(track_points - x).T)))]
    return float(shapely.distance(shapely.Point(q), zone))


def _loop_flight(
    vehicle: Vehicle, waypoints: np.ndarray, on_task: tuple[int, ...], acceptance: float
) -> tuple[np.ndarray, FlownPath]:
    """Closest approach (m, inf if never reached) to each task when the vehicle's guidance
    flies the mission items ``waypoints[1:]`` from its start, and the flown path."""
    wp = np.asarray(waypoints, dtype=float)
    acc = np.zeros(len(wp))
    acc[list(on_task)] = acceptance
    if vehicle.heading is not None:
        heading = float(vehicle.heading)
    else:  # no heading given: it sets off towards the first item
        heading = math.degrees(math.atan2(wp[1, 0] - wp[0, 0], wp[1, 1] - wp[0, 1]))
    guidance = getattr(vehicle, "guidance", None) or Guidance()
    flown = fly(
        wp[1:],
        (float(wp[0, 0]), float(wp[0, 1])),
        heading,
        vehicle.speed,
        vehicle.max_turn_rate,
        guidance,
        acceptance=acc[1:],
        wp_radius=getattr(guidance, "wp_radius", WP_RADIUS),
        dt=LOOP_DT,
    )
    miss = np.array([flown.miss_m[k - 1] for k in on_task], dtype=float)
    return np.where(np.isfinite(miss), miss, np.inf), flown


def _smooth(
    scenario: Scenario,
    vehicle: Vehicle,
    legs: list,
    planner: PathPlanner,
    flies_home: bool,
    route: tuple[int, ...],
    run_in_scale: list[float] | None = None,
    extra: float = 0.0,
) -> Track:
    """Smooth one vehicle's legs, keeping room for the waypoint chords (and ``extra`` m more,
    where the closed loop found the flown path cutting the clearance floor).

    The sampled waypoints may lie up to ``max_deviation`` inside the curve, so the
    curve is first built ``max_deviation`` (+ ``extra``) further from the zones than the
    safety distance: then the waypoint line keeps the safety distance too. Where a
    stop lies closer than that to a zone, or no such curve exists, the curve keeps
    exactly the safety distance and a note says so; with ``extra`` > 0 it raises
    :class:`PlanningError` instead (the loop keeps its earlier attempt).
    """
    smooth = functools.partial(
        smooth_route,
        legs,
        vehicle_id=vehicle.id,
        r_min=vehicle.r_min,
        zones=scenario.zones,
        start_heading=vehicle.heading_vector,
        planner=planner,
        return_home=flies_home,
        task_ids=[scenario.tasks[j].id for j in route],
        turn_radius=planned_radius(vehicle),
        run_in=functools.partial(run_in_length, vehicle),
        run_in_scale=run_in_scale,
    )
    margin = scenario.mission.max_deviation
    if scenario.zones and margin + extra > 0:
        stops = [vehicle.position, *(scenario.tasks[j].position for j in route)]
        zones = shapely.union_all([shapely.Polygon(z.polygon) for z in scenario.zones])
        closest = float(min(shapely.distance(zones, shapely.points(stops))))
        wide = scenario.safety_distance + margin + extra
        if closest >= wide:
            try:
                return smooth(safety_distance=wide)
            except PlanningError:
                if extra > 0:  # the loop's retry: no worse fallback, it keeps its best
                    raise
        elif extra > 0:
            raise PlanningError(f"vehicle {vehicle.id}: no room for {wide:g} m clearance")
        track = smooth(safety_distance=scenario.safety_distance)
        note = (
            f"track keeps {scenario.safety_distance:g} m from the zones but not the extra "
            f"{margin:g} m for waypoint chords: the waypoint line may pass up to {margin:g} m "
            "inside the safety distance"
        )
        return dataclasses.replace(track, notes=(*track.notes, note))
    return smooth(safety_distance=scenario.safety_distance)


def _join(polylines: list[np.ndarray]) -> np.ndarray:
    """Concatenate polylines that share their junction points (each junction kept once)."""
    parts = [polylines[0]] + [p[1:] for p in polylines[1:]]
    return np.concatenate(parts, axis=0)
