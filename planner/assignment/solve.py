"""Task assignment (paper section 3): the solver registry and :func:`solve`.

Solvers (all return plans that validate with :func:`planner.assignment.objective.objective`):

- ``auto`` (default): ``exact`` when the problem is small enough to be proven
  fast (<= 12 candidate tasks and <= 20 vehicles, or <= 14 and <= 6: ~0.1 s at
  the paper's 4 x 12),
  otherwise construction + local search + large-neighbourhood search
  (:mod:`planner.assignment.lns`), deterministic for a seed.
- ``pso``: the paper's improved PSO, eq. (2) and (3) (:mod:`planner.assignment.pso`).
- ``exact``: the proven optimum for small problems (:mod:`planner.assignment.exact`).
- ``greedy``: best-insertion baseline (:mod:`planner.assignment.greedy`).
- ``regret``: regret-2 insertion; ``lns``: the heuristic of ``auto`` forced.

With a turn model (``Problem.turns``, :mod:`.turn_cost`: what the turns at the start
and at each task add to the legs) the heuristics (``auto``'s LNS, ``greedy``, ``regret``,
``lns``) search it directly; ``exact`` and ``pso`` search the pairwise model (``exact`` stays
exact on it) and their plans are then evaluated, and made profitable, on the turn-aware one;
``auto`` polishes an exact plan there with local search.

Every solver keeps plans *profitable*: a task is only assigned where its value
is > 0 (so no vehicle flies to a task for nothing, e.g. to kill time before a
window opens: SPEC's vehicles do not wait), and ``exact`` is optimal over
such plans; a task left out gets a reason in :attr:`Assignment.unassigned`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.assignment.objective import objective
from planner.assignment.problem import Problem
from planner.errors import MavplanError


class UnknownSolverError(MavplanError):
    """The solver name is not in :data:`SOLVERS`."""


@dataclass(frozen=True)
class Assignment:
    routes: tuple[tuple[int, ...], ...]  # per vehicle (scenario order), task indices in order
    objective: float  # predicted objective (SPEC.md), from planner.assignment.objective
    solver: str
    seed: int
    unassigned: dict[int, str] = field(default_factory=dict)  # task index -> reason
    # the best known bound on the optimum of the same model: "exact" (objective is optimal),
    # "upper" (a relaxation's value, objective <= bound) or "none" (bound is None)
    bound: float | None = None
    bound_kind: str = "none"
    time_limit_s: float | None = None  # the search budget the solver was given (None: none)


def _auto(problem: Problem, seed: int, **options: object) -> list[list[int]]:
    from planner.assignment import exact, lns

    if exact.fast_enough(problem):
        try:
            routes = exact.solve_exact(problem)
        except exact.ExactTooLargeError:
            pass  # too many non-dominated partial routes: fall back to the heuristic
        else:
            if problem.turns is None:
                return routes
            # exact is optimal without the turns: polish its plan on the turn-aware model
            return lns.polish(problem, _profitable(problem, routes), seed=seed)
    return lns.solve_lns(problem, seed=seed, **options)  # type: ignore[arg-type]


def _profitable(problem: Problem, routes: Sequence[Sequence[int]]) -> list[list[int]]:
    """``routes`` made feasible and profitable on ``problem``'s own model (a no-op for the
    solvers that search it; a pairwise plan may lose tasks the turns make unprofitable)."""
    from planner.assignment.insertion import clean

    return [clean(problem, i, list(r)).tasks.tolist() for i, r in enumerate(routes)]


def _pso(problem: Problem, seed: int, **options: object) -> list[list[int]]:
    from planner.assignment.pso import solve_pso

    return solve_pso(problem, seed=seed, **options)  # type: ignore[arg-type]


def _exact(problem: Problem, seed: int, **options: object) -> list[list[int]]:
    from planner.assignment.exact import solve_exact

    return solve_exact(problem, **options)  # type: ignore[arg-type]


def _greedy(problem: Problem, seed: int, **options: object) -> list[list[int]]:
    from planner.assignment.greedy import solve_greedy

    return solve_greedy(problem)


def _regret(problem: Problem, seed: int, **options: object) -> list[list[int]]:
    from planner.assignment.greedy import solve_greedy

    return solve_greedy(problem, regret=True)


def _lns(problem: Problem, seed: int, **options: object) -> list[list[int]]:
    from planner.assignment.lns import solve_lns

    return solve_lns(problem, seed=seed, **options)  # type: ignore[arg-type]


SOLVERS: dict[str, Callable[..., list[list[int]]]] = {
    "auto": _auto,
    "pso": _pso,
    "exact": _exact,
    "greedy": _greedy,
    "regret": _regret,
    "lns": _lns,
}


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


def solve(problem: Problem, solver: str = "auto", seed: int = 0, **options: object) -> Assignment:
    """Assign tasks to vehicles with ``solver`` (a key of :data:`SOLVERS`), seeded by ``seed``.

    The returned plan is validated by :func:`planner.assignment.objective.objective`
    (which raises for an invalid plan), so an invalid plan is never returned.
    """
    try:
        fn = SOLVERS[solver]
    except KeyError:
        names = ", ".join(sorted(SOLVERS))
        raise UnknownSolverError(f"unknown solver {solver!r}; choose one of: {names}") from None
    if problem.n_tasks == 0 or problem.n_vehicles == 0:
        routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    else:
        routes = [list(map(int, r)) for r in fn(problem, seed, **options)]
        if problem.turns is not None:  # pso and exact search the pairwise model
            routes = _profitable(problem, routes)
    value = objective(problem, routes)
    return Assignment(
        routes=tuple(tuple(r) for r in routes),
        objective=value,
        solver=solver,
        seed=seed,
        unassigned=unassigned_reasons(problem, routes),
    )
