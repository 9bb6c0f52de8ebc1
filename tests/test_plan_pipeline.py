"""plan_scenario end to end: consistent with each layer, deterministic, flyable, and on 4x12
as good as the proven optimum and the greedy baseline allow."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planner.assignment.exact import solve_exact
from planner.assignment.objective import leg_lengths, objective, objective_from_legs
from planner.assignment.problem import Problem
from planner.assignment.solve import solve
from planner.errors import PlanningError, UnreachableError
from planner.paths import cost_matrix
from planner.pipeline import STAGES, plan_scenario
from planner.scenario import NoFlyZone, Scenario
from tests.smooth_scenes import assert_measured_flyable


@pytest.fixture(scope="module")
def tiny_plan(tiny_scenario: Scenario):
    return plan_scenario(tiny_scenario)


@pytest.fixture(scope="module")
def paper_plan(paper_scenario: Scenario):
    return plan_scenario(paper_scenario, solver="auto", seed=0)


def test_stages_are_reported_in_order(tiny_scenario: Scenario) -> None:
    seen: list[str] = []
    result = plan_scenario(tiny_scenario, progress=seen.append)
    assert tuple(seen) == STAGES
    assert set(result.timings_s) == {*STAGES, "total"}
    assert result.timings_s["total"] >= sum(result.timings_s[s] for s in STAGES) * 0.99


def test_plan_agrees_with_each_layer(tiny_scenario: Scenario, tiny_plan) -> None:
    problem = Problem.from_scenario(tiny_scenario, cost_matrix(tiny_scenario))  # with turns
    routes = [p.task_indices for p in tiny_plan.vehicles]
    assert tuple(routes) == tiny_plan.assignment.routes
    assert tiny_plan.predicted_objective == pytest.approx(objective(problem, routes), rel=1e-12)
    assert sum(p.predicted_objective for p in tiny_plan.vehicles) == pytest.approx(
        tiny_plan.predicted_objective, rel=1e-9
    )
    assigned = [j for r in routes for j in r]
    unassigned = {t.id for j, t in enumerate(tiny_scenario.tasks) if j not in assigned}
    assert set(tiny_plan.unassigned) == unassigned == set(tiny_plan.unassigned_reasons)


def test_waypoints_start_at_the_vehicle_and_sit_on_every_task(tiny_scenario, tiny_plan) -> None:
    for plan in tiny_plan.vehicles:
        assert np.allclose(plan.waypoints[0], plan.vehicle.position)
        if not plan.has_tasks:
            continue
        on_task = plan.waypoints[list(plan.task_waypoint_indices)]
        tasks = np.array([tiny_scenario.tasks[j].position for j in plan.task_indices])
        assert np.allclose(on_task, tasks, atol=1e-6)
        assert list(plan.task_waypoint_indices) == sorted(plan.task_waypoint_indices)
        if tiny_scenario.mission.return_home:
            assert np.allclose(plan.waypoints[-1], plan.vehicle.position, atol=1.0)


def test_flown_objective_is_recomputed_from_the_waypoint_polyline(tiny_scenario, tiny_plan):
    problem = Problem.from_scenario(tiny_scenario, cost_matrix(tiny_scenario))
    total = 0.0
    for i, plan in enumerate(tiny_plan.vehicles):
        if not plan.has_tasks:
            assert plan.flown_objective == 0.0
            continue
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(plan.waypoints, axis=0).T))])
        legs = np.diff(np.concatenate([[0.0], along[list(plan.task_waypoint_indices)]]))
        flown = objective_from_legs(problem, i, plan.task_indices, legs)
        assert plan.flown_objective == pytest.approx(flown, rel=1e-12)
        assert plan.waypoint_length == pytest.approx(along[-1])
        total += flown
    assert tiny_plan.flown_objective == pytest.approx(total, rel=1e-12)
    # predicted counts the turns flown (planner.assignment.turn_cost), so the two agree closely
    assert tiny_plan.flown_objective == pytest.approx(tiny_plan.predicted_objective, rel=0.01)


def test_every_track_is_flyable_measured_independently(tiny_scenario, tiny_plan) -> None:
    # Re-measured on the samples (tests.smooth_scenes.measure_track), not by check_track:
    # smooth_route raises unless check_track passes, so asserting it here could not fail.
    for plan in tiny_plan.vehicles:
        if not plan.has_tasks:
            continue
        # measured here, not by check_track (which the smoothing has already passed)
        assert_measured_flyable(
            plan.track.points,
            plan.vehicle.r_min,
            tiny_scenario.safety_distance,
            tiny_scenario.zones,
            [tiny_scenario.tasks[j].position for j in plan.task_indices],
            plan.vehicle.heading_vector,
        )


def test_same_seed_same_plan(tiny_scenario: Scenario, tiny_plan) -> None:
    again = plan_scenario(tiny_scenario)
    assert again.assignment.routes == tiny_plan.assignment.routes
    assert again.flown_objective == tiny_plan.flown_objective
    for a, b in zip(again.vehicles, tiny_plan.vehicles, strict=True):
        assert np.array_equal(a.waypoints, b.waypoints)


def test_enclosed_task_is_reported_unreachable(tiny_scenario: Scenario) -> None:
    # Two facing U shapes around task d at (1500, -1500); the 100 m gaps between them close
    # once the zones grow by the 300 m safety distance.
    cx, cy = tiny_scenario.task("d").position
    west = (
        (-800, -800),
        (-50, -800),
        (-50, -600),
        (-600, -600),
        (-600, 600),
        (-50, 600),
        (-50, 800),
        (-800, 800),
    )
    east = tuple((-x, y) for x, y in reversed(west))
    zones = tuple(
        NoFlyZone(name, tuple((cx + x, cy + y) for x, y in shape))
        for name, shape in (("west", west), ("east", east))
    )
    walled = replace(tiny_scenario, zones=tiny_scenario.zones + zones)
    with pytest.raises(UnreachableError, match=r"task d cannot be reached"):
        plan_scenario(walled)


def test_track_longer_than_range_is_refused(tiny_scenario: Scenario, tiny_plan) -> None:
    # Vehicle 1's predicted route (with its turns, as the assignment's range test sees it)
    # fits in this range, its flyable (longer) track does not.
    plan = tiny_plan.vehicle("1")
    problem = Problem.from_scenario(tiny_scenario, cost_matrix(tiny_scenario))
    i = tiny_scenario.vehicles.index(plan.vehicle)
    predicted = float(np.sum(leg_lengths(problem, i, plan.task_indices)))
    assert plan.predicted_length < predicted < plan.track_length
    limit = (predicted + plan.track_length) / 2
    short = tuple(replace(v, range=limit) for v in tiny_scenario.vehicles)
    with pytest.raises(PlanningError, match=r"vehicle 1: its flyable track is .* range"):
        plan_scenario(replace(tiny_scenario, vehicles=short))


def test_paper_plan_is_bounded_by_the_exact_optimum_and_greedy(paper_scenario, paper_plan):
    # Properties, not the implementation's own numbers: a better solver must still pass.
    problem = Problem.from_scenario(paper_scenario, cost_matrix(paper_scenario))  # with turns
    pairwise = problem.pairwise()
    routes = [p.task_indices for p in paper_plan.vehicles]
    assert tuple(map(tuple, routes)) == paper_plan.assignment.routes
    # exact is the proven optimum of the pairwise model: no plan, this one included, beats it,
    # and no other solver finds a better pairwise plan
    optimum = objective(pairwise, solve_exact(pairwise))
    assert objective(pairwise, routes) <= optimum + 1e-9
    for name in ("greedy", "regret", "lns"):
        assert solve(pairwise, solver=name, seed=0).objective <= optimum + 1e-9
    # on the turn-aware model the plan is never below the greedy baseline, nor below the
    # exact pairwise plan made profitable there (auto polishes that plan)
    assert paper_plan.predicted_objective >= solve(problem, solver="greedy").objective - 1e-9
    assert paper_plan.predicted_objective >= solve(problem, solver="exact").objective - 1e-9
    assert paper_plan.predicted_objective == pytest.approx(objective(problem, routes), rel=1e-12)
    assert paper_plan.predicted_objective < objective(pairwise, routes)  # turns cost
    assert paper_plan.flown_objective == pytest.approx(paper_plan.predicted_objective, rel=0.005)
    assert paper_plan.unassigned == ()  # every one of the paper's 12 tasks is worth doing


def test_paper_assignment_is_deterministic_for_a_seed(paper_scenario, paper_plan) -> None:
    problem = Problem.from_scenario(paper_scenario, cost_matrix(paper_scenario))
    for seed in (0, 7):
        first = solve(problem, solver="auto", seed=seed)
        assert solve(problem, solver="auto", seed=seed) == first
    assert solve(problem, solver="auto", seed=0).routes == paper_plan.assignment.routes


@pytest.mark.parametrize("name", ["tiny_scenario", "paper_scenario"])
def test_where_exact_applies_the_default_solver_reaches_the_proven_optimum(name, request):
    # A property, not a number: on the model exact searches (pairwise legs), the default
    # solver's plan is worth exactly the optimum exact proves, whatever solver finds it.
    from planner.assignment.exact import fast_enough

    scenario = request.getfixturevalue(name)
    pairwise = Problem.from_scenario(scenario, cost_matrix(scenario)).pairwise()
    assert fast_enough(pairwise)
    optimum = objective(pairwise, solve_exact(pairwise))
    found = solve(pairwise, solver="auto", seed=0)
    assert found.objective == pytest.approx(optimum, rel=1e-9)
    assert found.objective >= solve(pairwise, solver="greedy").objective - 1e-9
