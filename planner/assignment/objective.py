"""The mission objective of docs/objective.md, exactly; the one evaluator every solver trusts.

For vehicle i with ordered tasks j_1..j_k, d_m is the length flown from the
start to j_m along the route and

    t_m = d_m / speed_i + sum(service of j_1..j_{m-1})
    value(i, j_m) = Theta * (G_j exp(-eps_j t_m) - mu_i t_m)      (paper section 3.1)

Theta is 1 when vehicle i has the capability j requires and t_m lies in j's
time window (both ends included; a vehicle does not wait for a window to
open), else 0. A route is *feasible* when every leg is reachable, no task
appears twice and its length (plus the leg home when ``return_home``) is at
most the vehicle's range. :func:`objective` raises :class:`InvalidPlanError`
for a plan that is not feasible; it never returns a number for one.

The same code evaluates predicted and flown objectives:
:func:`values_from_legs` takes per-leg lengths instead of the matrix.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.assignment.problem import Problem
from planner.errors import MavplanError

# Relative slack on the range test so that a route exactly at its range is not
# rejected by round-off in the summation order.
RANGE_RTOL = 1e-9


class InvalidPlanError(MavplanError):
    """A plan breaks a hard constraint (a task twice, range exceeded, an unreachable leg)."""


def task_value(score, discount, cost_weight, t):
    """``G exp(-eps t) - mu t`` (paper section 3.1), broadcast: a task's value at time ``t``
    before Theta. The one place the formula is written; every solver derives from it."""
    # an unreachable task arrives at t = inf: clip so the arithmetic stays finite (the value is
    # then <= 0 or outside the window, so no solver takes it)
    t = np.minimum(np.asarray(t, dtype=float), 1e18)
    with np.errstate(invalid="ignore", over="ignore"):
        return decayed_score(score, discount, t) - cost_weight * t


def decayed_score(score, discount, t):
    """``G exp(-eps t)``: the decaying part of :func:`task_value` (a delay of s scales it by
    ``exp(-eps s)``, which the O(1) insertion deltas of :mod:`.insertion` use)."""
    return score * np.exp(-discount * np.minimum(t, 1e18))


def value_at(problem: Problem, vehicle, tasks, t) -> np.ndarray:
    """Value (docs/objective.md) of ``vehicle`` doing ``tasks`` at times ``t``, ignoring the route:
    ``Theta * task_value`` with Theta from capability and window (both ends included).

    ``vehicle`` is an index or an index array; ``vehicle``, ``tasks`` and ``t`` broadcast
    (e.g. ``vehicle = arange(N)[None, :]`` with (Q, N) tasks and times).
    """
    tasks = np.asarray(tasks)
    t = np.asarray(t, dtype=float)
    win = problem.window[tasks]
    theta = problem.capable[vehicle, tasks] & (t >= win[..., 0]) & (t <= win[..., 1])
    raw = task_value(problem.score[tasks], problem.discount[tasks], problem.cost_weight[vehicle], t)
    return np.where(theta, raw, 0.0)


def leg_lengths(problem: Problem, vehicle: int, route: Sequence[int]) -> np.ndarray:
    """Lengths of start->j_1, j_1->j_2, ..., and, when ``return_home``, j_k->start.

    With a turn model (``problem.turns``) each leg also carries the turns flown on it
    (:mod:`planner.assignment.turn_cost`). An empty route has no legs (the vehicle stays home).
    """
    r = np.asarray(route, dtype=np.intp)
    if len(r) == 0:
        return np.zeros(0)
    legs = [problem.start_dist[vehicle, r[:1]], problem.task_dist[r[:-1], r[1:]]]
    if problem.return_home:
        legs.append(problem.home_dist[r[-1:], vehicle])
    out = np.concatenate(legs)
    if problem.turns is not None:
        out = problem.turns.route_terms(vehicle, r[None], out[None], problem.return_home).legs[0]
    return out


def route_length(problem: Problem, vehicle: int, route: Sequence[int]) -> float:
    """Total length of the route, including the leg home when ``return_home``."""
    return float(np.sum(leg_lengths(problem, vehicle, route)))


def arrival_times_from_legs(
    problem: Problem, vehicle: int, route: Sequence[int], legs: Sequence[float]
) -> np.ndarray:
    """t_m of each task, from the legs start->j_1, ..., j_{k-1}->j_k (extra legs ignored)."""
    r = np.asarray(route, dtype=int)
    k = len(r)
    legs = np.asarray(legs, dtype=float)
    if len(legs) < k:
        raise ValueError(f"{k} tasks need {k} legs, got {len(legs)}")
    d = np.cumsum(legs[:k])
    service_before = np.concatenate(([0.0], np.cumsum(problem.service[r])[:-1])) if k else d
    return d / problem.speed[vehicle] + service_before


def arrival_times(problem: Problem, vehicle: int, route: Sequence[int]) -> np.ndarray:
    """t_m of each task of ``route`` for ``vehicle``, along the matrix legs."""
    return arrival_times_from_legs(problem, vehicle, route, leg_lengths(problem, vehicle, route))


def values_from_legs(
    problem: Problem, vehicle: int, route: Sequence[int], legs: Sequence[float]
) -> np.ndarray:
    """Value of each task of ``route`` in order when the legs have lengths ``legs``.

    ``legs`` are start->j_1, j_1->j_2, ... (a trailing leg home is allowed and
    ignored): pass the matrix legs for the predicted objective, arc lengths of
    the flown track for the flown one.
    """
    r = np.asarray(route, dtype=int)
    if len(r) == 0:
        return np.zeros(0)
    return value_at(problem, vehicle, r, arrival_times_from_legs(problem, vehicle, r, legs))


def objective_from_legs(
    problem: Problem, vehicle: int, route: Sequence[int], legs: Sequence[float]
) -> float:
    """Sum of :func:`values_from_legs`: one vehicle's share of the objective."""
    return float(np.sum(values_from_legs(problem, vehicle, route, legs)))


def route_values(problem: Problem, vehicle: int, route: Sequence[int]) -> np.ndarray:
    """Value of each task of ``route`` in visiting order (docs/objective.md), by the matrix legs."""
    return values_from_legs(problem, vehicle, route, leg_lengths(problem, vehicle, route))


def route_problem(problem: Problem, vehicle: int, route: Sequence[int]) -> str | None:
    """Why ``route`` is not feasible for ``vehicle`` (one line), or None when it is."""
    r = [int(j) for j in route]
    if any(j < 0 or j >= problem.n_tasks for j in r):
        return f"vehicle {vehicle}: task index out of range in {r}"
    if len(set(r)) != len(r):
        return f"vehicle {vehicle}: a task appears twice in {r}"
    legs = leg_lengths(problem, vehicle, r)
    if not np.all(np.isfinite(legs)):
        return f"vehicle {vehicle}: a leg of {r} is unreachable"
    length = float(np.sum(legs))
    limit = float(problem.range[vehicle])
    if length > limit * (1 + RANGE_RTOL):
        return f"vehicle {vehicle}: route {r} is {length:.1f} m long, range {limit:.1f} m"
    return None


def route_feasible(problem: Problem, vehicle: int, route: Sequence[int]) -> bool:
    """True when every leg is reachable, no task repeats and the range is respected."""
    return route_problem(problem, vehicle, route) is None


def check_plan(problem: Problem, routes: Sequence[Sequence[int]]) -> None:
    """Raise :class:`InvalidPlanError` unless ``routes`` is a valid plan (one route per vehicle)."""
    if len(routes) != problem.n_vehicles:
        raise InvalidPlanError(f"plan has {len(routes)} routes for {problem.n_vehicles} vehicles")
    seen: set[int] = set()
    for i, route in enumerate(routes):
        why = route_problem(problem, i, route)
        if why is not None:
            raise InvalidPlanError(f"invalid plan: {why}")
        twice = seen.intersection(int(j) for j in route)
        if twice:
            raise InvalidPlanError(f"invalid plan: task {min(twice)} is assigned twice")
        seen.update(int(j) for j in route)


def objective(problem: Problem, routes: Sequence[Sequence[int]]) -> float:
    """A plan's objective (docs/objective.md); raises :class:`InvalidPlanError` if invalid."""
    check_plan(problem, routes)
    return float(sum(np.sum(route_values(problem, i, r)) for i, r in enumerate(routes)))
