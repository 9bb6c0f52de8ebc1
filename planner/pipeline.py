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

import dataclasses
import itertools
import time
from collections.abc import Callable

import numpy as np

from planner.assign import SOLVERS, UnknownSolverError, solve
from planner.errors import PlanningError, UnreachableError
from planner.objective import leg_lengths, objective_from_legs
from planner.paths import CostMatrix, cost_matrix, unreachable_message
from planner.plan_result import PlanResult, VehiclePlan
from planner.problem import Problem
from planner.scenario import Scenario
from planner.tracks.flight_check import check_flight
from planner.tracks.flyable import flyable_track

STAGES = ("paths", "assign", "smooth", "fly")


def plan_scenario(
    scenario: Scenario,
    solver: str = "auto",
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> PlanResult:
    """Plan ``scenario`` end to end; the same scenario, solver and seed give the same plan.

    ``progress(stage)`` is called as each stage of :data:`STAGES` starts.
    Raises :class:`planner.errors.UnreachableError` / :class:`PlanningError`
    (naming the vehicle) when no valid plan can be made, e.g. a smoothed track
    longer than its vehicle's range.
    """
    if solver not in SOLVERS:  # before any work, not after the cost matrix
        names = ", ".join(sorted(SOLVERS))
        raise UnknownSolverError(f"unknown solver {solver!r}; choose one of: {names}")
    timings: dict[str, float] = {}
    t_start = time.perf_counter()

    def stage(name: str) -> float:
        if progress is not None:
            progress(name)
        return time.perf_counter()

    t0 = stage("paths")
    matrix = cost_matrix(scenario)
    why = unreachable_message(scenario, matrix)
    if why is not None:
        raise UnreachableError(why)
    timings["paths"] = time.perf_counter() - t0

    t0 = stage("assign")
    problem = Problem.from_scenario(scenario, matrix)  # with the turn model of its routes
    assignment = solve(problem, solver=solver, seed=seed)
    timings["assign"] = time.perf_counter() - t0

    t0 = stage("smooth")
    plans = tuple(
        _vehicle_plan(scenario, problem, matrix, i, assignment.routes[i])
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

    track, waypoints, on_task, _misses = flyable_track(scenario, vehicle, legs, flies_home, route)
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
        # with the turns flown on the legs (planner.turn_cost), as the assignment saw them
        predicted_objective=objective_from_legs(problem, i, route, leg_lengths(problem, i, route)),
        track=track,
        waypoints=waypoints,
        task_waypoint_indices=on_task,
        waypoint_length=waypoint_length,
        flown_leg_lengths=tuple(float(x) for x in flown_legs),
        flown_objective=objective_from_legs(problem, i, route, flown_legs),
        notes=tuple(track.notes),
    )


def _join(polylines: list[np.ndarray]) -> np.ndarray:
    """Concatenate polylines that share their junction points (each junction kept once)."""
    parts = [polylines[0]] + [p[1:] for p in polylines[1:]]
    return np.concatenate(parts, axis=0)
