"""Best-insertion construction: the greedy baseline, and the "recreate" step of :mod:`.lns`.

Starting from empty (or partial) routes, repeatedly insert the (task,
vehicle, position) with the largest objective gain (:func:`recreate` with
``regret=False``), until no insertion gains. With ``regret=True`` the next
task is the one that loses most if it does not get its best vehicle (regret-2:
best gain minus the best gain on any other vehicle, or minus 0 when it has
none), which places constrained tasks first. Only the route that received a
task has its gains recomputed, so a full construction costs one vectorised
:func:`planner.assignment.insertion.insertion_gains` call per insertion.
"""

from __future__ import annotations

import numpy as np

from planner.assignment.insertion import EPS_GAIN, RouteEval, evaluate, insertion_gains
from planner.assignment.problem import Problem


def recreate(
    problem: Problem,
    routes: list[RouteEval],
    pool: np.ndarray,
    *,
    regret: bool = False,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    nearest: int | None = None,
) -> list[RouteEval]:
    """Insert tasks of ``pool`` into ``routes`` (changed in place and returned) while any gains.

    ``noise`` > 0 perturbs which task is chosen next (relative, uniform, from
    ``rng``); every accepted insertion still has a true positive gain and keeps
    its route profitable. ``nearest`` limits each task to the vehicles whose
    start or route passes closest to it (a speed-up for large fleets).
    """
    pool = np.asarray(pool, dtype=np.intp)
    k_count, n = len(pool), problem.n_vehicles
    if k_count == 0:
        return routes
    gains = np.full((n, k_count), -np.inf)
    where = np.zeros((n, k_count), dtype=np.intp)
    allowed = problem.capable[:, pool] & np.isfinite(problem.start_dist[:, pool])
    if nearest is not None and nearest < n:
        near = problem.start_dist[:, pool].copy()
        for i, r in enumerate(routes):
            if len(r.tasks):
                near[i] = np.minimum(near[i], problem.task_dist[r.tasks][:, pool].min(axis=0))
        near = np.where(allowed, near, np.inf)
        rank = np.argsort(np.argsort(near, axis=0, kind="stable"), axis=0, kind="stable")
        allowed &= rank < nearest
    active = np.ones(k_count, dtype=bool)

    def refresh(i: int) -> None:
        idx = np.flatnonzero(allowed[i] & active)
        gains[i, :] = -np.inf
        if len(idx):
            gains[i, idx], where[i, idx] = insertion_gains(problem, i, routes[i], pool[idx])

    for i in range(n):
        refresh(i)
    while True:
        g = np.where(active[None, :], gains, -np.inf)
        best = g.max(axis=0)
        if not np.any(best > EPS_GAIN):
            return routes
        if regret and n > 1:
            second = np.partition(g, n - 2, axis=0)[n - 2]
            score = best - np.maximum(second, 0.0)
        else:
            score = best.copy()
        if noise > 0 and rng is not None:
            finite = np.isfinite(score)
            score[finite] += noise * np.abs(score[finite]) * rng.uniform(-1.0, 1.0, finite.sum())
        score = np.where(best > EPS_GAIN, score, -np.inf)
        k = int(np.argmax(score))
        i = int(np.argmax(g[:, k]))
        tasks = np.insert(routes[i].tasks, where[i, k], pool[k])
        routes[i] = evaluate(problem, i, tasks)
        active[k] = False
        refresh(i)


def empty_routes(problem: Problem) -> list[RouteEval]:
    return [evaluate(problem, i, []) for i in range(problem.n_vehicles)]


def solve_greedy(problem: Problem, *, regret: bool = False) -> list[list[int]]:
    """The best-insertion plan (regret-2 insertion with ``regret=True``)."""
    routes = recreate(problem, empty_routes(problem), np.arange(problem.n_tasks), regret=regret)
    return [r.tasks.tolist() for r in routes]
