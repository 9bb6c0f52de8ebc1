"""Best-insertion construction: the greedy baseline, and the "recreate" step of :mod:`.lns`.

Starting from empty (or partial) routes, repeatedly insert the (task, vehicle, position) with
the largest objective gain (:func:`recreate` with ``regret=1``), until no insertion gains.
With ``regret=k`` >= 2 the next task is the one that loses most if it does not get its best
vehicle (regret-k, Ropke and Pisinger 2006: the sum over h = 2..k of the best gain minus the
h-th best, a missing vehicle's gain counting as 0), which places constrained tasks first.
Only the route that received a task has its gains recomputed, so a full construction costs
one vectorised :func:`planner.assignment.insertion.insertion_gains` call per insertion.
"""

from __future__ import annotations

import numpy as np

from planner.assignment.budget import meter
from planner.assignment.insertion import (
    EPS_GAIN,
    RouteEval,
    batch_applies,
    evaluate,
    insertion_gains,
    insertion_gains_many,
)
from planner.assignment.problem import Problem
from planner.assignment.registry import Solution, register


def recreate(
    problem: Problem,
    routes: list[RouteEval],
    pool: np.ndarray,
    *,
    regret: int | bool = 1,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    nearest: int | None = None,
) -> list[RouteEval]:
    """Insert tasks of ``pool`` into ``routes`` (changed in place and returned) while any gains.

    ``regret``: 1 (or False) best insertion, k >= 2 (True: 2) regret-k. ``noise`` > 0
    perturbs which task is chosen next (relative, uniform, from ``rng``); every accepted
    insertion still has a true positive gain and keeps its route profitable. ``nearest``
    limits each task to the vehicles whose start or route passes closest to it (a speed-up
    for large fleets).
    """
    pool = np.asarray(pool, dtype=np.intp)
    k_count, n = len(pool), problem.n_vehicles
    if k_count == 0:
        return routes
    k_regret = 2 if regret is True else max(1, int(regret))
    gains = np.full((n, k_count), -np.inf)
    where = np.zeros((n, k_count), dtype=np.intp)
    allowed = _allowed(problem, routes, pool, nearest)
    active = np.ones(k_count, dtype=bool)

    def refresh(i: int) -> None:
        idx = np.flatnonzero(allowed[i] & active)
        gains[i, :] = -np.inf
        if len(idx):
            gains[i, idx], where[i, idx] = insertion_gains(problem, i, routes[i], pool[idx])

    if batch_applies(problem):  # every route in one call
        rows = np.flatnonzero(allowed.any(axis=1))
        if len(rows):
            gains[rows], where[rows] = insertion_gains_many(
                problem, routes, rows, pool, allowed[rows]
            )
    else:
        for i in range(n):
            refresh(i)
    while True:
        k = _next_task(gains, active, k_regret, noise, rng)
        if k < 0:
            return routes
        i = int(np.argmax(gains[:, k]))
        routes[i] = evaluate(problem, i, np.insert(routes[i].tasks, where[i, k], pool[k]))
        active[k] = False
        gains[:, k] = -np.inf
        refresh(i)


def _allowed(
    problem: Problem, routes: list[RouteEval], pool: np.ndarray, nearest: int | None
) -> np.ndarray:
    """(N, K): the vehicles each pool task may go to (capable, reachable, among the nearest)."""
    n = problem.n_vehicles
    allowed = problem.capable[:, pool] & np.isfinite(problem.start_dist[:, pool])
    if nearest is None or nearest >= n:
        return allowed
    near = problem.start_dist[:, pool].copy()
    for i, r in enumerate(routes):
        if len(r.tasks):
            near[i] = np.minimum(near[i], problem.task_dist[r.tasks][:, pool].min(axis=0))
    near = np.where(allowed, near, np.inf)
    rank = np.argsort(np.argsort(near, axis=0, kind="stable"), axis=0, kind="stable")
    return allowed & (rank < nearest)


def _next_task(
    gains: np.ndarray,
    active: np.ndarray,
    k_regret: int,
    noise: float,
    rng: np.random.Generator | None,
) -> int:
    """The pool index to insert next (-1 when no insertion gains), by best gain or regret-k
    (charged :data:`.budget.CALL_UNITS` on the work meter: a large recreate makes many)."""
    meter.add(0)
    g = np.where(active[None, :], gains, -np.inf)
    n = len(g)
    best = g.max(axis=0)
    if not np.any(best > EPS_GAIN):
        return -1
    if k_regret > 1 and n > 1:
        k = min(k_regret, n)
        top = -np.sort(-g, axis=0)[:k]  # (k, K): best, second, ... gains
        score = np.sum(best[None, :] - np.maximum(top[1:], 0.0), axis=0)
    else:
        score = best.copy()
    if noise > 0 and rng is not None:
        finite = np.isfinite(score)
        score[finite] += noise * np.abs(score[finite]) * rng.uniform(-1.0, 1.0, finite.sum())
    score = np.where(best > EPS_GAIN, score, -np.inf)
    return int(np.argmax(score))


def empty_routes(problem: Problem) -> list[RouteEval]:
    return [evaluate(problem, i, []) for i in range(problem.n_vehicles)]


def solve_greedy(problem: Problem, *, regret: int | bool = 1) -> list[list[int]]:
    """The best-insertion plan (regret-k insertion with ``regret`` = k >= 2)."""
    routes = recreate(problem, empty_routes(problem), np.arange(problem.n_tasks), regret=regret)
    return [r.tasks.tolist() for r in routes]


@register("greedy", "best-insertion baseline", rank=40)
def greedy_solver(problem: Problem, *, seed: int = 0, **options: object) -> Solution:
    return Solution(solve_greedy(problem))


@register("regret", "regret-2 insertion", rank=41)
def regret_solver(problem: Problem, *, seed: int = 0, **options: object) -> Solution:
    return Solution(solve_greedy(problem, regret=2))
