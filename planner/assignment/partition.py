"""Set partitioning over a pool of routes: the best plan made of routes the search has seen.

The objective is a sum over vehicles of each route's own value, so any choice of pool routes
that gives each vehicle at most one route and each task at most one visit is a valid,
profitable plan worth the sum of its routes' values. :func:`best_partition` finds the best
such choice with HiGHS (a MIP: one binary per pool route, a row per vehicle and per task,
all ``<= 1``), started from the search's best plan, so it is never worse than that plan.

HiGHS runs single-threaded with a node limit (deterministic) and a generous time limit as
a safety net only (:data:`TIME_LIMIT_S`; hitting it keeps the best incumbent, which is
still valid). The pool keeps, per vehicle, the :data:`PER_VEHICLE` best routes.

Measured with the large ruins of :mod:`.lns` (10 s budgets, 20 x 200): +25 (0.15 %) on a
plain instance, +45 (0.35 %) on one with windows and capabilities, for 0.5-1.5 s of CPU
(with 400 routes per vehicle HiGHS took 10 s there for about the same gain).
"""

from __future__ import annotations

import numpy as np

from planner.assignment.insertion import EPS_GAIN, RouteEval, evaluate
from planner.assignment.problem import Problem

PER_VEHICLE = 100  # pool routes kept per vehicle (the best by value; 400: HiGHS took 10 s)
MAX_NODES = 2000  # branch-and-bound nodes (deterministic limit)
TIME_LIMIT_S = 60.0  # safety net only


class RoutePool:
    """Distinct profitable routes per vehicle, with their values."""

    def __init__(self, n_vehicles: int) -> None:
        self.routes: list[dict[tuple[int, ...], float]] = [{} for _ in range(n_vehicles)]

    def add_plan(self, plan: list[RouteEval], changed_from: list[RouteEval] | None = None) -> None:
        """Add the routes of ``plan`` (only those that differ from ``changed_from``)."""
        for i, r in enumerate(plan):
            if changed_from is not None and r is changed_from[i]:
                continue
            if r.feasible and len(r.tasks):
                self.routes[i][tuple(int(j) for j in r.tasks)] = r.value

    def columns(self) -> list[tuple[int, tuple[int, ...], float]]:
        """(vehicle, route, value) of the best :data:`PER_VEHICLE` routes of every vehicle."""
        out = []
        for i, routes in enumerate(self.routes):
            ranked = sorted(routes.items(), key=lambda kv: (-kv[1], kv[0]))[:PER_VEHICLE]
            out += [(i, r, v) for r, v in ranked]
        return out

    def __len__(self) -> int:
        return sum(len(r) for r in self.routes)


def best_partition(
    problem: Problem, pool: RoutePool, incumbent: list[RouteEval]
) -> list[RouteEval]:
    """The best plan of pool routes (and ``incumbent``'s), never worse than ``incumbent``."""
    pool.add_plan(incumbent)
    cols = pool.columns()
    chosen = solve_packing(problem.n_vehicles, problem.n_tasks, cols, incumbent)
    if chosen is None:
        return incumbent
    plan = [evaluate(problem, i, []) for i in range(problem.n_vehicles)]
    for k in chosen:
        i, route, _ = cols[k]
        plan[i] = evaluate(problem, i, list(route))
    ok = all(r.feasible for r in plan)
    better = sum(r.value for r in plan) > sum(r.value for r in incumbent) + EPS_GAIN
    return plan if ok and better else incumbent


def solve_packing(
    n_vehicles: int,
    n_tasks: int,
    cols: list[tuple[int, tuple[int, ...], float]],
    incumbent: list[RouteEval],
) -> list[int] | None:
    """Indices of the columns of the best packing (HiGHS), or None when HiGHS is missing or
    finds nothing better than the incumbent's columns."""
    try:
        import highspy
    except ImportError:  # optional at run time: the LNS result stands without it
        return None
    index = {(i, r): k for k, (i, r, _) in enumerate(cols)}
    start = np.zeros(len(cols))
    for i, r in enumerate(incumbent):
        key = (i, tuple(int(j) for j in r.tasks))
        if key in index:
            start[index[key]] = 1.0
    h = highspy.Highs()
    for name, value in (
        ("output_flag", False),
        ("threads", 1),
        ("random_seed", 0),
        ("mip_max_nodes", MAX_NODES),
        ("time_limit", TIME_LIMIT_S),
        ("mip_rel_gap", 1e-9),
    ):
        h.setOptionValue(name, value)
    h.passModel(_packing_lp(highspy, n_vehicles, n_tasks, cols))
    sol = highspy.HighsSolution()
    sol.col_value = list(start)
    sol.value_valid = True
    h.setSolution(sol)
    h.run()
    x = np.asarray(h.getSolution().col_value)
    if len(x) != len(cols):
        return None
    return [int(k) for k in np.flatnonzero(x > 0.5)]


def _packing_lp(highspy, n_vehicles: int, n_tasks: int, cols) -> object:
    """max sum v_r x_r, one row per vehicle and per task (<= 1), x binary."""
    lp = highspy.HighsLp()
    lp.num_col_ = len(cols)
    lp.num_row_ = n_vehicles + n_tasks
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.col_cost_ = np.array([v for _, _, v in cols], dtype=float)
    lp.col_lower_ = np.zeros(len(cols))
    lp.col_upper_ = np.ones(len(cols))
    lp.row_lower_ = np.full(lp.num_row_, -highspy.kHighsInf)
    lp.row_upper_ = np.ones(lp.num_row_)
    starts, index = [0], []
    for i, r, _ in cols:
        index += [i] + [n_vehicles + j for j in r]
        starts.append(len(index))
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.array(starts, dtype=np.int32)
    lp.a_matrix_.index_ = np.array(index, dtype=np.int32)
    lp.a_matrix_.value_ = np.ones(len(index))
    lp.a_matrix_.num_col_ = len(cols)
    lp.a_matrix_.num_row_ = lp.num_row_
    lp.integrality_ = [highspy.HighsVarType.kInteger] * len(cols)
    return lp
