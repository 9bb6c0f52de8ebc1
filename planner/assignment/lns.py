"""``auto`` beyond ``exact``: construction, local search, then ruin and recreate (LNS).

Design (every step keeps the plan profitable: feasible routes, each task's value > 0):

1. **Construction.** Best insertion and regret-2 insertion
   (:mod:`planner.assignment.greedy`), each improved by local search (above 300 tasks:
   only the better one); the better is the start.
   Only improvements are ever kept as "best", so ``auto`` is never worse than
   the greedy baseline.
2. **Local search** (:func:`local_search`): per route, best-improvement
   2-opt / swap / or-opt (segments of 1-3) evaluated for all moves of a route in
   one array expression; across routes, *relocate* every task to its best
   position in any route, or drop it when its marginal value is negative
   ("remove unprofitable"), or insert an unassigned task that now gains;
   on small problems (<= 40 tasks) also *exact re-solves*
   (:func:`exact_moves`): one to three vehicles at a time, over their tasks and
   the most promising unassigned ones (<= 12), solved by :mod:`planner.assignment.exact`.
   That finds chains insertion cannot: a vehicle does not wait, so a task whose
   window opens late is only reachable after other tasks, and no single
   insertion of it gains.
3. **Large-neighbourhood search** (Shaw/Ropke-Pisinger style): each
   iteration removes q tasks (random, *related* = the nearest tasks to a random
   one across routes, *worst* = the lowest-value tasks, or a *string* of
   consecutive tasks of one route), re-inserts them and the unassigned tasks
   by best or regret-2 insertion with a little noise (each task trying only
   the 6 vehicles passing nearest to it), re-optimises the orders of
   the changed routes, and accepts by threshold acceptance (the threshold
   shrinks linearly from 10 % of the mean task value to 0, so the last iterations
   only accept improvements). The best plan seen is returned, polished by a
   last local search.

Deterministic for a seed: the budget is an iteration count (default scaled
with the problem size); ``time_limit`` (s) optionally stops it earlier, at the
cost of determinism.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from planner.assignment.greedy import empty_routes, recreate
from planner.assignment.insertion import (
    EPS_GAIN,
    RouteEval,
    clean,
    evaluate,
    improve_order,
    insertion_gains,
    removal_losses,
)
from planner.assignment.problem import Problem

EXACT_MOVES_TASKS = 40  # exact re-solves in local search pay off on small problems only
LARGE = 300  # tasks: above this, less local search and fewer LNS iterations
RELOCATE_NEAREST = 150  # relocate tries, per route, the tasks passing nearest to it
NEAREST_VEHICLES = 6  # in LNS re-insertion, a task only tries the vehicles passing nearest
TURN_ITERATIONS = 40  # LNS iterations on the turn-aware model after the pairwise search


def _total(routes: list[RouteEval]) -> float:
    return float(sum(r.value for r in routes))


def _owner(problem: Problem, routes: list[RouteEval]) -> np.ndarray:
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
    owner = _owner(problem, routes)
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
    from planner.assignment.exact import ExactTooLargeError, single_task_bounds, solve_exact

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
        owner = _owner(problem, routes)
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
            and _total(new) > sum(routes[v].value for v in vs) + EPS_GAIN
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
        before = _total(routes)
        routes = [improve_order(problem, i, r) for i, r in enumerate(routes)]
        if relocate:
            relocate_moves(problem, routes)
        if exact:
            exact_moves(problem, routes, rng, max_groups=3 * problem.n_vehicles)
        owner = _owner(problem, routes)
        recreate(problem, routes, np.flatnonzero(owner < 0))
        if not _total(routes) > before + EPS_GAIN:
            break
    return routes


def _removal(
    problem: Problem, routes: list[RouteEval], q: int, rng: np.random.Generator
) -> np.ndarray:
    """Pick q assigned tasks to remove, by one of four operators chosen at random."""
    assigned = np.concatenate([r.tasks for r in routes])
    if len(assigned) == 0:
        return assigned
    q = min(q, len(assigned))
    kind = rng.integers(4)
    if kind == 0:  # random
        return rng.choice(assigned, q, replace=False)
    if kind == 1:  # related: nearest to a random seed task
        seed = rng.choice(assigned)
        near = assigned[np.argsort(problem.task_dist[seed, assigned], kind="stable")]
        return near[:q]
    if kind == 2:  # worst: lowest values, randomised
        vals = np.concatenate([r.vals for r in routes])
        rank = np.argsort(vals * rng.uniform(0.7, 1.3, len(vals)), kind="stable")
        return assigned[rank[:q]]
    # string: consecutive tasks of a random non-empty route
    busy = [r for r in routes if len(r.tasks)]
    r = busy[rng.integers(len(busy))].tasks
    length = min(q, len(r))
    a = rng.integers(len(r) - length + 1)
    return r[a : a + length]


def default_iterations(problem: Problem) -> int:
    """Iteration budget: generous for small problems, bounded work for large ones."""
    m = problem.n_tasks
    if m <= 30:
        return 120
    if m <= LARGE:
        return 150
    return 100


def polish(problem: Problem, routes: list[list[int]], *, seed: int = 0) -> list[list[int]]:
    """``routes`` (a profitable plan) improved by :func:`local_search`; never worse.

    Without exact re-solves: they optimise the pairwise model, which the plan to polish
    (exact's) is already optimal on; at 4x12 they cost 0.05 s and gained nothing."""
    rng = np.random.default_rng(seed)
    start = [evaluate(problem, i, r) for i, r in enumerate(routes)]
    better = local_search(problem, list(start), rng)
    best = better if _total(better) > _total(start) + EPS_GAIN else start
    return [r.tasks.tolist() for r in best]


def solve_lns(
    problem: Problem,
    *,
    seed: int = 0,
    iterations: int | None = None,
    time_limit: float | None = None,
    max_remove: int | None = None,
) -> list[list[int]]:
    """The LNS plan for ``problem`` (see the module docstring).

    With a turn model (above :data:`EXACT_MOVES_TASKS` tasks), the turn-aware moves cost
    several times the pairwise ones, so the search runs in two phases: the whole LNS on the
    pairwise model, then local search and :data:`TURN_ITERATIONS` LNS iterations on the
    turn-aware model from its plan.
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    m = problem.n_tasks
    small = m <= EXACT_MOVES_TASKS
    if problem.turns is not None and not small:
        first = solve_lns(
            problem.pairwise(),
            seed=seed,
            iterations=iterations,
            time_limit=time_limit,
            max_remove=max_remove,
        )
        current = [clean(problem, i, r) for i, r in enumerate(first)]
        current = local_search(problem, current, rng)
        iterations = TURN_ITERATIONS
    else:
        starts = [
            recreate(problem, empty_routes(problem), np.arange(m), regret=regret)
            for regret in (False, True)
        ]
        if m <= LARGE:
            starts = [local_search(problem, s, rng, exact=small) for s in starts]
        current = max(starts, key=_total)
        if m > LARGE:  # one local search, on the better construction, bounds the time
            current = local_search(problem, current, rng)
    best, best_value = list(current), _total(current)
    current_value = best_value
    iterations = default_iterations(problem) if iterations is None else iterations
    q_max = max_remove or max(2, min(15, m // 4 + 1))
    for it in range(iterations):
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            break
        q = int(rng.integers(1, q_max + 1))
        removed = _removal(problem, current, q, rng)
        trial = list(current)
        gone = set(removed.tolist())
        for i, r in enumerate(trial):
            if any(int(j) in gone for j in r.tasks):
                trial[i] = clean(problem, i, r.tasks[~np.isin(r.tasks, removed)])
        owner = _owner(problem, trial)
        pool = np.flatnonzero(owner < 0)
        if len(pool) > 4 * q_max:  # many unassigned: offer the removed ones and a sample
            others = np.setdiff1d(pool, removed)
            pool = np.concatenate((removed, rng.choice(others, 3 * q_max, replace=False)))
        recreate(
            problem,
            trial,
            pool,
            regret=bool(rng.random() < 0.5),
            noise=0.1,
            rng=rng,
            nearest=NEAREST_VEHICLES,
        )
        for i, r in enumerate(trial):
            if r is not current[i]:
                trial[i] = improve_order(problem, i, r)
        value = _total(trial)
        per_task = abs(best_value) / max(1, sum(len(r.tasks) for r in best))
        threshold = 0.1 * per_task * (1.0 - it / max(iterations, 1))
        if value >= current_value - threshold:
            current, current_value = trial, value
            if value > best_value + EPS_GAIN:
                best, best_value = list(trial), value
    best = local_search(problem, best, rng, exact=small)
    return [r.tasks.tolist() for r in best]
