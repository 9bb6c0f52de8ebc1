"""Vectorised route arithmetic shared by the heuristic solvers.

Every heuristic keeps its plans *profitable*: each route is feasible (see
:mod:`planner.assignment.objective`) and every task on it has value > 0. Three array
kernels make that cheap:

- :func:`evaluate` - one route's arrival times, values, length;
- :func:`insertion_gains` - for many candidate tasks at once, the best
  position in one route and the objective gain of inserting there (the
  inserted task's value plus the change of every later task's value, which
  shifts by the detour time);
- :func:`evaluate_orders` - the value of many orderings of one route at once
  (used for 2-opt / or-opt / swap).

Range tests here are strict (``<= range``); :func:`planner.assignment.objective.objective`
adds a 1e-9 relative slack, so a plan accepted here always validates there.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from planner.assignment.budget import meter
from planner.assignment.objective import decayed_score, task_value, value_at
from planner.assignment.problem import Problem
from planner.assignment.turn_cost import RouteTurns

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
    turns: RouteTurns | None = (
        None  # the turn terms (planner.assignment.turn_cost), with a turn model
    )
    base: np.ndarray | None = None  # (L or L + 1,) shortest-path length of each leg


def _legs(problem: Problem, i: int, orders: np.ndarray):
    """Leg lengths (C, L or L + 1 with the leg home) of each row of ``orders`` (C, L >= 1),
    turns included, the turn terms (None without a turn model) and the shortest-path legs."""
    base = np.concatenate(
        (problem.start_dist[i, orders[:, :1]], problem.task_dist[orders[:, :-1], orders[:, 1:]]),
        axis=1,
    )
    if problem.return_home:
        base = np.concatenate((base, problem.home_dist[orders[:, -1:], i]), axis=1)
    if problem.turns is None:
        return base, None, base
    terms = problem.turns.route_terms(i, orders, base, problem.return_home)
    return terms.legs, terms, base


def evaluate(problem: Problem, i: int, tasks: np.ndarray | list[int]) -> RouteEval:
    """The cached arithmetic of route ``tasks`` for vehicle ``i``."""
    r = np.asarray(tasks, dtype=np.intp)
    if len(r) == 0:
        e = np.zeros(0)
        return RouteEval(r, e, e, e, 0.0, 0.0, True)
    meter.add(len(r), problem.turns is not None)
    legs, terms, base = _legs(problem, i, r[None])
    legs = legs[0]
    d = np.cumsum(legs[: len(r)])
    svc = np.concatenate(([0.0], np.cumsum(problem.service[r])[:-1]))
    t = d / problem.speed[i] + svc
    vals = value_at(problem, i, r, t)
    length = float(np.sum(legs))
    feasible = bool(np.isfinite(length) and length <= problem.range[i] and np.all(vals > 0))
    value = float(vals.sum()) if feasible else -np.inf
    return RouteEval(r, t, vals, d, length, value, feasible, terms, base[0])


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

    With a turn model an insertion between prev and next also changes the turns at both:
    prev's arrival moves by its new turn-in (shift s1), next's by the detour (s2), every
    later task by the detour plus next's new turn-out (s3); each is O(1) per (task,
    position) from the cached turn terms of the route. The tasks after the successor all
    move by the same time, so their value change is O(1) per (task, position) too
    (:func:`_later_change`).
    """
    cand = np.asarray(cand, dtype=np.intp)
    k_count, n = len(cand), len(route.tasks)
    if k_count == 0:
        return np.zeros(0), np.zeros(0, dtype=np.intp)
    meter.add(k_count * (n + 1), problem.turns is not None)
    at_k, out_k, s1, s3_extra = _insertion_legs(problem, i, route, cand)
    speed, r = problem.speed[i], route.tasks
    # arrival at the successor moves by s2, everything after its departure by s3
    s2 = np.zeros((k_count, n + 1))
    if n:
        s2[:, :n] = at_k[:, :n] + out_k[:, :n] - route.d[None, :]
    s3 = s2 + s3_extra
    new_length = np.empty((k_count, n + 1))
    new_length[:, :n] = route.length + s3[:, :n]
    new_length[:, n] = at_k[:, n] + out_k[:, n]
    svc_prev = np.concatenate(([0.0], np.cumsum(problem.service[r])))
    v_k = value_at(problem, i, cand[:, None], at_k / speed + svc_prev)
    ok = (v_k > 0) & np.isfinite(new_length) & (new_length <= problem.range[i])
    gain = v_k.copy()
    if n:
        svc_k = problem.service[cand][:, None]
        # the successor (position p's task p)
        v_q = value_at(problem, i, r[None, :], route.t[None, :] + s2[:, :n] / speed + svc_k)
        gain[:, :n] += v_q - route.vals[None, :]
        ok[:, :n] &= v_q > 0
        if problem.turns is not None:  # the predecessor (position p's task p - 1)
            v_p = value_at(problem, i, r[None, :], route.t[None, :] + s1[:, 1:] / speed)
            gain[:, 1:] += v_p - route.vals[None, :]
            ok[:, 1:] &= v_p > 0
        if n > 1:  # every task after the successor moves by the same time
            diff, still = _later_change(problem, i, route, s3[:, : n - 1] / speed + svc_k)
            gain[:, : n - 1] += diff
            ok[:, : n - 1] &= still
    gain = np.where(ok, gain, -np.inf)
    pos = np.argmax(gain, axis=1)
    return gain[np.arange(k_count), pos], pos


def _insertion_legs(problem: Problem, i: int, route: RouteEval, cand: np.ndarray):
    """Per (candidate, position): arrival distance at the candidate, the length from there to
    the successor's arrival, and the shifts s1 (predecessor) and s3 - s2 (after the successor)
    that turns add (zero without a turn model)."""
    r, n, k_count = route.tasks, len(route.tasks), len(cand)
    # distances into the candidate from each position's predecessor, and out to its successor
    d_in = np.empty((k_count, n + 1))
    d_in[:, 0] = problem.start_dist[i, cand]
    d_out = np.empty((k_count, n + 1))
    if n:
        d_in[:, 1:] = problem.task_dist[r[None, :], cand[:, None]]
        d_out[:, :n] = problem.task_dist[cand[:, None], r[None, :]]
    d_out[:, n] = problem.home_dist[cand, i] if problem.return_home else 0.0
    s1 = np.zeros((k_count, n + 1))  # shift of the predecessor's arrival (m)
    s3_extra = np.zeros((k_count, n + 1))  # change of the leg after the successor (m)
    if problem.turns is None:
        return np.concatenate(([0.0], route.d))[None, :] + d_in, d_out, s1, s3_extra
    at_k, out_k = _turned_insertion(problem, i, route, cand, d_in, d_out, s1, s3_extra)
    return at_k, out_k, s1, s3_extra


def _later_change(
    problem: Problem, i: int, route: RouteEval, shift: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For shifts (K, P) of the arrival times of route tasks p + 1.. (P = L - 1 positions p):
    the change of their summed value and whether all stay profitable.

    When the route's tasks share one discount eps >= 0 and mu >= 0 (the paper's case), this is
    O(1) per cell from suffix sums: every task's ``G exp(-eps t)`` is scaled by
    ``exp(-eps shift)`` and its ``mu t`` grows by ``mu shift``; each stays profitable while the
    shift keeps it within its window and before its value's zero (suffix minima of slack).
    Otherwise every later task is evaluated (O(L) per cell)."""
    r, t = route.tasks, route.t
    eps = problem.discount[r]
    mu = float(problem.cost_weight[i])
    if not (np.all(eps == eps[0]) and eps[0] >= 0 and mu >= 0):
        return _later_change_direct(problem, i, route, shift)
    later = r[1:]
    decay = decayed_score(problem.score[later], eps[0], t[1:])
    tail = np.cumsum(decay[::-1])[::-1]  # (L - 1,) sum over tasks p + 1.. for position p
    count = np.arange(len(later), 0, -1)
    with np.errstate(invalid="ignore"):  # an unreachable leg's inf shift: masked by ``ok``
        diff = tail[None, :] * np.expm1(-eps[0] * shift) - mu * count[None, :] * shift
    win = problem.window[later]
    close = _suffix_min(win[:, 1] - t[1:])
    opens = -_suffix_min(t[1:] - win[:, 0])
    zero = _suffix_min(zero_times(problem)[i, later] - t[1:])
    still = (shift <= close[None, :]) & (shift < zero[None, :]) & (shift >= opens[None, :])
    return diff, still


def _suffix_min(a: np.ndarray) -> np.ndarray:
    return np.minimum.accumulate(a[::-1])[::-1]


def _later_change_direct(problem, i, route, shift):
    """:func:`_later_change` by evaluating every later task (any discounts)."""
    r, n = route.tasks, len(route.tasks)
    later = _upper(n - 1)  # (p, m): task m + 1 > p, for p < n - 1
    new_t = route.t[None, None, 1:] + shift[:, :, None]  # (K, p, m)
    new_v = value_at(problem, i, r[None, None, 1:], new_t)
    diff = np.where(later, new_v - route.vals[1:], 0.0).sum(axis=2)
    still = np.all(np.where(later, new_v > 0, True), axis=2)
    return diff, still


@lru_cache(maxsize=8)
def zero_times(problem: Problem) -> np.ndarray:
    """(N, M): the time after which vehicle i's value of task j is <= 0 (before Theta), a
    slight underestimate (Newton from t = 0 on the convex, decreasing ``task_value``; -inf
    where the value is never > 0). Assumes discount >= 0 and cost weight >= 0."""
    g = problem.score[None, :]
    eps = problem.discount[None, :]
    mu = problem.cost_weight[:, None]
    t = np.zeros((problem.n_vehicles, problem.n_tasks))
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for _ in range(60):
            f = task_value(g, eps, mu, t)
            df = -eps * decayed_score(g, eps, t) - mu  # the derivative of task_value
            t = np.where(df < 0, t - f / df, np.inf)
        zero = np.where(g > 0, np.where(mu > 0, t, np.inf), -np.inf)
    # back off by a relative 1e-9 so that "before the zero" implies value > 0
    return np.nan_to_num(zero, nan=-np.inf) * (1 - 1e-9) - 1e-9


def _turned_insertion(problem, i, route, cand, d_in, d_out, s1, s3_extra):
    """The turn-aware part of :func:`insertion_gains`: inserting k at position p changes the
    leg into the predecessor (its heading turns towards k: shift ``s1``, written in place),
    adds the legs predecessor -> k -> successor, and changes the leg after the successor (its
    heading: ``s3_extra``, in place). Returns (arrival at k, length from k's arrival to the
    successor's arrival) per (candidate, position)."""
    turns = problem.turns
    r, n, k_count = route.tasks, len(route.tasks), len(cand)
    shape = (k_count, n + 1)
    angles = _insertion_angles(turns, i, r, cand, problem.return_home)
    dep_pk, arr_pk, dir_pk, dep_kq, arr_kq, dir_kq = angles
    h0 = turns.heading[i]
    # headings after the insertion: through the predecessor, k and the successor
    h_prev = np.full(shape, h0)
    h_q = np.full(shape, np.nan)
    groups = []  # (d, direct, dep, arr, h_a, h_b) of every leg whose length is needed
    if n:
        rt = route.turns
        n_legs = len(rt.legs[0])
        legs, base, dep, arr, direct = (rt.legs[0], route.base, rt.dep[0], rt.arr[0], rt.direct[0])
        h = rt.heading[0]
        h_before = np.concatenate(([h0], h))  # heading at the start of each leg
        h_after = np.concatenate((h, [np.nan]))  # heading at the end of each leg (home: free)
        h_prev[:, 1:] = turns.task_heading(i, arr[None, :n], dep_pk[:, 1:])
        dep_next = np.concatenate((dep[1:n_legs], np.full(n + 1 - n_legs, np.nan)))[:n]
        h_q[:, :n] = turns.task_heading(i, arr_kq[:, :n], dep_next[None, :])
        # the leg into the predecessor, with its new heading
        groups.append((base[:n], direct[:n], dep[:n], arr[:n], h_before[:n], h_prev[:, 1:]))
        # the leg after the successor (if any), with the successor's new heading
        m = np.arange(1, n + 1)  # index of that leg for positions 0..n-1
        has = m < n_legs
        mm = np.minimum(m, n_legs - 1)
        after = h_after[np.minimum(mm, n)]
        groups.append((base[mm], direct[mm], dep[mm], arr[mm], h_q[:, :n], after))
    h_k = turns.task_heading(i, arr_pk, dep_kq)
    groups.append((d_in, dir_pk, dep_pk, arr_pk, h_prev, h_k))
    groups.append((d_out, dir_kq, dep_kq, arr_kq, h_k, h_q))
    # one call for all of them: the per-call overhead dominates at these sizes
    parts = [np.broadcast_arrays(*g) for g in groups]
    flat = [np.concatenate([q[f].ravel() for q in parts]) for f in range(6)]
    lengths = turns.legs(i, *flat)
    sizes = np.cumsum([q[0].size for q in parts])[:-1]
    out = [x.reshape(q[0].shape) for x, q in zip(np.split(lengths, sizes), parts, strict=True)]
    leg_pk, leg_kq = out[-2], out[-1]
    if n:
        s1[:, 1:] = out[0] - legs[:n]
        s3_extra[:, :n] = np.where(has[None, :], out[1] - legs[mm], 0.0)
    at_k = np.concatenate(([0.0], route.d))[None, :] + s1 + leg_pk
    return at_k, leg_kq


def _insertion_angles(turns, i: int, r: np.ndarray, cand: np.ndarray, home: bool):
    """(dep, arr, direct) of the legs predecessor -> k and k -> successor, per (candidate,
    position); NaN / False where there is no such leg."""
    n, shape = len(r), (len(cand), len(r) + 1)
    nan = np.full(shape, np.nan)
    dep_pk, arr_pk, dir_pk = nan.copy(), nan.copy(), np.zeros(shape, dtype=bool)
    dep_pk[:, 0], arr_pk[:, 0] = turns.start_dep[i, cand], turns.start_arr[i, cand]
    dir_pk[:, 0] = turns.start_direct[i, cand]
    dep_kq, arr_kq, dir_kq = nan.copy(), nan.copy(), np.zeros(shape, dtype=bool)
    if n:
        rr, cc = r[None, :], cand[:, None]
        dep_pk[:, 1:], arr_pk[:, 1:] = turns.task_dep[rr, cc], turns.task_arr[rr, cc]
        dir_pk[:, 1:] = turns.task_direct[rr, cc]
        dep_kq[:, :n], arr_kq[:, :n] = turns.task_dep[cc, rr], turns.task_arr[cc, rr]
        dir_kq[:, :n] = turns.task_direct[cc, rr]
    if home:
        dep_kq[:, n], dir_kq[:, n] = turns.home_dep[cand, i], turns.home_direct[cand, i]
    return dep_pk, arr_pk, dir_pk, dep_kq, arr_kq, dir_kq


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
    meter.add(c * n, problem.turns is not None)
    legs, _, _ = _legs(problem, i, orders)
    d = np.cumsum(legs, axis=1)
    svc = np.cumsum(problem.service[orders], axis=1) - problem.service[orders]
    t = d[:, :n] / problem.speed[i] + svc
    vals = value_at(problem, i, orders, t)
    length = d[:, -1]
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


def profitable(problem: Problem, routes) -> list[list[int]]:
    """``routes`` made feasible and profitable on ``problem``'s own model (a no-op for the
    solvers that search it; a pairwise plan may lose tasks the turns make unprofitable)."""
    return [clean(problem, i, list(r)).tasks.tolist() for i, r in enumerate(routes)]


@lru_cache(maxsize=8)
def batch_applies(problem: Problem) -> bool:
    """True when :func:`insertion_gains_many` applies: no turn model, one discount >= 0 for
    every task and cost weights >= 0 (the paper's model)."""
    eps = problem.discount
    return (
        problem.turns is None
        and (len(eps) == 0 or bool(np.all(eps == eps[0]) and eps[0] >= 0))
        and bool(np.all(problem.cost_weight >= 0))
    )


def insertion_gains_many(
    problem: Problem,
    routes: list[RouteEval],
    vehicles: np.ndarray,
    cand: np.ndarray,
    allowed: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`insertion_gains` of candidates ``cand`` (K,) into the routes of ``vehicles``
    (V,) at once, where ``allowed`` (V, K); (gain (V, K), position (V, K)), -inf where not
    allowed. The same arithmetic on routes padded to one length, in one call instead of V
    (the interpreter's per-call cost dominates at these sizes). Needs :func:`batch_applies`.
    """
    vehicles, cand = np.asarray(vehicles, dtype=np.intp), np.asarray(cand, dtype=np.intp)
    nv, k_count = len(vehicles), len(cand)
    tasks, t, vals, d, lens, length = _padded(routes, vehicles)
    width = tasks.shape[1]
    meter.add(nv * k_count * (width + 1))
    pad = np.arange(width)[None, :] < lens[:, None]  # (V, L) real route entries
    speed = problem.speed[vehicles]
    pos = np.arange(width + 1)[None, :]
    is_end = pos == lens[:, None]  # (V, L + 1)
    succ = np.concatenate((tasks, np.zeros((nv, 1), dtype=np.intp)), axis=1)  # (p < n)
    d_in, d_out = _many_legs(problem, vehicles, cand, tasks, succ, is_end)
    d_prev = np.concatenate((np.zeros((nv, 1)), d), axis=1)
    svc = problem.service[tasks] * pad
    svc_prev = np.concatenate((np.zeros((nv, 1)), np.cumsum(svc, axis=1)), axis=1)
    at_k = d_prev[:, None, :] + d_in
    d_succ = np.concatenate((d, np.zeros((nv, 1))), axis=1)
    s2 = at_k + d_out - d_succ[:, None, :]  # shift of the successor's arrival (m), p < n
    new_length = np.where(is_end[:, None, :], at_k + d_out, length[:, None, None] + s2)
    sp = speed[:, None, None]
    v_k = value_at(
        problem, vehicles[:, None, None], cand[None, :, None], at_k / sp + svc_prev[:, None, :]
    )
    valid = pos <= lens[:, None]
    ok = valid[:, None, :] & allowed[:, :, None] & (v_k > 0) & np.isfinite(new_length)
    ok &= new_length <= problem.range[vehicles][:, None, None]
    gain = v_k.copy()
    inner = (pos < lens[:, None])[:, None, :]  # positions with a successor
    if width:
        svc_k = problem.service[cand][None, :, None]
        t_succ = np.concatenate((t, np.zeros((nv, 1))), axis=1)[:, None, :]
        shift = s2 / sp + svc_k
        succ_t = succ[:, None, :]
        v_q = value_at(problem, vehicles[:, None, None], succ_t, t_succ + shift)
        vals_succ = np.concatenate((vals, np.zeros((nv, 1))), axis=1)[:, None, :]
        gain = np.where(inner, gain + v_q - vals_succ, gain)
        ok &= ~inner | (v_q > 0)
        diff, still = _later_many(problem, vehicles, tasks, t, pad, shift)
        gain += diff
        ok &= still
    gain = np.where(ok, gain, -np.inf)
    best = np.argmax(gain, axis=2)
    return np.take_along_axis(gain, best[:, :, None], axis=2)[:, :, 0], best


def _padded(routes: list[RouteEval], vehicles: np.ndarray):
    """The routes of ``vehicles`` as (V, L) arrays padded with zeros: tasks, arrival times,
    values, distances; and the lengths (V,) and route lengths (V,)."""
    lens = np.array([len(routes[v].tasks) for v in vehicles], dtype=np.intp)
    nv, width = len(vehicles), int(lens.max(initial=0))
    tasks = np.zeros((nv, width), dtype=np.intp)
    t, vals, d = (np.zeros((nv, width)) for _ in range(3))
    for row, v in enumerate(vehicles):
        r, n = routes[v], lens[row]
        tasks[row, :n], t[row, :n], vals[row, :n], d[row, :n] = r.tasks, r.t, r.vals, r.d
    return tasks, t, vals, d, lens, np.array([routes[v].length for v in vehicles])


def _many_legs(problem, vehicles, cand, tasks, succ, is_end):
    """(V, K, L + 1): the distance into each candidate from each position's predecessor
    (the start at position 0) and out of it to the successor (home, or 0, at the end)."""
    nv, k_count = len(vehicles), len(cand)
    prev = np.concatenate((np.zeros((nv, 1), dtype=np.intp), tasks), axis=1)
    first = (np.arange(tasks.shape[1] + 1) == 0)[None, None, :]
    d_in = np.where(
        first,
        problem.start_dist[vehicles][:, cand][:, :, None],
        problem.task_dist[prev[:, None, :], cand[None, :, None]],
    )
    home = (
        problem.home_dist[cand][:, vehicles].T if problem.return_home else np.zeros((nv, k_count))
    )
    d_out = np.where(
        is_end[:, None, :],
        home[:, :, None],
        problem.task_dist[cand[None, :, None], succ[:, None, :]],
    )
    return d_in, d_out


def _later_many(problem, vehicles, tasks, t, pad, shift):
    """:func:`_later_change` for padded routes: (V, K, L + 1) value change of the tasks after
    each position's successor and whether they stay profitable (positions without later
    tasks: 0 and True)."""
    nv = len(tasks)
    eps = float(problem.discount[0])
    mu = problem.cost_weight[vehicles]
    # later tasks of position p are p + 1 .. n - 1: suffix sums from index p + 1
    decay = np.where(pad, decayed_score(problem.score[tasks], eps, t), 0.0)
    tail = np.cumsum(decay[:, ::-1], axis=1)[:, ::-1]  # sum over m >= p
    tail = np.concatenate((tail[:, 1:], np.zeros((nv, 2))), axis=1)  # over m >= p + 1
    count = np.concatenate(
        (np.cumsum(pad[:, ::-1], axis=1)[:, ::-1][:, 1:], np.zeros((nv, 2))), axis=1
    )
    win = problem.window[tasks]
    inf = np.inf

    def suffix_min(a):
        a = np.where(pad, a, inf)
        out = np.minimum.accumulate(a[:, ::-1], axis=1)[:, ::-1]
        return np.concatenate((out[:, 1:], np.full((nv, 2), inf)), axis=1)

    close = suffix_min(win[..., 1] - t)
    opens = -suffix_min(t - win[..., 0])
    zero = suffix_min(zero_times(problem)[vehicles[:, None], tasks] - t)
    with np.errstate(invalid="ignore"):  # an unreachable leg's inf shift: masked by ``ok``
        diff = tail[:, None, :] * np.expm1(-eps * shift) - (mu[:, None] * count)[:, None, :] * shift
    still = (shift <= close[:, None, :]) & (shift < zero[:, None, :])
    still &= shift >= opens[:, None, :]
    has = (count > 0)[:, None, :]
    return np.where(has, diff, 0.0), ~has | still
