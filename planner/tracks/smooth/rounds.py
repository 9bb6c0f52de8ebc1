"""Steps 1 to 5 in rounds: size the stops and their turns, choose, build the spline, check
it; apply one fix for the worst violation and go again."""

from __future__ import annotations

import numpy as np

from planner.tracks.smooth.choice import NoChoice, solve
from planner.tracks.smooth.fix import Stuck, fix, more_ways
from planner.tracks.smooth.notes import note_run_ins, note_turns
from planner.tracks.smooth.spline import Smoothed, spline, spline_track
from planner.tracks.smooth.state import MAX_FIXES, Failure, Rounds, Smoothing, turn_params
from planner.tracks.smooth.stops import leg_turns, size_stops


def run(inp: Smoothing, st: Rounds) -> Smoothed | Failure:
    """Steps 1 to 5 in rounds, until the spline meets every bound (the track) or the fixes
    run out (a :class:`Failure` naming the place and why). No step raises to steer another."""
    last_problem = "nowhere near a zone"
    for _round in range(MAX_FIXES):
        params = turn_params(inp, st)
        size_stops(inp, st, params)  # 1. the stops' options and sizes
        turns_of = [leg_turns(inp, st, m, params) for m in range(len(inp.legs))]
        solved = solve(inp, st, params, turns_of)  # 2., 3. tangents and choices
        if solved is None:
            break  # out of effort
        if isinstance(solved, NoChoice):
            if more_ways(inp, st, solved.stop):
                continue
            return _no_way(inp, st, solved.stop, last_problem)
        s = spline(st, *solved)  # 4. control points, the spline sampled
        problem = fix(inp, st, s)  # 5. check and fix
        if isinstance(problem, Stuck):
            return _stuck(inp, st, problem)
        if problem is None:
            note_turns(inp, st, s.path)
            note_run_ins(inp, st, s.choice)
            return spline_track(inp, st, s)
        last_problem = problem
    near = min(st.stops, key=lambda s: float(np.hypot(*(s.xy - st.last_x))))
    return Failure(
        f"vehicle {inp.vehicle_id}: no track near {near.label} "
        f"({near.xy[0]:.0f}, {near.xy[1]:.0f}) meets turn radius {inp.r_min:.0f} m and "
        f"{inp.safety:g} m clearance (the closest attempt comes {last_problem})"
    )


def _stuck(inp: Smoothing, st: Rounds, problem: Stuck) -> Failure:
    a, b = st.stops[problem.leg], st.stops[problem.leg + 1]
    return Failure(
        f"vehicle {inp.vehicle_id}: no flyable way from {a.label} to {b.label} "
        f"with turn radius {inp.r_min:.0f} m and {inp.safety:g} m clearance "
        f"(every way tried comes {problem.where})"
    )


def _no_way(inp: Smoothing, st: Rounds, k: int, last_problem: str) -> Failure:
    a, b = st.stops[k - 1], st.stops[k]
    return Failure(
        f"vehicle {inp.vehicle_id}: no flyable way from {a.label} "
        f"({a.xy[0]:.0f}, {a.xy[1]:.0f}) to {b.label} ({b.xy[0]:.0f}, {b.xy[1]:.0f}) "
        f"with turn radius {inp.r_min:.0f} m and {inp.safety:g} m clearance "
        f"(every way tried comes {last_problem})"
    )
