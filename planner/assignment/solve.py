"""Task assignment (paper section 3): :func:`solve`, the one entry point, and its result.

The solvers are registered in :mod:`.registry` (``mavplan plan --help`` lists them); all
return plans that validate with :func:`planner.assignment.objective.objective`.

With a turn model (``Problem.turns``, :mod:`.turn_cost`: what the turns at the start and at
each task add to the legs) the heuristics (``auto``'s LNS, ``greedy``, ``regret``, ``lns``)
search it directly; ``exact`` and ``pso`` search the pairwise model (``exact`` stays exact
on it) and their plans are then evaluated, and made profitable, on the turn-aware one;
``auto`` polishes an exact plan there with local search.

Every solver keeps plans *profitable*: a task is only assigned where its value is > 0 (so
no vehicle flies to a task for nothing, e.g. to kill time before a window opens: vehicles
do not wait), and ``exact`` is optimal over such plans; a task left out gets a reason in
:attr:`Assignment.unassigned`.

The bound (:attr:`Assignment.bound`): ``"exact"`` when the solver proved its plan optimal
on the problem's own model (bound = objective), else ``"upper"`` with the single-task
bound of :mod:`.bound` (no plan can exceed it; loose), else ``"none"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.assignment import budget, registry
from planner.assignment.bound import upper_bound
from planner.assignment.insertion import profitable
from planner.assignment.objective import objective
from planner.assignment.problem import Problem


@dataclass(frozen=True)
class Assignment:
    routes: tuple[tuple[int, ...], ...]  # per vehicle (scenario order), task indices in order
    objective: float  # predicted objective (docs/objective.md), from planner.assignment.objective
    solver: str
    seed: int
    unassigned: dict[int, str] = field(default_factory=dict)  # task index -> reason
    # the best known bound on the optimum of the same model: "exact" (objective is optimal),
    # "upper" (a relaxation's value, objective <= bound) or "none" (bound is None)
    bound: float | None = None
    bound_kind: str = "none"
    time_limit_s: float | None = None  # the search budget the solver was given (None: none)


def unassigned_reasons(problem: Problem, routes: Sequence[Sequence[int]]) -> dict[int, str]:
    """Why each task outside ``routes`` is unassigned, judged on the direct flight from each start.

    In order of precedence: "no capable vehicle", "unreachable", "range" (start
    -> task (-> home) longer than every capable vehicle's range), "outside its
    time window for every vehicle" (even the direct flight arrives after the
    window closes), "not profitable" (no vehicle could do it with value > 0, or
    doing it would lower the objective of this plan).
    """
    assigned = {int(j) for r in routes for j in r}
    reasons: dict[int, str] = {}
    direct = problem.start_dist  # (N, M)
    back = problem.home_dist.T if problem.return_home else np.zeros_like(direct)
    t = direct / problem.speed[:, None]
    for j in range(problem.n_tasks):
        if j in assigned:
            continue
        cap = problem.capable[:, j]
        reach = cap & np.isfinite(direct[:, j]) & np.isfinite(back[:, j])
        in_range = reach & (direct[:, j] + back[:, j] <= problem.range)
        in_time = in_range & (t[:, j] <= problem.window[j, 1])
        if not cap.any():
            reasons[j] = "no capable vehicle"
        elif not reach.any():
            reasons[j] = "unreachable"
        elif not in_range.any():
            reasons[j] = "range"
        elif not in_time.any():
            reasons[j] = "outside its time window for every vehicle"
        else:
            reasons[j] = "not profitable"
    return reasons


def solve(
    problem: Problem,
    solver: str = "auto",
    seed: int = 0,
    time_limit_s: float | None = None,
    **options: object,
) -> Assignment:
    """Assign tasks to vehicles with ``solver`` (a registered name), seeded by ``seed``,
    within ``time_limit_s`` of work (default :data:`.budget.DEFAULT_TIME_LIMIT_S`; a count of
    work units, not wall time, so the same inputs give the same plan).

    The returned plan is validated by :func:`planner.assignment.objective.objective`
    (which raises for an invalid plan), so an invalid plan is never returned.
    """
    entry = registry.get(solver)
    limit = budget.check_time_limit(
        budget.DEFAULT_TIME_LIMIT_S if time_limit_s is None else time_limit_s
    )
    optimal = problem.n_tasks == 0 or problem.n_vehicles == 0
    if optimal:
        routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    else:
        if entry.budgeted:
            options = {"time_limit_s": limit, **options}
        found = entry.fn(problem, seed=seed, **options)
        routes = [list(map(int, r)) for r in found.routes]
        optimal = found.optimal
        if problem.turns is not None:  # pso and exact search the pairwise model
            routes = profitable(problem, routes)
    value = objective(problem, routes)
    bound = value if optimal else upper_bound(problem)
    kind = "exact" if optimal else ("none" if bound is None else "upper")
    return Assignment(
        routes=tuple(tuple(r) for r in routes),
        objective=value,
        solver=solver,
        seed=seed,
        unassigned=unassigned_reasons(problem, routes),
        bound=bound,
        bound_kind=kind,
        time_limit_s=limit if entry.budgeted else None,
    )
