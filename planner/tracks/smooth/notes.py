"""Notes on a finished track: where it turns much more than the route, and which run-ins a
zone shortened."""

from __future__ import annotations

import math

from planner.tracks.arcs import Piece
from planner.tracks.smooth.state import Rounds, Smoothing, directions, turn_in
from planner.tracks.smooth.stops import stop_run_in


def note_run_ins(inp: Smoothing, st: Rounds, choice: list[int]) -> None:
    """Note every task whose run-in a zone shortened: the autopilot may pass it farther
    off. (A run-in cut to half the distance from a close previous stop is not noted: the
    flight check says whether that task is missed.)"""
    for k, stop in enumerate(st.stops):
        if stop.run_in is None or stop.run_in_scale >= 1.0:
            continue
        opt = stop.options[choice[k]]
        got = stop_run_in(inp, st, k, opt)
        want = stop.run_in(turn_in(inp, k, opt))
        if got < 0.9 * want:
            st.notes.append(
                f"run-in to {stop.label} shortened to {got:.0f} m of {want:.0f} m "
                "(a zone in the way)"
            )


def note_turns(inp: Smoothing, st: Rounds, path: list[Piece]) -> None:
    """Note every stop where the track turns much more than the route (loops, reversals)."""
    turned = [0.0] * len(st.stops)
    for p in path:
        if p.kind == "arc" and p.stop >= 0:
            turned[p.stop] += p.angle
    for k, stop in enumerate(st.stops):
        d_in, d_out = directions(inp, k)
        if k == 0 and inp.start_heading is not None:
            d_in = inp.start_heading  # the turn from the heading onto the route
        route = 0.0
        if d_in is not None and d_out is not None:
            route = math.acos(max(-1.0, min(1.0, float(d_in @ d_out))))
        if turned[k] > math.radians(150.0) or turned[k] > route + math.radians(45.0):
            st.notes.append(
                f"{math.degrees(turned[k]):.0f} deg of turns at {stop.label} "
                f"(the route turns {math.degrees(route):.0f} deg there)"
            )
