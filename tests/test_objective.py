"""The docs/objective.md objective, term by term, against values computed by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planner.assignment.objective import (
    InvalidPlanError,
    arrival_times,
    objective,
    objective_from_legs,
    route_feasible,
    route_length,
    route_values,
    values_from_legs,
)
from planner.assignment.problem import Problem, ProblemError

INF = math.inf


def one_vehicle(**changes) -> Problem:
    """Vehicle 0 at 10 m/s, mu = 0.5/s. Task 0: 100 m from the start, G 10, eps 0.01, service 5 s.
    Task 1: 50 m after task 0 (160 m direct), G 20, eps 0; 120 m back home."""
    base = dict(
        speed=np.array([10.0]),
        cost_weight=np.array([0.5]),
        range=np.array([INF]),
        capable=np.array([[True, True]]),
        score=np.array([10.0, 20.0]),
        discount=np.array([0.01, 0.0]),
        window=np.array([[0.0, INF], [0.0, INF]]),
        service=np.array([5.0, 0.0]),
        start_dist=np.array([[100.0, 160.0]]),
        task_dist=np.array([[0.0, 50.0], [50.0, 0.0]]),
        home_dist=np.array([[100.0], [120.0]]),
        return_home=False,
    )
    base.update(changes)
    return Problem(**base)


V0 = 10 * math.exp(-0.01 * 10) - 0.5 * 10  # task 0 at t = 100 m / 10 m/s = 10 s
V1 = 20 - 0.5 * 20  # task 1 at t = 150 m / 10 + 5 s service of task 0 = 20 s


def test_discount_cost_and_service_time() -> None:
    p = one_vehicle()
    assert arrival_times(p, 0, [0, 1]) == pytest.approx([10.0, 20.0])
    assert route_values(p, 0, [0, 1]) == pytest.approx([V0, V1])
    assert objective(p, [[0, 1]]) == pytest.approx(V0 + V1)
    # the other order: task 1 at 16 s, task 0 at 16 + 5 s (task 1 has no service) = 21 s
    assert route_values(p, 0, [1, 0]) == pytest.approx(
        [20 - 0.5 * 16, 10 * math.exp(-0.21) - 0.5 * 21]
    )
    # service time of the *last* task does not delay anything
    assert route_values(p, 0, [0]) == pytest.approx([V0])


def test_capability_zero_or_one() -> None:
    p = one_vehicle(capable=np.array([[True, False]]))
    assert route_values(p, 0, [0, 1]) == pytest.approx([V0, 0.0])


@pytest.mark.parametrize(
    ("window", "expected"),
    [((0.0, 19.9), 0.0), ((20.1, 60.0), 0.0), ((20.0, 20.0), V1), ((15.0, 25.0), V1)],
)
def test_time_window_in_and_out(window: tuple[float, float], expected: float) -> None:
    p = one_vehicle(window=np.array([[0.0, INF], list(window)]))
    assert route_values(p, 0, [0, 1])[1] == pytest.approx(expected)


def test_range_exceeded_is_invalid() -> None:
    assert route_length(one_vehicle(), 0, [0, 1]) == pytest.approx(150.0)
    assert route_feasible(one_vehicle(range=np.array([150.0])), 0, [0, 1])
    short = one_vehicle(range=np.array([149.0]))
    assert not route_feasible(short, 0, [0, 1])
    with pytest.raises(InvalidPlanError, match="range"):
        objective(short, [[0, 1]])
    assert objective(short, [[0]]) == pytest.approx(V0)


def test_return_home_counts_the_leg_home_against_range() -> None:
    home = one_vehicle(return_home=True, range=np.array([269.0]))
    assert route_length(home, 0, [0, 1]) == pytest.approx(270.0)
    with pytest.raises(InvalidPlanError, match="range"):
        objective(home, [[0, 1]])
    ok = one_vehicle(return_home=True, range=np.array([270.0]))
    # the leg home costs range but not value
    assert objective(ok, [[0, 1]]) == pytest.approx(V0 + V1)


def test_invalid_plans_raise() -> None:
    p = one_vehicle()
    with pytest.raises(InvalidPlanError, match="twice"):
        objective(p, [[0, 1, 0]])
    with pytest.raises(InvalidPlanError, match="routes"):
        objective(p, [[0], []])
    with pytest.raises(InvalidPlanError, match="unreachable"):
        objective(one_vehicle(start_dist=np.array([[INF, 160.0]])), [[0]])
    two = one_vehicle(
        speed=np.array([10.0, 10.0]),
        cost_weight=np.array([0.5, 0.5]),
        range=np.array([INF, INF]),
        capable=np.ones((2, 2), dtype=bool),
        start_dist=np.array([[100.0, 160.0], [100.0, 160.0]]),
        home_dist=np.array([[100.0, 100.0], [120.0, 120.0]]),
    )
    with pytest.raises(InvalidPlanError, match="assigned twice"):
        objective(two, [[0], [0]])
    assert objective(two, [[0], [1]]) == pytest.approx(V0 + 20 - 0.5 * 16)


def test_empty_plan_is_zero() -> None:
    assert objective(one_vehicle(), [[]]) == 0.0


def test_flown_objective_from_leg_lengths() -> None:
    p = one_vehicle()
    # matrix legs give the predicted objective
    assert objective_from_legs(p, 0, [0, 1], [100.0, 50.0]) == pytest.approx(V0 + V1)
    # a flown track 10 m longer on the second leg: task 1 at 16 + 5 = 21 s
    assert values_from_legs(p, 0, [0, 1], [100.0, 60.0]) == pytest.approx([V0, 20 - 0.5 * 21])
    # a trailing leg home is accepted and ignored
    assert objective_from_legs(p, 0, [0, 1], [100.0, 60.0, 500.0]) == pytest.approx(
        V0 + 20 - 0.5 * 21
    )
    with pytest.raises(ValueError):
        objective_from_legs(p, 0, [0, 1], [100.0])


def test_problem_rejects_inconsistent_arrays() -> None:
    with pytest.raises(ProblemError, match="shape"):
        one_vehicle(score=np.array([1.0]))
    with pytest.raises(ProblemError, match="speed"):
        one_vehicle(speed=np.array([0.0]))


def test_from_scenario(tiny_scenario) -> None:
    tasks = list(tiny_scenario.tasks)
    tasks[0] = dataclasses.replace(tasks[0], requires="camera", time_window=(10.0, 500.0))
    vehicles = list(tiny_scenario.vehicles)
    vehicles[1] = dataclasses.replace(vehicles[1], capabilities=frozenset({"camera"}))
    scenario = dataclasses.replace(tiny_scenario, tasks=tuple(tasks), vehicles=tuple(vehicles))
    pts = np.array(scenario.points)
    lengths = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    p = Problem.from_scenario(scenario, lengths)
    n, m = len(vehicles), len(tasks)
    assert (p.n_vehicles, p.n_tasks) == (n, m)
    assert p.start_dist == pytest.approx(lengths[:n, n:])
    assert p.task_dist == pytest.approx(lengths[n:, n:])
    assert p.home_dist == pytest.approx(lengths[n:, :n])
    assert p.capable[:, 0].tolist() == [False, True]
    assert p.capable[:, 1:].all()
    assert p.window[0].tolist() == [10.0, 500.0]
    assert p.window[1].tolist() == [0.0, INF]
    assert p.return_home is scenario.mission.return_home
    assert p.range.tolist() == [v.range for v in vehicles]
    with pytest.raises(ProblemError, match="shape"):
        Problem.from_scenario(scenario, lengths[:-1, :-1])


@pytest.mark.parametrize("seed", range(5))
def test_every_vectorised_value_form_equals_the_one_formula(seed) -> None:
    # pso's batch values, exact's single-task bounds and the broadcast value_at are all
    # derived from planner.assignment.objective.task_value; held equal here, element by element, to
    # scalar calls and to the paper's formula written out with math.exp.
    from planner.assignment.exact import single_task_bounds
    from planner.assignment.objective import task_value, value_at
    from planner.assignment.problem import random_problem
    from planner.assignment.pso import _values

    rng = np.random.default_rng(seed)
    p = random_problem(rng, 3, 9, windows=True, capabilities=True)
    p = dataclasses.replace(p, cost_weight=rng.uniform(0.0, 0.05, 3))
    q, n = 6, p.n_vehicles
    tasks = rng.integers(0, p.n_tasks, (q, n))
    t = rng.uniform(0.0, 4000.0, (q, n))
    t[0, 0] = INF  # an unreachable task: value <= 0, never nan
    batch = _values(p, tasks, t)
    for a in range(q):
        for i in range(n):
            j, tt = int(tasks[a, i]), float(t[a, i])
            scalar = float(value_at(p, i, j, tt))
            assert batch[a, i] == scalar
            inside = p.capable[i, j] and p.window[j, 0] <= tt <= p.window[j, 1]
            if math.isfinite(tt):
                by_hand = p.score[j] * math.exp(-p.discount[j] * tt) - p.cost_weight[i] * tt
                assert scalar == pytest.approx(by_hand if inside else 0.0, rel=1e-12)
            assert not math.isnan(scalar) and (scalar <= 0 or inside)
    assert task_value(10.0, 0.0, 0.0, INF) == 10.0  # mu = 0: no inf * 0
    # exact's bound: the best direct flight of any vehicle (no earlier than the window opens)
    direct = np.maximum(p.start_dist / p.speed[:, None], p.window[:, 0][None, :])
    for j, bound in enumerate(single_task_bounds(p)):
        best = max(float(value_at(p, i, j, direct[i, j])) for i in range(n))
        assert bound == pytest.approx(max(best, 0.0), rel=1e-12)
