"""The planning pipeline, the paper's three layers in order, on one scenario.

1. path prediction: the cost matrix of safe shortest paths (paper section 2);
2. task assignment: who does which task in which order (section 3);
3. track smoothing and sampling: a flyable B-spline per vehicle (section 4),
   sampled into as few waypoints as keep within ``mission.max_deviation``;
4. the flight check: each vehicle's waypoints flown by its autopilot's guidance
   (:mod:`planner.tracks.flight_check`), per task the miss distance and arrival time.

Pure computation: no files, no MAVLink. :func:`plan_scenario` returns a
:class:`planner.plan_result.PlanResult`; the ground station writes it out.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import time
from collections.abc import Callable, Iterator

import numpy as np

from planner.assignment import registry, solve
from planner.assignment.budget import check_time_limit
from planner.assignment.objective import leg_lengths, objective_from_legs
from planner.assignment.problem import Problem
from planner.errors import PlanningError, UnreachableError
from planner.landing import approach_point
from planner.paths import CostMatrix, PathPlanner, Route, cost_matrix, unreachable_message
from planner.paths.path_planner import scenario_planner
from planner.plan_result import PlanResult, VehiclePlan
from planner.scenario import Scenario, Vehicle
from planner.tracks.flight_check import check_flight
from planner.tracks.flyable import flyable_track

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
    clock = _Clock(progress)
    with clock.stage("paths"):
        matrix = cost_matrix(scenario)
        why = unreachable_message(scenario, matrix)
        if why is not None:
            raise UnreachableError(why)
    with clock.stage("assign"):
        problem = Problem.from_scenario(scenario, matrix)  # with the turn model of its routes
        assignment = solve(problem, solver=solver, seed=seed, time_limit_s=time_limit_s)
    with clock.stage("smooth"):
        # mission.end: land routes each way home to an approach waypoint off the grid of points
        paths = scenario_planner(scenario) if scenario.mission.end == "land" else None
        plans = tuple(
            _vehicle_plan(scenario, problem, matrix, i, assignment.routes[i], paths)
            for i in range(len(scenario.vehicles))
        )
    with clock.stage("fly"):
        plans = tuple(
            dataclasses.replace(p, flight=check_flight(scenario, problem, i, p))
            if p.has_tasks
            else p
            for i, p in enumerate(plans)
        )
    unassigned = sorted(assignment.unassigned)
    return PlanResult(
        scenario_name=scenario.name,
        assignment=assignment,
        vehicles=plans,
        predicted_objective=float(assignment.objective),
        flown_objective=float(sum(p.flown_objective for p in plans)),
        unassigned=tuple(scenario.tasks[j].id for j in unassigned),
        unassigned_reasons={scenario.tasks[j].id: assignment.unassigned[j] for j in unassigned},
        timings_s=clock.timings(),
        problem=problem,
    )


class _Clock:
    """Each stage's wall time (s), and the total since the clock was made."""

    def __init__(self, progress: Callable[[str], None] | None) -> None:
        self._progress = progress
        self._start = time.perf_counter()
        self._timings: dict[str, float] = {}

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        if self._progress is not None:
            self._progress(name)
        t0 = time.perf_counter()
        yield
        self._timings[name] = time.perf_counter() - t0

    def timings(self) -> dict[str, float]:
        return {**self._timings, "total": time.perf_counter() - self._start}


def _vehicle_plan(
    scenario: Scenario,
    problem: Problem,
    matrix: CostMatrix,
    i: int,
    route: tuple[int, ...],
    paths: PathPlanner | None = None,
) -> VehiclePlan:
    """Vehicle i's plan along its assigned ``route`` (task indices): the predicted legs, the
    flyable track and its waypoints (:func:`flyable_track`), and the objective flown.

    With ``mission.end: land`` the way home ends at the landing's approach waypoint
    (:func:`planner.landing.approach_point`, routed by ``paths``) and the waypoints end with
    the straight final leg from it to the start (the NAV_LAND item)."""
    vehicle = scenario.vehicles[i]
    if not route:
        return _idle_plan(vehicle)
    flies_home = scenario.mission.flies_home
    final: Route | None = None
    if scenario.mission.end == "land":
        legs, final = _landing_legs(scenario, matrix, i, route, paths)
    else:
        legs = _legs(scenario, matrix, i, route, flies_home)
    predicted = float(sum(float(leg.length) for leg in legs))
    track, waypoints, on_task, _misses = flyable_track(scenario, vehicle, legs, flies_home, route)
    waypoints = np.asarray(waypoints, dtype=float)
    track_length = float(track.length)
    if final is not None:  # the final leg: approach waypoint -> home (NAV_LAND)
        waypoints = np.vstack([waypoints, final.points[-1:]])
        predicted += float(final.length)
        track_length += float(final.length)
        legs = [*legs, final]
    on_task = tuple(int(k) for k in on_task)
    if len(on_task) != len(route):
        raise PlanningError(
            f"vehicle {vehicle.id}: sampling placed {len(on_task)} waypoints on its "
            f"{len(route)} tasks"
        )
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(waypoints, axis=0).T))])
    flown_legs = np.diff(np.concatenate([[0.0], along[list(on_task)]]))
    _check_range(vehicle, max(float(along[-1]), track_length), predicted)
    return VehiclePlan(
        vehicle=vehicle,
        task_indices=tuple(route),
        task_ids=tuple(scenario.tasks[j].id for j in route),
        route_points=_join([np.asarray(leg.points, dtype=float) for leg in legs]),
        predicted_length=predicted,
        # with the turns flown on the legs (assignment.turn_cost), as the assignment saw them
        predicted_objective=objective_from_legs(problem, i, route, leg_lengths(problem, i, route)),
        track=track,
        waypoints=waypoints,
        task_waypoint_indices=on_task,
        waypoint_length=float(along[-1]),
        flown_leg_lengths=tuple(float(x) for x in flown_legs),
        flown_objective=objective_from_legs(problem, i, route, flown_legs),
        notes=tuple(track.notes),
    )


def _idle_plan(vehicle) -> VehiclePlan:
    """The plan of a vehicle without tasks: it stays where it starts."""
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


def _legs(
    scenario: Scenario, matrix: CostMatrix, i: int, route: tuple[int, ...], flies_home: bool
) -> list:
    """Vehicle i's predicted legs: start -> each task of ``route`` (-> home)."""
    n = len(scenario.vehicles)
    # Point indices in scenario.points order: vehicle starts, then tasks.
    stops = [i, *(n + j for j in route)]
    if flies_home:
        stops.append(i)
    return [matrix.route(a, b) for a, b in itertools.pairwise(stops)]


def _landing_legs(
    scenario: Scenario,
    matrix: CostMatrix,
    i: int,
    route: tuple[int, ...],
    paths: PathPlanner | None,
) -> tuple[list, Route]:
    """Vehicle i's legs for ``mission.end: land``: start -> each task of ``route`` -> the
    approach waypoint (a safe route), and the straight final leg approach -> start."""
    vehicle = scenario.vehicles[i]
    last = scenario.tasks[route[-1]].position
    approach = approach_point(scenario, vehicle, last)
    planner = paths if paths is not None else scenario_planner(scenario)
    legs = [*_legs(scenario, matrix, i, route, False), planner.route(last, approach)]
    final = np.array([approach, vehicle.position], dtype=float)
    return legs, Route(final, float(np.hypot(*(final[1] - final[0]))))


def _check_range(vehicle: Vehicle, flown_length: float, predicted: float) -> None:
    """Refuse a track the vehicle cannot fly: the aircraft flies about the curve, longer
    than the chords between its waypoints, so ``flown_length`` is the longer of the two."""
    if flown_length > vehicle.range:
        raise PlanningError(
            f"vehicle {vehicle.id}: its flyable track is {flown_length / 1000:.2f} km, "
            f"longer than its range of {vehicle.range / 1000:.2f} km "
            f"(predicted route {predicted / 1000:.2f} km)"
        )


def _join(polylines: list[np.ndarray]) -> np.ndarray:
    """Concatenate polylines that share their junction points (each junction kept once)."""
    parts = [polylines[0]] + [p[1:] for p in polylines[1:]]
    return np.concatenate(parts, axis=0)
