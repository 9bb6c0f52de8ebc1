"""Task assignment, the paper's second layer (section 3): who does which task, in which order.

Entry point: :func:`solve` (``solve(problem, solver="auto", seed=0, time_limit_s=None)``)
on a :class:`Problem` (the scenario and its cost matrix as arrays), returning an
:class:`Assignment`. The solvers are registered in :mod:`.registry`, one module each:
``auto`` (:mod:`.auto`), ``exact`` (:mod:`.exact`), ``pso`` (:mod:`.pso`), ``lns``
(:mod:`.lns`), ``greedy`` and ``regret`` (:mod:`.greedy`). The objective they all maximise
is :mod:`.objective`; the search budget is :mod:`.budget`.
"""

from planner.assignment.problem import Problem
from planner.assignment.registry import UnknownSolverError, help_text, names, solvers
from planner.assignment.solve import Assignment, solve, unassigned_reasons

__all__ = [
    "Assignment",
    "Problem",
    "UnknownSolverError",
    "help_text",
    "names",
    "solve",
    "solvers",
    "unassigned_reasons",
]
