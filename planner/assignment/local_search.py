"""Local search on a profitable plan: order moves per route, relocate / drop / insert across
routes, and (on small problems) exact re-solves of one to three vehicles.

- Per route, best-improvement 2-opt / swap / or-opt (segments of 1-3), all moves of a
  route in one array expression (:func:`planner.assignment.insertion.improve_order`).
- Across routes, *relocate* every task to its best position in any route, or drop it when
  its marginal value is negative ("remove unprofitable"), or insert an unassigned task that
  now gains (:func:`relocate_moves`).
- On small problems (<= :data:`EXACT_MOVES_TASKS` tasks) *exact re-solves*
  (:func:`exact_moves`): one to three vehicles at a time, over their tasks and the most
  promising unassigned ones (<= 12), solved by :mod:`planner.assignment.exact`. That finds
  chains insertion cannot: a vehicle does not wait, so a task whose window opens late is
  only reachable after other tasks, and no single insertion of it gains.
"""

from __future__ import annotations

import itertools

import numpy as np

from planner.assignment.greedy import recreate
from planner.assignment.insertion import (
    EPS_GAIN,
    RouteEval,
    evaluate,
    improve_order,
    insertion_gains,
    removal_losses,
)
from planner.assignment.problem import Problem

EXACT_MOVES_TASKS = 40  # exact re-solves in local search pay off on small problems only
RELOCATE_NEAREST = 150  # relocate tries, per route, the tasks passing nearest to it


def total(routes: list[RouteEval]) -> float:
    return float(sum(r.value for r in routes))


def owner_of(problem: Problem, routes: list[RouteEval]) -> np.ndarray:
    owner = np.full(problem.n_tasks, -1)
    for i, r in enumerate(routes):
        owner[r.tasks] = i
    return owner


def relocate_moves(problem: Problem, routes: list[RouteEval], max_moves: int = 10_000) -> bool:
    """Best-improvement relocate between routes, drop and insert, until no move gains.

    A move takes task k out of its route (losing ``removal_losses``) and inserts
    it at its best position in another route (gaining ``insertion_gains``), or
    just drops it, or inserts an unassigned task. Gains are cached per route and
    recomputed only for the two routes a move changes; a route only considers the
    150 tasks nearest to it. True if anything moved.
    """
    n, m = problem.n_vehicles, problem.n_tasks
    gain = np.full((n, m), -np.inf)
    where = np.zeros((n, m), dtype=np.intp)
    loss = np.zeros(m)  # removal loss of each assigned task; 0 for unassigned
    owner = owner_of(problem, routes)
    able = problem.capable & np.isfinite(problem.start_dist)

    def refresh(i: int) -> None:
        gain[i] = -np.inf
        cand = np.flatnonzero(able[i] & (owner != i))
        if len(cand) > RELOCATE_NEAREST:  # far tasks cannot gain: try the nearest ones only
            r = routes[i].tasks
            near = problem.start_dist[i, cand]
            if len(r):
                near = np.minimum(near, problem.task_dist[r][:, cand].min(axis=0))
            cand = cand[np.argsort(near, kind="stable")[:RELOCATE_NEAREST]]
        if len(cand):
            gain[i, cand], where[i, cand] = insertion_gains(problem, i, routes[i], cand)
        loss[routes[i].tasks] = removal_losses(problem, i, routes[i])

    for i in range(n):
        refresh(i)
    moved = False
    for _ in range(max_moves):
        assigned = owner >= 0
        delta = gain - loss[None, :]  # move k to vehicle i
        drop = np.where(assigned, -loss, -np.inf)  # take k out, leave it unassigned
        i, k = np.unravel_index(int(np.argmax(delta)), delta.shape)
        k_drop = int(np.argmax(drop))
        if max(delta[i, k], drop[k_drop]) <= EPS_GAIN:
            return moved
        if drop[k_drop] > delta[i, k]:
            i, k = -1, k_drop
        i0 = int(owner[k])
        if i0 >= 0:
            routes[i0] = evaluate(problem, i0, routes[i0].tasks[routes[i0].tasks != k])
            owner[k] = -1
            loss[k] = 0.0
        if i >= 0:
            routes[i] = evaluate(problem, int(i), np.insert(routes[i].tasks, where[i, k], k))
            owner[k] = i
        for r in {i0, int(i)} - {-1}:
            refresh(r)
        moved = True
    return moved


def exact_moves(
    problem: Problem,
    routes: list[RouteEval],
    rng: np.random.Generator,
    *,
    max_tasks: int = 12,
    max_groups: int | None = None,
) -> bool:
    """Re-solve one to three vehicles at a time *exactly* over their own tasks plus the most
    promising unassigned ones (at most ``max_tasks`` in all); keep a result that gains.

    This is what insertion cannot do: with time windows (no waiting), a task may
    only be reachable after a chain of others, so no single insertion gains.
    """
    from planner.assignment.bound import single_task_bounds
    from planner.assignment.exact import ExactTooLargeError, solve_exact

    n = problem.n_vehicles
    able = problem.capable & np.isfinite(problem.start_dist)
    ub = single_task_bounds(problem)
    groups = [g for size in (1, 2, 3) for g in itertools.combinations(range(n), size)]
    if n > 12:  # keep the list short: singles and pairs only
        groups = [g for g in groups if len(g) < 3]
    order = rng.permutation(len(groups))
    if max_groups is not None:
        order = order[:max_groups]
    improved = False
    for g in order:
        vs = np.array(groups[g])
        own = np.concatenate([routes[v].tasks for v in vs])
        if len(own) > max_tasks:
            continue
        owner = owner_of(problem, routes)
        free = np.flatnonzero((owner < 0) & able[vs].any(axis=0))
        room = max_tasks - len(own)
        if len(free) > room:
            free = free[np.argsort(-ub[free], kind="stable")[:room]]
        tasks = np.concatenate((own, free)).astype(np.intp)
        if len(tasks) == 0:
            continue
        local = {int(t): k for k, t in enumerate(tasks)}
        initial = [[local[int(t)] for t in routes[v].tasks] for v in vs]
        try:
            plan = solve_exact(problem.restrict(vs, tasks), initial=initial)
        except ExactTooLargeError:
            continue
        new = [
            evaluate(problem, int(v), tasks[np.asarray(r, dtype=np.intp)])
            for v, r in zip(vs, plan, strict=True)
        ]
        if (
            all(r.feasible for r in new)
            and total(new) > sum(routes[v].value for v in vs) + EPS_GAIN
        ):
            for v, r in zip(vs, new, strict=True):
                routes[int(v)] = r
            improved = True
    return improved


def local_search(
    problem: Problem,
    routes: list[RouteEval],
    rng: np.random.Generator,
    *,
    relocate: bool = True,
    exact: bool = False,
) -> list[RouteEval]:
    """Order moves on every route, relocate / drop / insert tasks and, with ``exact``, exact
    re-solves of one or two vehicles, repeated until nothing gains."""
    for _ in range(20):
        before = total(routes)
        routes = [improve_order(problem, i, r) for i, r in enumerate(routes)]
        if relocate:
            relocate_moves(problem, routes)
        if exact:
            exact_moves(problem, routes, rng, max_groups=3 * problem.n_vehicles)
        owner = owner_of(problem, routes)
        recreate(problem, routes, np.flatnonzero(owner < 0))
        if not total(routes) > before + EPS_GAIN:
            break
    return routes


def polish(problem: Problem, routes: list[list[int]], *, seed: int = 0) -> list[list[int]]:
    """``routes`` (a profitable plan) improved by :func:`local_search`; never worse.

    Without exact re-solves: they optimise the pairwise model, which the plan to polish
    (exact's) is already optimal on; at 4x12 they cost 0.05 s and gained nothing."""
    rng = np.random.default_rng(seed)
    start = [evaluate(problem, i, r) for i, r in enumerate(routes)]
    better = local_search(problem, list(start), rng)
    best = better if total(better) > total(start) + EPS_GAIN else start
    return [r.tasks.tolist() for r in best]
