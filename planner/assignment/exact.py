"""Exact assignment for small problems: label setting per vehicle, then a DP over task subsets.

Optimal over *profitable* plans (every assigned task has value > 0, routes
feasible; see :mod:`planner.assignment.solve`).

1. Per vehicle, label setting over (task set S, last task j). A label is a
   partial route with distance flown d and value v; since
   ``t = d / speed + service(S)``, d is the only state the future depends on.
   Labels are extended one task at a time (a layer per |S|), vectorised over
   all labels and candidate tasks. A label (v1, d1) dominates (v2, d2) at the
   same (S, j) when v1 >= v2, d1 <= d2 and label 1 is *window-safe*: every
   task still to visit would be reached no earlier than its window opens even
   along the shortest path (then every completion of label 2 is feasible and
   no worse from label 1, because the value decreases with time and the range
   is looser). Labels that are not window-safe are only merged when their d
   is equal, which keeps the search exact with time windows (arriving later
   can be the only way into a window; a vehicle does not wait). Range prunes
   with a lower bound of the remaining distance home.
2. ``best_i[S]`` = the best route of vehicle i visiting exactly S; its
   subset-max closure ``g_i[T] = max_{S subset T} best_i[S]``.
3. Split: ``F_i[S] = max_{T subset S} F_{i-1}[S \\ T] + g_i[T]``, with T
   over the sets vehicle i has a route for (dense array) or, when there are
   many, over all 3^M (S, T) pairs (``np.maximum.reduceat``).

Refuses (:class:`ExactTooLargeError`) above :data:`MAX_TASKS` candidate tasks
or :data:`MAX_LABELS` labels.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from planner.assignment.bound import single_task_bounds
from planner.assignment.objective import task_value, value_at
from planner.assignment.problem import Problem
from planner.assignment.registry import Solution, register
from planner.errors import MavplanError

MAX_TASKS = 14  # candidate tasks (3^14 = 4.8M subset pairs in the split DP)
MAX_LABELS = 4_000_000  # labels of one vehicle, summed over layers
# ``auto`` uses exact up to (candidate tasks, vehicles): measured ~0.1 s at 12 x 4 and
# < 1 s at 14 x 4 on 2 cores, faster and better than the heuristic at those sizes
FAST_SIZES = ((12, 20), (14, 6))


class ExactTooLargeError(MavplanError):
    """The problem is too large for the exact solver."""


def _closure(dist: np.ndarray) -> np.ndarray:
    """All-pairs shortest paths over a distance matrix (Floyd-Warshall, vectorised per pivot)."""
    sp = dist.copy()
    np.fill_diagonal(sp, 0.0)
    for k in range(len(sp)):
        np.minimum(sp, sp[:, k : k + 1] + sp[k : k + 1, :], out=sp)
    return sp


def candidates(problem: Problem) -> list[np.ndarray]:
    """Per vehicle, the tasks it could possibly do with value > 0 (by lower bounds)."""
    sp = _closure(problem.task_dist)
    out = []
    for i in range(problem.n_vehicles):
        reach = np.min(problem.start_dist[i][:, None] + sp, axis=0)  # shortest start -> j
        home = (
            np.min(sp + problem.home_dist[:, i][None, :], axis=1)
            if problem.return_home
            else np.zeros(problem.n_tasks)
        )
        t_lb = reach / problem.speed[i]
        t_first = np.maximum(t_lb, problem.window[:, 0])
        ub = task_value(problem.score, problem.discount, problem.cost_weight[i], t_first)
        if np.any(problem.discount < 0) or problem.cost_weight[i] < 0:
            ub = np.full(problem.n_tasks, np.inf)  # value not monotone in t: no bound
        ok = (
            problem.capable[i]
            & np.isfinite(reach)
            & (reach + home <= problem.range[i])
            & (t_lb <= problem.window[:, 1])
            & (ub > 0)
        )
        out.append(np.flatnonzero(ok))
    return out


def fast_enough(problem: Problem) -> bool:
    """True when :func:`solve_exact` is expected to beat the heuristic (about <= 1 s)."""
    sizes = [m for m, n in FAST_SIZES if problem.n_vehicles <= n]
    if not sizes:
        return False
    if problem.n_tasks <= max(sizes):
        return True
    cand = candidates(problem)
    return len(np.unique(np.concatenate(cand))) <= max(sizes)


@lru_cache(maxsize=4)
def _subset_pairs(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All (S, T) with T subset of S over m bits, sorted by S; and the start of each S's run."""
    s = np.zeros(1, dtype=np.int32)
    t = np.zeros(1, dtype=np.int32)
    for b in range(m):
        bit = np.int32(1 << b)
        s = np.concatenate((s, s | bit, s | bit))
        t = np.concatenate((t, t, t | bit))
    order = np.argsort(s, kind="stable")
    s, t = s[order], t[order]
    starts = np.flatnonzero(np.r_[True, s[1:] != s[:-1]])
    return s, t, starts


def _vehicle_routes(
    problem: Problem,
    i: int,
    tasks: np.ndarray,
    sp: np.ndarray,
    task_ub: np.ndarray | None = None,
    incumbent: float = -np.inf,
) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, np.ndarray]], np.ndarray]:
    """Label setting for vehicle i over global tasks ``tasks`` (bit b = tasks[b]).

    Returns best[mask] (value of the best profitable route visiting exactly
    mask, -inf if none), the layers (mask, last bit, parent index) for
    reconstruction, and where[mask] = (layer, index) of that best label.
    """
    m = len(tasks)
    size = 1 << m
    best = np.full(size, -np.inf)
    best[0] = 0.0
    where = np.full((size, 2), -1, dtype=np.int64)
    if m == 0:
        return best, [], where
    ctx = _LabelContext(problem, i, tasks, sp, task_ub, incumbent)
    # layer 1
    d = problem.start_dist[i, tasks]
    v = ctx.values(np.arange(m), d / ctx.speed)
    keep = (v > 0) & (d + ctx.home_lb <= ctx.limit)
    labels = (ctx.bits[keep], np.flatnonzero(keep), d[keep], v[keep])
    parent = np.full(len(labels[0]), -1, dtype=np.int64)
    layers: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    total = 0
    while len(labels[0]):
        mask, last, _, _ = labels
        layers.append((mask, last, parent))
        total += len(mask)
        if total > MAX_LABELS:
            raise ExactTooLargeError(
                f"exact solver: more than {MAX_LABELS} labels for vehicle {i}; "
                "use --solver auto for a problem this size"
            )
        ctx.record_complete(labels, len(layers) - 1, best, where)
        labels, parent = ctx.extend(labels)
    return best, layers, where


class _LabelContext:
    """The per-vehicle arrays of :func:`_vehicle_routes` and its two steps per layer."""

    def __init__(self, problem, i, tasks, sp, task_ub, incumbent) -> None:
        m = len(tasks)
        size = 1 << m
        self.problem, self.i, self.tasks, self.m = problem, i, tasks, m
        self.incumbent, self.use_ub = incumbent, task_ub is not None
        self.speed, self.limit = problem.speed[i], problem.range[i]
        self.dist = problem.task_dist[np.ix_(tasks, tasks)]
        self.sp_t = sp[np.ix_(tasks, tasks)]
        self.bits = np.int64(1) << np.arange(m, dtype=np.int64)
        # bound: a plan through a label is worth at most v + the best single-task value of
        # every task not yet in it; labels below the incumbent cannot be in a better plan
        ub = np.zeros(m) if task_ub is None else task_ub[tasks]
        self.svc_of, self.ub_of = np.zeros(size), np.zeros(size)
        for b in range(m):
            lo, hi = self.bits[b], 2 * self.bits[b]
            self.svc_of[lo:hi] = self.svc_of[:lo] + problem.service[tasks][b]
            self.ub_of[lo:hi] = self.ub_of[:lo] + ub[b]
        self.ub_all = float(task_ub.sum()) if task_ub is not None else 0.0
        if problem.return_home:
            self.home_exact = problem.home_dist[tasks, i]
            self.home_lb = np.min(self.sp_t + self.home_exact[None, :], axis=1)
        else:
            self.home_exact = self.home_lb = np.zeros(m)
        self.opens = problem.window[tasks, 0]
        self.monotone = np.all(problem.discount[tasks] >= 0) and problem.cost_weight[i] >= 0

    def values(self, last: np.ndarray, t: np.ndarray) -> np.ndarray:
        return value_at(self.problem, self.i, self.tasks[last], t)

    def record_complete(self, labels, layer: int, best: np.ndarray, where: np.ndarray) -> None:
        """Complete routes (home within range): keep the best label per mask."""
        mask, last, dd, vv = labels
        done = dd + self.home_exact[last] <= self.limit
        if not done.any():
            return
        mk, val, idx = mask[done], vv[done], np.flatnonzero(done)
        order = np.lexsort((-val, mk))
        mk, val, idx = mk[order], val[order], idx[order]
        first = np.r_[True, mk[1:] != mk[:-1]]
        mk, val, idx = mk[first], val[first], idx[first]
        better = val > best[mk]
        best[mk[better]] = val[better]
        where[mk[better], 0] = layer
        where[mk[better], 1] = idx[better]

    def extend(self, labels):
        """Every label extended by every task not yet in it, dominated labels dropped:
        the next layer's (mask, last, d, v) and parents."""
        mask, last, dd, vv = labels
        m = self.m
        lab = np.repeat(np.arange(len(mask)), m)
        nxt = np.tile(np.arange(m), len(mask))
        free = (mask[lab] & self.bits[nxt]) == 0
        lab, nxt = lab[free], nxt[free]
        nd = dd[lab] + self.dist[last[lab], nxt]
        nv = self.values(nxt, nd / self.speed + self.svc_of[mask[lab]])
        ok = (nv > 0) & (nd + self.home_lb[nxt] <= self.limit)
        lab, nxt, nd, nv = lab[ok], nxt[ok], nd[ok], nv[ok] + vv[lab[ok]]
        nmask = mask[lab] | self.bits[nxt]
        if self.use_ub:
            hope = nv + self.ub_all - self.ub_of[nmask] >= self.incumbent
            lab, nxt, nd, nv, nmask = lab[hope], nxt[hope], nd[hope], nv[hope], nmask[hope]
        # dominance within each (mask, last) group
        group = nmask * m + nxt
        order = np.lexsort((-nv, nd, group))
        lab, nxt, nd, nv, nmask, group = (a[order] for a in (lab, nxt, nd, nv, nmask, group))
        keep = self._undominated(nxt, nd, nv, nmask, group)
        return (nmask[keep], nxt[keep], nd[keep], nv[keep]), lab[keep]

    def _undominated(self, nxt, nd, nv, nmask, group) -> np.ndarray:
        """Labels sorted by (group, d, -v) that no earlier window-safe label of their group
        dominates (value >= and d <=), and not a repeat of the same d."""
        if self.monotone and not np.any(self.opens > 0):
            safe = np.ones(len(nd), dtype=bool)
        elif self.monotone:
            # window-safe: d >= (open_k - service(S)) * speed - sp(j, k) for every k not in S
            need = (self.opens[None, :] - self.svc_of[nmask][:, None]) * self.speed
            need = need - self.sp_t[nxt]
            outside = (nmask[:, None] & self.bits[None, :]) == 0
            threshold = np.max(np.where(outside, need, -np.inf), axis=1, initial=-np.inf)
            safe = nd >= threshold
        else:
            safe = np.zeros(len(nd), dtype=bool)
        new_group = np.r_[True, group[1:] != group[:-1]]
        gid = np.cumsum(new_group) - 1
        # best safe value so far within each group, as an exact integer running max:
        # key = group * (U + 1) + (dense rank of v + 1 if safe else 0)
        rank = np.unique(nv, return_inverse=True)[1].reshape(-1).astype(np.int64) + 1
        base = gid.astype(np.int64) * (int(rank.max(initial=0)) + 1)
        run = np.maximum.accumulate(base + np.where(safe, rank, 0)) - base
        prev = np.r_[0, run[:-1]]
        prev[new_group] = 0
        same_d = np.r_[False, nd[1:] == nd[:-1]] & ~new_group
        return ~((prev >= rank) | same_d)


def _split_step(
    f: np.ndarray, g: np.ndarray, masks: np.ndarray, m: int, dense_limit: int = 4_000_000
) -> tuple[np.ndarray, np.ndarray]:
    """``F'[S] = max_{T subset S} f[S \\ T] + g[T]`` and the maximising T for every S.

    ``f`` and ``g`` are subset-max closed, so T may range over ``masks`` (the
    sets vehicle i has a profitable route for) only: a dense (S, T) array when
    that is small, otherwise all 3^m pairs.
    """
    size = 1 << m
    if len(masks) * size <= dense_limit:
        s = np.arange(size, dtype=np.int64)[:, None]
        t = masks[None, :]
        total = np.where((s & t) == t, f[s ^ t] + g[t], -np.inf)
        j = np.argmax(total, axis=1)
        return total[np.arange(size), j], masks[j]
    s_pairs, t_pairs, starts = _subset_pairs(m)
    total = f[s_pairs ^ t_pairs] + g[t_pairs]
    f_new = np.maximum.reduceat(total, starts)
    hit = np.flatnonzero(total == f_new[s_pairs])[::-1]  # so the first T reaching it wins
    first_hit = np.full(size, -1, dtype=np.int64)
    first_hit[s_pairs[hit]] = t_pairs[hit]
    return f_new, first_hit


def _route(layers: list, tasks: np.ndarray, layer: int, idx: int) -> list[int]:
    route = []
    while layer >= 0 and idx >= 0:
        _mask, last, parent = layers[layer]
        route.append(int(tasks[last[idx]]))
        idx = int(parent[idx])
        layer -= 1
    return route[::-1]


def _incumbent(problem: Problem) -> list[list[int]]:
    """The better of best and regret-2 insertion: a valid plan to prune against (the callers
    that have a better one, :mod:`.auto`, pass it as ``initial``)."""
    from planner.assignment.greedy import empty_routes, recreate

    plans = [
        recreate(problem, empty_routes(problem), np.arange(problem.n_tasks), regret=regret)
        for regret in (False, True)
    ]
    best = max(plans, key=lambda rs: sum(r.value for r in rs))
    return [r.tasks.tolist() for r in best]


def solve_exact(problem: Problem, initial: list[list[int]] | None = None) -> list[list[int]]:
    """The optimal profitable plan of the pairwise model (``problem.pairwise()``: a turn model
    is ignored); raises :class:`ExactTooLargeError` when too large.

    A valid plan (``initial``, or by default the better insertion plan) gives
    the incumbent that the label bound prunes against; the optimum is never
    pruned, and the better of the two plans is returned.
    """
    from planner.assignment.objective import objective

    # Exact on the pairwise model (route length = sum of the legs): turn terms depend on the
    # next task too, which the (task set, last task) labels cannot see.
    problem = problem.pairwise()
    if problem.n_tasks == 0:
        return [[] for _ in range(problem.n_vehicles)]
    cand = candidates(problem)
    tasks = np.unique(np.concatenate(cand)) if cand else np.zeros(0, dtype=np.intp)
    m = len(tasks)
    if m > MAX_TASKS:
        raise ExactTooLargeError(
            f"exact solver handles at most {MAX_TASKS} candidate tasks, this problem has {m}; "
            "use --solver auto"
        )
    n = problem.n_vehicles
    if m == 0 or n == 0:
        return [[] for _ in range(n)]
    sp = _closure(problem.task_dist)
    heuristic = _incumbent(problem) if initial is None else [list(r) for r in initial]
    incumbent = objective(problem, heuristic)
    incumbent -= 1e-9 * abs(incumbent) + 1e-9
    task_ub = single_task_bounds(problem)
    per_vehicle = [
        _vehicle_closure(problem, i, tasks, np.isin(tasks, cand[i]), sp, task_ub, incumbent)
        for i in range(n)
    ]
    routes = _split_routes(per_vehicle, m)
    return routes if objective(problem, routes) >= objective(problem, heuristic) else heuristic


def _vehicle_closure(problem, i, tasks, own, sp, task_ub, incumbent):
    """Vehicle i's best route per task subset over global masks (bits over ``tasks``), its
    subset-max closure g and the subset achieving each closure value; and what
    :func:`_route` needs to rebuild a route."""
    m = len(tasks)
    size = 1 << m
    best, layers, where = _vehicle_routes(problem, i, tasks[own], sp, task_ub, incumbent)
    # re-index vehicle-local masks (bits over tasks[own]) to global masks over ``tasks``
    local = np.arange(len(best))
    glob = np.zeros(len(best), dtype=np.int64)
    for b, gb in enumerate(np.flatnonzero(own)):
        glob |= ((local >> b) & 1) << gb
    g = np.full(size, -np.inf)
    g[glob] = best
    arg = np.full(size, -1, dtype=np.int64)
    arg[glob] = glob
    arg[0] = 0
    # subset-max closure, carrying which subset achieves it
    for b in range(m):
        g2 = g.reshape(-1, 2, 1 << b)
        a2 = arg.reshape(-1, 2, 1 << b)
        better = g2[:, 0, :] > g2[:, 1, :]
        g2[:, 1, :] = np.where(better, g2[:, 0, :], g2[:, 1, :])
        a2[:, 1, :] = np.where(better, a2[:, 0, :], a2[:, 1, :])
    local_of = np.full(size, -1, dtype=np.int64)
    local_of[glob] = local
    return {
        "g": g,
        "arg": arg,
        "masks": glob[np.isfinite(best)],
        "rebuild": (layers, where, local_of, tasks[own]),
    }


def _split_routes(per_vehicle: list[dict], m: int) -> list[list[int]]:
    """The split DP over the vehicles' closures (module docstring, step 3) and the routes of
    the optimal split."""
    n, size = len(per_vehicle), 1 << m
    f = per_vehicle[0]["g"]
    choice = []
    for i in range(1, n - 1):
        f, first_hit = _split_step(f, per_vehicle[i]["g"], per_vehicle[i]["masks"], m)
        choice.append(first_hit)
    if n > 1:  # the last vehicle: only S = every task is needed
        t = per_vehicle[n - 1]["masks"]
        last = np.full(size, -1, dtype=np.int64)
        last[size - 1] = t[int(np.argmax(f[(size - 1) ^ t] + per_vehicle[n - 1]["g"][t]))]
        choice.append(last)
    s = size - 1
    share = [0] * n
    for i in range(n - 1, 0, -1):
        share[i] = int(choice[i - 1][s])
        s ^= share[i]
    share[0] = s
    routes: list[list[int]] = [[] for _ in range(n)]
    for i in range(n):
        exact_mask = int(per_vehicle[i]["arg"][share[i]])
        if exact_mask <= 0:
            continue
        layers, where, local_of, own_tasks = per_vehicle[i]["rebuild"]
        layer, idx = where[int(local_of[exact_mask])]
        routes[i] = _route(layers, own_tasks, int(layer), int(idx))
    return routes


@register("exact", "the proven optimum for small problems (pairwise model)", rank=10)
def exact_solver(problem: Problem, *, seed: int = 0, **options) -> Solution:
    return Solution(solve_exact(problem, **options), optimal=problem.turns is None)
