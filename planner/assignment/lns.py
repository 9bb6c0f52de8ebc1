"""``auto`` beyond ``exact``: construction, local search, then adaptive large-neighbourhood
search (ALNS) with simulated annealing, and set partitioning over the routes it saw.

Every step keeps the plan profitable (feasible routes, each task's value > 0).

1. **Construction.** Best insertion and regret-2 insertion (:mod:`.greedy`), each improved
   by local search (:mod:`.local_search`; above :data:`LARGE` tasks only the better one);
   the better is the start. Only improvements are kept as "best", so the result is never
   worse than the greedy baseline.
2. **ALNS** (Ropke and Pisinger 2006). Each iteration removes q tasks (uniform in 4 to
   :data:`REMOVE_MAX` or every task on the pairwise model above 40 tasks: large ruins, near
   rebuilds, pay there; else up to a sixth, at most 25: :func:`remove_max`) by one of the
   operators of :mod:`.removal` (random, related, worst, route, string), re-inserts them
   and a sample of the unassigned tasks by best, regret-2 or regret-3 insertion with a
   little noise (each task trying only the :data:`NEAREST_VEHICLES` vehicles passing nearest
   to it), re-optimises the orders of the changed routes and accepts the result by
   simulated annealing: a plan worse by delta is accepted with probability
   ``exp(-delta / T)``, T falling geometrically from :data:`T_START` to :data:`T_END`
   (times the mean task value) as the work budget is spent. Operators and insertions are
   drawn with adaptive weights: every :data:`SEGMENT` iterations a weight moves towards the
   mean score of its iterations (33 for a new best, 9 for an improvement, 13 for an
   accepted worse plan; reaction 0.1).
3. **Set partitioning.** Every route the search evaluated goes into a pool; at the end
   :mod:`.partition` picks the best set of pool routes that covers each task at most once
   and gives each vehicle at most one (HiGHS), starting from the best plan. A last local
   search polishes the result (not on a turn model above :data:`LARGE` tasks: there it
   cost 3.8 s for +4.0 at 50 x 1000).

The budget is work units, not seconds (:mod:`.budget`): the same problem, seed and time
limit give the same plan. With a turn model (above :data:`EXACT_MOVES_TASKS` tasks) the
turn-aware moves cost several times the pairwise ones, so the search runs in two phases:
the first :data:`PAIRWISE_SHARE` of the budget on the pairwise model, the rest on the
turn-aware model from its plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.assignment import budget
from planner.assignment.greedy import empty_routes, recreate
from planner.assignment.insertion import EPS_GAIN, RouteEval, clean, improve_order
from planner.assignment.local_search import EXACT_MOVES_TASKS, local_search, owner_of, total
from planner.assignment.partition import RoutePool, best_partition
from planner.assignment.problem import Problem
from planner.assignment.registry import Solution, register
from planner.assignment.removal import OPERATORS

LARGE = 300  # tasks: above this, one local search on the construction
# each iteration removes q ~ U[4, min(REMOVE_MAX, tasks)] (pairwise model, > 40 tasks): up to
# every task of a 20 x 200 plan
# (at 10 s, seed 0, the mean gap of the four 20 x 200 instances of benchmarks/assign.py was
# 0.44% with removals of up to 25 tasks, about 0.1% with up to 200)
REMOVE_MAX = 200
NEAREST_VEHICLES = 20  # in re-insertion, a task only tries the vehicles passing nearest
PAIRWISE_SHARE = 0.75  # with a turn model: the share of the budget on the pairwise model
T_START, T_END = 0.2, 0.005  # annealing temperatures, times the mean task value
SEGMENT = 50  # iterations between updates of the adaptive weights
REACTION = 0.1
SCORES = (33.0, 9.0, 13.0)  # new best, better than current, accepted worse
REGRETS = (1, 2, 3)  # the insertions: best, regret-2, regret-3
# stop early after this many iterations without a new best (small problems converge long
# before their budget is spent): max(STALL_MIN, STALL_PER_TASK * tasks)
STALL_MIN, STALL_PER_TASK = 300, 50


@dataclass
class Adaptive:
    """Roulette-wheel weights over a list of choices, updated every :data:`SEGMENT` draws."""

    size: int
    weights: np.ndarray = field(init=False)
    score: np.ndarray = field(init=False)
    uses: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.weights = np.ones(self.size)
        self.score = np.zeros(self.size)
        self.uses = np.zeros(self.size)

    def pick(self, rng: np.random.Generator) -> int:
        return int(rng.choice(self.size, p=self.weights / self.weights.sum()))

    def reward(self, k: int, score: float) -> None:
        self.score[k] += score
        self.uses[k] += 1
        if self.uses.sum() >= SEGMENT:
            used = self.uses > 0
            mean = np.where(used, self.score / np.maximum(self.uses, 1), 0.0)
            self.weights[used] = (1 - REACTION) * self.weights[used] + REACTION * mean[used]
            self.weights = np.maximum(self.weights, 0.05 * self.weights.max())
            self.score[:] = 0
            self.uses[:] = 0


def construct(problem: Problem, rng: np.random.Generator) -> list[RouteEval]:
    """The better of best and regret-2 insertion, each polished by local search."""
    m = problem.n_tasks
    small = m <= EXACT_MOVES_TASKS
    starts = [
        recreate(problem, empty_routes(problem), np.arange(m), regret=regret) for regret in (1, 2)
    ]
    if m <= LARGE:
        starts = [local_search(problem, s, rng, exact=small) for s in starts]
        return max(starts, key=total)
    return local_search(problem, max(starts, key=total), rng)


def ruin_recreate(
    problem: Problem,
    current: list[RouteEval],
    removed: np.ndarray,
    regret: int,
    rng: np.random.Generator,
    q_max: int,
) -> list[RouteEval]:
    """``current`` without ``removed``, re-filled by insertion, changed routes re-ordered."""
    trial = list(current)
    gone = np.isin(np.arange(problem.n_tasks), removed)
    for i, r in enumerate(trial):
        if gone[r.tasks].any():
            trial[i] = clean(problem, i, r.tasks[~gone[r.tasks]])
    pool = np.flatnonzero(owner_of(problem, trial) < 0)
    if len(pool) > len(removed) + 3 * q_max:  # many unassigned: the removed ones and a sample
        others = np.setdiff1d(pool, removed)
        pool = np.concatenate((removed, rng.choice(others, 3 * q_max, replace=False)))
    recreate(problem, trial, pool, regret=regret, noise=0.1, rng=rng, nearest=NEAREST_VEHICLES)
    for i, r in enumerate(trial):
        if r is not current[i]:
            trial[i] = improve_order(problem, i, r)
    return trial


def remove_max(problem: Problem, large: bool) -> int:
    """The largest ruin: up to :data:`REMOVE_MAX` tasks with ``large`` above
    :data:`EXACT_MOVES_TASKS` tasks, else (small problems, turn models) a sixth, at most 25."""
    m = problem.n_tasks
    return max(2, min(REMOVE_MAX, m) if large and m > EXACT_MOVES_TASKS else min(25, m // 6))


def search(
    problem: Problem,
    start: list[RouteEval],
    rng: np.random.Generator,
    units: int,
    *,
    iterations: int | None = None,
    max_remove: int | None = None,
    partition: bool = True,
) -> list[RouteEval]:
    """ALNS from ``start`` within ``units`` of work (or ``iterations``), then set
    partitioning over the route pool and local search; the best plan found."""
    m = problem.n_tasks
    current, best = list(start), list(start)
    current_value = best_value = total(start)
    per_task = max(abs(best_value) / max(1, sum(len(r.tasks) for r in best)), 1e-9)
    q_max = max_remove or remove_max(problem, large=problem.turns is None)
    ops, regrets = Adaptive(len(OPERATORS)), Adaptive(len(REGRETS))
    routes_pool = RoutePool(problem.n_vehicles)
    routes_pool.add_plan(start)
    used0 = budget.meter.used
    it = last_best = 0
    stall = max(STALL_MIN, STALL_PER_TASK * m)
    while it - last_best < stall:
        frac = (
            (budget.meter.used - used0) / max(units, 1) if iterations is None else it / iterations
        )
        if frac >= 1.0:
            break
        it += 1
        k_op, k_re = ops.pick(rng), regrets.pick(rng)
        q = int(rng.integers(min(4, q_max), q_max + 1))
        removed = list(OPERATORS.values())[k_op](problem, current, q, rng)
        trial = ruin_recreate(problem, current, removed, REGRETS[k_re], rng, q_max)
        routes_pool.add_plan(trial, changed_from=current)
        value = total(trial)
        temperature = per_task * T_START * (T_END / T_START) ** frac
        score = 0.0
        if value > best_value + EPS_GAIN:
            best, best_value, score = list(trial), value, SCORES[0]
            last_best = it
        if value > current_value + EPS_GAIN:
            score = max(score, SCORES[1])
        elif rng.random() < math.exp(min(0.0, value - current_value) / temperature):
            score = SCORES[2]
        if score > 0 or value >= current_value:
            current, current_value = trial, value
        ops.reward(k_op, score)
        regrets.reward(k_re, score)
    if partition:
        best = best_partition(problem, routes_pool, best)
    if problem.turns is not None and m > LARGE:
        # a last local search on a large turn model: 3.8 s for +4.0 at 50 x 1000 (0.005%)
        return best
    return local_search(problem, best, rng, exact=m <= EXACT_MOVES_TASKS)


def solve_lns(
    problem: Problem,
    *,
    seed: int = 0,
    time_limit_s: float = budget.DEFAULT_TIME_LIMIT_S,
    iterations: int | None = None,
    max_remove: int | None = None,
    partition: bool = True,
) -> list[list[int]]:
    """The ALNS plan for ``problem`` (see the module docstring) within ``time_limit_s`` worth
    of work units (or exactly ``iterations`` ALNS iterations)."""
    rng = np.random.default_rng(seed)
    units = budget.units(time_limit_s)
    options = {"max_remove": max_remove, "partition": partition}
    if problem.turns is not None and problem.n_tasks > EXACT_MOVES_TASKS:
        pairwise = problem.pairwise()
        first_units = int(units * PAIRWISE_SHARE)
        pair_options = {**options, "max_remove": max_remove or remove_max(pairwise, False)}
        first = search(pairwise, construct(pairwise, rng), rng, first_units, **pair_options)
        start = local_search(
            problem, [clean(problem, i, r.tasks) for i, r in enumerate(first)], rng
        )
        turn_iterations = None if iterations is None else max(1, iterations // 4)
        best = search(
            problem, start, rng, units - first_units, iterations=turn_iterations, **options
        )
    else:
        best = search(
            problem, construct(problem, rng), rng, units, iterations=iterations, **options
        )
    return [r.tasks.tolist() for r in best]


@register(
    "lns", "the adaptive LNS of auto, even where auto would use exact", rank=30, budgeted=True
)
def lns_solver(problem: Problem, *, seed: int = 0, **options) -> Solution:
    return Solution(solve_lns(problem, seed=seed, **options))
