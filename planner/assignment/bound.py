"""Upper bounds on the objective: what no plan can beat.

:func:`upper_bound` is the sum over tasks of the best value any vehicle could get for the
task if it flew straight there first (:func:`single_task_bounds`). It is a valid bound of
the *whole* problem (any plan, any solver, turns included): a task's value falls with its
arrival time (discount and cost weight >= 0) and no route reaches a task earlier than the
direct flight from its start (legs are shortest paths, so they obey the triangle
inequality, and turns only lengthen them), nor is a value earned before the window opens.
It is loose (every task is credited as if it were each vehicle's first), so the gap it
proves is an over-estimate of the true one; plan.json reports it as ``bound_kind:
"upper"`` where no solver proved optimality.
"""

from __future__ import annotations

import numpy as np

from planner.assignment.objective import value_at
from planner.assignment.problem import Problem


def single_task_bounds(problem: Problem) -> np.ndarray:
    """Per task, an upper bound of its value in any plan: the best direct flight from any start.

    Valid because the value decreases with time (discount, cost weight >= 0) and
    no route reaches a task earlier than the direct flight (nor before its
    window opens); inf where that does not hold.
    """
    t = problem.start_dist / problem.speed[:, None]
    t = np.maximum(t, problem.window[:, 0][None, :])
    v = value_at(problem, np.arange(problem.n_vehicles)[:, None], np.arange(problem.n_tasks), t)
    ub = np.clip(np.max(v, axis=0, initial=0.0), 0.0, None)
    if np.any(problem.discount < 0) or np.any(problem.cost_weight < 0):
        ub = np.full(problem.n_tasks, np.inf)
    return ub


def upper_bound(problem: Problem) -> float | None:
    """Sum of :func:`single_task_bounds`; None where the bound does not hold (a negative
    discount or cost weight)."""
    ub = single_task_bounds(problem)
    return float(ub.sum()) if np.all(np.isfinite(ub)) else None
