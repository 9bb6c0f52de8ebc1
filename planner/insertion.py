"""Vectorised route arithmetic shared by the heuristic solvers.

Every heuristic keeps its plans *profitable*: each route is feasible (see
:mod:`planner.objective`) and every task on it has value > 0. Three array
kernels make that cheap:

- :func:`evaluate` - one route's arrival times, values, length;
- :func:`insertion_gains` - for many candidate tasks at once, the best
  position in one route and the objective gain of inserting there (the
  inserted task's value plus the change of every later task's value, which
  shifts by the detour time);
- :func:`evaluate_orders` - the value of many orderings of one route at once
  (used for 2-opt / or-opt / swap).

Range tests here are strict (``<= range``); :func:`planner.objective.objective`
adds a 1e-9 relative slack, so a plan accepted here always validates there.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from planner.problem import Problem

EPS_GAIN = 1e-9  # a move must gain more than this to count (avoids cycling on round-off)


@dataclass
class RouteEval:
    """One vehicle's route and its cached arithmetic."""

    tasks: np.ndarray  # (L,) int, visiting order
    t: np.ndarray  # (L,) arrival times
    vals: np.ndarray  # (L,) values
    d: np.ndarray  # (L,) distance flown on arrival
    length: float  # total, including the leg home when return_home
    value: float
    feasible: bool  # legs finite, range kept, every value > 0


def evaluate(problem: Problem, i: int, tasks: np.ndarray | list[int]) -> RouteEval:
    """The cached arithmetic of route ``tasks`` for vehicle ``i``."""
    r = np.asarray(tasks, dtype=np.intp)
    if len(r) == 0:
        e = np.zeros(0)
        return RouteEval(r, e, e, e, 0.0, 0.0, True)
    legs = np.concatenate((problem.start_dist[i, r[:1]], problem.task_dist[r[:-1], r[1:]]))
    d = np.cumsum(legs)
    svc = np.concatenate(([0.0], np.cumsum(problem.service[r])[:-1]))
    t = d / problem.speed[i] + svc
    vals = problem.value_at(i, r, t)
    length = float(d[-1] + (problem.home_dist[r[-1], i] if problem.return_home else 0.0))
    feasible = bool(np.isfinite(length) and length <= problem.range[i] and np.all(vals > 0))
    return RouteEval(r, t, vals, d, length, float(vals.sum()) if feasible else -np.inf, feasible)


def clean(problem: Problem, i: int, tasks: np.ndarray | list[int]) -> RouteEval:
    """Make a route profitable by dropping tasks: first those with value <= 0, then from the end.

    Used after removals, which can move a later task out of its window.
    """
    ev = evaluate(problem, i, tasks)
    while not ev.feasible:
        r = ev.tasks
        bad = ~(ev.vals > 0)
        # unprofitable tasks go first; for range or an unreachable leg, shorten from the end
        r = r[~bad] if bad.any() else r[:-1]
        ev = evaluate(problem, i, r)
    return ev


def insertion_gains(
    problem: Problem, i: int, route: RouteEval, cand: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Best insertion of each task in ``cand`` into ``route``: (gain (K,), position (K,)).

    Position p means "before route.tasks[p]" (p = L: at the end). The gain is
    the change of the route's value; -inf where no position keeps the route
    profitable (range, reachability, every value > 0).
    """
    cand = np.asarray(cand, dtype=np.intp)
    k_count = len(cand)
    r = route.tasks
    n = len(r)
    speed = problem.speed[i]
    if k_count == 0:
        return np.zeros(0), np.zeros(0, dtype=np.intp)
    # distances into the candidate from each position's predecessor, and out to its successor
    d_in = np.empty((k_count, n + 1))
    d_in[:, 0] = problem.start_dist[i, cand]
    d_out = np.empty((k_count, n + 1))
    d_old = np.zeros(n + 1)
    if n:
        d_in[:, 1:] = problem.task_dist[r[None, :], cand[:, None]]
        d_out[:, :n] = problem.task_dist[cand[:, None], r[None, :]]
        d_old[0] = problem.start_dist[i, r[0]]
        d_old[1:n] = problem.task_dist[r[:-1], r[1:]]
    home_tail = problem.home_dist[cand, i] if problem.return_home else np.zeros(k_count)
    d_out[:, n] = home_tail
    if problem.return_home and n:
        d_old[n] = problem.home_dist[r[-1], i]
    d_prev = np.concatenate(([0.0], route.d))
    svc_prev = np.concatenate(([0.0], np.cumsum(problem.service[r])))
    detour = d_in + d_out - d_old  # (K, P)
    t_k = (d_prev + d_in) / speed + svc_prev
    v_k = problem.value_at(i, cand[:, None], t_k)
    ok = (v_k > 0) & np.isfinite(detour) & (route.length + detour <= problem.range[i])
    gain = v_k.copy()
    if n:
        shift = detour[:, :n] / speed + problem.service[cand][:, None]  # (K, n)
        later = _upper(n)  # (p, m): m >= p
        new_t = route.t[None, None, :] + shift[:, :, None]  # (K, p, m)
        new_v = problem.value_at(i, r[None, None, :], new_t)
        diff = np.where(later, new_v - route.vals, 0.0).sum(axis=2)
        still = np.all(np.where(later, new_v > 0, True), axis=2)
        gain[:, :n] += diff
        ok[:, :n] &= still
    gain = np.where(ok, gain, -np.inf)
    pos = np.argmax(gain, axis=1)
    return gain[np.arange(k_count), pos], pos


@lru_cache(maxsize=256)
def _upper(n: int) -> np.ndarray:
    return np.triu(np.ones((n, n), dtype=bool))


def removal_losses(problem: Problem, i: int, route: RouteEval) -> np.ndarray:
    """Value lost by removing each task of ``route`` alone (inf where the rest is unprofitable)."""
    n = len(route.tasks)
    if n == 0:
        return np.zeros(0)
    keep = ~np.eye(n, dtype=bool)
    rest = np.broadcast_to(route.tasks, (n, n))[keep].reshape(n, n - 1)
    return route.value - evaluate_orders(problem, i, rest)


def evaluate_orders(problem: Problem, i: int, orders: np.ndarray) -> np.ndarray:
    """Route value of each row of ``orders`` (C, L) for vehicle ``i``; -inf when not profitable."""
    orders = np.asarray(orders, dtype=np.intp)
    c, n = orders.shape
    if n == 0:
        return np.zeros(c)
    legs = np.concatenate(
        (problem.start_dist[i, orders[:, :1]], problem.task_dist[orders[:, :-1], orders[:, 1:]]),
        axis=1,
    )
    d = np.cumsum(legs, axis=1)
    svc = np.cumsum(problem.service[orders], axis=1) - problem.service[orders]
    t = d / problem.speed[i] + svc
    vals = problem.value_at(i, orders, t)
    length = d[:, -1] + (problem.home_dist[orders[:, -1], i] if problem.return_home else 0.0)
    ok = np.isfinite(length) & (length <= problem.range[i]) & np.all(vals > 0, axis=1)
    return np.where(ok, vals.sum(axis=1), -np.inf)


@lru_cache(maxsize=64)
def neighbour_orders(n: int) -> np.ndarray:
    """Index permutations of a length-n route: every 2-opt reversal, swap and or-opt move (1-3)."""
    base = np.arange(n)
    perms: list[np.ndarray] = []
    for a in range(n):
        for b in range(a + 1, n):
            p = base.copy()
            p[a : b + 1] = p[a : b + 1][::-1]
            perms.append(p)
            if b > a + 1:
                q = base.copy()
                q[a], q[b] = q[b], q[a]
                perms.append(q)
    for seg in (1, 2, 3):
        for a in range(n - seg + 1):
            rest = np.concatenate((base[:a], base[a + seg :]))
            block = base[a : a + seg]
            for b in range(len(rest) + 1):
                if b == a:
                    continue
                perms.append(np.concatenate((rest[:b], block, rest[b:])))
    if not perms:
        return np.zeros((0, n), dtype=np.intp)
    return np.unique(np.array(perms, dtype=np.intp), axis=0)


def improve_order(problem: Problem, i: int, route: RouteEval, max_rounds: int = 50) -> RouteEval:
    """Best-improvement 2-opt / swap / or-opt on one route until no move gains."""
    for _ in range(max_rounds):
        n = len(route.tasks)
        if n < 2:
            return route
        perms = neighbour_orders(n)
        values = evaluate_orders(problem, i, route.tasks[perms])
        best = int(np.argmax(values))
        if not values[best] > route.value + EPS_GAIN:
            return route
        route = evaluate(problem, i, route.tasks[perms[best]])
    return route
