"""``auto``, the default solver: exact where that is fast, else the adaptive LNS.

``exact`` (:mod:`.exact`) when the problem is small enough to be proven fast (<= 12
candidate tasks and <= 20 vehicles, or <= 14 and <= 6: about 0.1 s at the paper's 4 x 12);
with a turn model its pairwise-optimal plan is then polished by local search on the
turn-aware model. Otherwise, and when exact gives up (too many labels), the ALNS of
:mod:`.lns` within the time limit.
"""

from __future__ import annotations

import numpy as np

from planner.assignment import exact, lns
from planner.assignment.greedy import empty_routes, recreate
from planner.assignment.insertion import profitable
from planner.assignment.local_search import local_search, polish
from planner.assignment.problem import Problem
from planner.assignment.registry import Solution, register


@register("auto", "exact when small, else adaptive LNS within --time-limit (default)", 0, True)
def solve_auto(problem: Problem, *, seed: int = 0, **options) -> Solution:
    if exact.fast_enough(problem):
        try:
            routes = exact.solve_exact(problem, initial=_incumbent(problem))
        except exact.ExactTooLargeError:
            pass  # too many non-dominated partial routes: fall back to the heuristic
        else:
            if problem.turns is None:
                return Solution(routes, optimal=True)
            # exact is optimal without the turns: polish its plan on the turn-aware model
            return Solution(polish(problem, profitable(problem, routes), seed=seed))
    return Solution(lns.solve_lns(problem, seed=seed, **options))


def _incumbent(problem: Problem) -> list[list[int]]:
    """Best and regret-2 insertion, each improved by local search: the better plan is the
    incumbent exact prunes against (the tighter it is, the fewer labels survive)."""
    rng = np.random.default_rng(0)
    plans = []
    for regret in (False, True):
        routes = recreate(problem, empty_routes(problem), np.arange(problem.n_tasks), regret=regret)
        plans.append(local_search(problem, routes, rng))
    best = max(plans, key=lambda rs: sum(r.value for r in rs))
    return [r.tasks.tolist() for r in best]
