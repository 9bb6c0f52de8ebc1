"""Why a task is unassigned, in an operator's words: which vehicle came closest, by how much.

:func:`explain_unassigned` is the full clause the plan command prints; :func:`short_unassigned`
the few words plan.png writes beside the task. Both measure the same shortfall (one place).

The reasons themselves are :func:`planner.assignment.unassigned_reasons`' (judged on the direct
flight from each start); this module only measures the shortfall behind each one.
"""

from __future__ import annotations

import numpy as np

from planner.plan_result import PlanResult
from planner.scenario import Scenario


def explain_unassigned(result: PlanResult, scenario: Scenario) -> dict[str, str]:
    """Task id -> one clause saying why it is unassigned, for every unassigned task."""
    index = {t.id: j for j, t in enumerate(scenario.tasks)}
    return {
        tid: _explain(result, scenario, index[tid], result.unassigned_reasons.get(tid, "?"))
        for tid in result.unassigned
    }


def short_unassigned(result: PlanResult, scenario: Scenario) -> dict[str, str]:
    """Task id -> a few words (a map label) saying why it is unassigned."""
    index = {t.id: j for j, t in enumerate(scenario.tasks)}
    out = {}
    for tid in result.unassigned:
        reason = result.unassigned_reasons.get(tid, "?")
        out[tid] = _short(result, scenario, index[tid], reason)
    return out


def _short(result: PlanResult, scenario: Scenario, j: int, reason: str) -> str:
    if reason == "no capable vehicle":
        return f"needs {scenario.tasks[j].requires}"
    if reason == "unreachable":
        return "no safe path"
    if reason == "not profitable":
        return "not worth its cost"
    shortfall = _shortfall(result, j, reason)
    if shortfall is None:
        return reason
    vehicle, amount = shortfall
    vid = scenario.vehicles[vehicle].id
    if reason == "range":
        return f"out of range (v{vid} {_km(amount)} short)"
    return f"too late (v{vid} {amount:.0f} s late)"


def _shortfall(result: PlanResult, j: int, reason: str) -> tuple[int, float] | None:
    """(closest vehicle's index, how far short in m or how late in s) for a range or time
    window reason; None for any other reason or without the problem."""
    problem = result.problem
    if problem is None:
        return None
    direct = problem.start_dist[:, j]
    back = problem.home_dist[j, :] if problem.return_home else np.zeros_like(direct)
    need = direct + back
    usable = problem.capable[:, j] & np.isfinite(need)
    if reason == "range":
        short = np.where(usable, need - problem.range, np.inf)
        i = int(np.argmin(short))
        return i, float(short[i])
    if reason.startswith("outside its time window"):
        arrive = np.where(usable & (need <= problem.range), direct / problem.speed, np.inf)
        i = int(np.argmin(arrive))
        return i, float(arrive[i] - problem.window[j, 1])
    return None


def _km(metres: float) -> str:
    return f"{metres / 1000:.1f} km"


def _explain(result: PlanResult, scenario: Scenario, j: int, reason: str) -> str:
    problem = result.problem
    task = scenario.tasks[j]
    ids = [v.id for v in scenario.vehicles]
    if reason == "no capable vehicle":
        return f"needs capability {task.requires!r}, which no vehicle has"
    if reason == "unreachable":
        return "no safe path to it from any vehicle's start (walled in by no-fly zones)"
    if problem is None:
        return reason
    if reason == "range":
        i, short = _shortfall(result, j, reason)
        need = problem.range[i] + short
        trip = "there and back home" if problem.return_home else "to reach it"
        return (
            f"out of range: the closest, vehicle {ids[i]}, needs {_km(need)} {trip} "
            f"on its shortest safe path but has {_km(problem.range[i])}, {_km(short)} short"
        )
    if reason.startswith("outside its time window"):
        i, late = _shortfall(result, j, reason)
        close = problem.window[j, 1]
        return (
            f"too late: the earliest, vehicle {ids[i]}, arrives after {close + late:.0f} s "
            f"(shortest safe path) but its time window closes at {close:.0f} s, "
            f"{late:.0f} s late"
        )
    if reason == "not profitable":
        return (
            "a vehicle could fly to it alone, but none can add it to its route without "
            f"losing more than it is worth (score {task.score:g}, less the discount for "
            "arriving late): its range is spent on tasks worth more, or the detour costs more"
        )
    return reason
