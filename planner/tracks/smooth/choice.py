"""Steps 2 and 3, tangents and choices: the chain of lines and arcs of each leg between two
options of its stops (:func:`planner.tracks.arcs.chain`), and one option per stop minimising
the route's length (dynamic programming over the legs)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from planner.tracks.arcs import Piece, Turn, chain, piece_length
from planner.tracks.smooth.state import MAX_CHAINS, Chain, Rounds, Smoothing, turn_in
from planner.tracks.smooth.stops import stop_run_in
from planner.tracks.turns import Option, Stop, TurnParams, stop_turns

Solved = tuple[list[int], list[list[Piece]]]  # the option per stop, the pieces per leg
_Back = list[tuple[int, list[Piece]] | None]  # per option: from which option, with which pieces


@dataclass(frozen=True)
class NoChoice:
    stop: int  # the first stop no option reaches


@dataclass(frozen=True, eq=False)
class _Pass:
    """What one DP pass shares: the smoothing, its state, this round's radii (and their key
    in the chain cache)."""

    inp: Smoothing
    st: Rounds
    params: TurnParams
    key: tuple


class _Ends(NamedTuple):
    """Leg m between option ``oa`` of its first stop and ``ob`` of its last, with the turns
    out of and into them and the leg's obstacle turns."""

    m: int
    a_stop: Stop
    oa: Option
    t_out: Turn | None
    b_stop: Stop
    ob: Option
    t_in: Turn | None
    turns: list[tuple[Turn, int]]


def solve(
    inp: Smoothing, st: Rounds, params: TurnParams, turns_of: list[list[tuple[Turn, int]]]
) -> Solved | NoChoice | None:
    """Step 3: one option per stop minimising the total length (dynamic programming over
    the legs, whose obstacle turns are ``turns_of``). :class:`NoChoice` names the first stop
    no option reaches; None: out of effort (``MAX_CHAINS``)."""
    dp = _Pass(inp, st, params, dataclasses.astuple(params))
    first = st.stops[0]
    cost = [math.inf if i in first.banned else 0.0 for i in range(len(first.options))]
    back: list[_Back] = []
    for m in range(len(inp.legs)):
        cost, arg = _dp_leg(dp, m, cost, turns_of[m])
        if st.out_of_effort:
            return None
        back.append(arg)
        if not any(math.isfinite(c) for c in cost):
            return NoChoice(m + 1)
    return _backtrack(len(inp.legs), cost, back)


def _dp_leg(
    dp: _Pass, m: int, cost: list[float], turns: list[tuple[Turn, int]]
) -> tuple[list[float], _Back]:
    """One DP step over leg m: the best cost of reaching each option of stop m + 1, and
    from which option of stop m with which pieces."""
    a_stop, b_stop = dp.st.stops[m], dp.st.stops[m + 1]
    new_cost: list[float] = []
    new_back: _Back = []
    for j, ob in enumerate(b_stop.options):
        best, arg = math.inf, None
        if j not in b_stop.banned:
            pre = stop_run_in(dp.inp, dp.st, m + 1, ob)
            t_in, _ = stop_turns(b_stop, ob, dp.params, pre)
            for i, oa in enumerate(a_stop.options):
                if not math.isfinite(cost[i]):
                    continue
                _, t_out = stop_turns(a_stop, oa, dp.params)
                res = _leg_chain(dp, _Ends(m, a_stop, oa, t_out, b_stop, ob, t_in, turns))
                if res is not None and cost[i] + res[0] < best:
                    best, arg = cost[i] + res[0], (i, res[1])
        new_cost.append(best)
        new_back.append(arg)
    return new_cost, new_back


def _backtrack(n_legs: int, cost: list[float], back: list[_Back]) -> Solved:
    """The DP's choice per stop and pieces per leg, from the cheapest last option back."""
    j = int(np.argmin(cost))
    choice = [j]
    legs_pieces: list[list[Piece]] = []
    for m in range(n_legs - 1, -1, -1):
        i, pieces = back[m][j]
        legs_pieces.append(pieces)
        choice.append(i)
        j = i
    return choice[::-1], legs_pieces[::-1]


def _leg_chain(dp: _Pass, e: _Ends) -> Chain:
    """Length and pieces of leg m between options oa and ob (None: infeasible). Cached:
    most rounds only ban an option, so the other legs' chains come back unchanged."""
    key = (
        e.m,
        e.oa,
        e.ob,
        e.a_stop.half,
        e.b_stop.half,
        e.b_stop.run_in_scale,
        dp.key,
        len(dp.st.wraps[e.m]),
    )
    if key not in dp.st.chains:
        dp.st.chains[key] = _new_leg_chain(dp, e)
    return dp.st.chains[key]


def _new_leg_chain(dp: _Pass, e: _Ends) -> Chain:
    m, b_stop, ob = e.m, e.b_stop, e.ob
    pre = stop_run_in(dp.inp, dp.st, m + 1, ob)
    res = _build_leg(dp, e, e.t_in, pre)
    if res is None or e.t_in is None or b_stop.run_in is None or b_stop.run_in_scale <= 0:
        return res
    # The run-in was sized for the route's turn; the turn flown into the stop is what the
    # arcs before it sweep (within a full run-in's length: earlier turns have died out by
    # the time the vehicle is there). Where that is wider, size the run-in for it (if the
    # leg still fits).
    swept, span, reach = 0.0, 0.0, stop_run_in(dp.inp, dp.st, m + 1, ob, math.pi)
    for p in reversed(res[1]):
        if span > reach:
            break
        if p.kind == "arc":
            swept += p.angle
        span += piece_length(p)
    want = stop_run_in(dp.inp, dp.st, m + 1, ob, max(turn_in(dp.inp, m + 1, ob), swept))
    if want <= pre * 1.05:
        return res
    t_in2, _ = stop_turns(b_stop, ob, dp.params, want)
    wider = _build_leg(dp, e, t_in2, want)
    return wider if wider is not None else res


def _build_leg(dp: _Pass, e: _Ends, t_in: Turn | None, pre: float) -> Chain:
    """Lines and arcs of leg m from option oa to ob, with turn ``t_in`` and run-in ``pre``
    into stop m+1."""
    m, a_stop, b_stop, t_out = e.m, e.a_stop, e.b_stop, e.t_out
    if t_out is not None:
        first = (t_out, -1)
        start = a_stop.xy + a_stop.half * np.asarray(e.oa.heading)
    else:
        first = (Turn(float(a_stop.xy[0]), float(a_stop.xy[1]), 0.0, 1, "point"), -1)
        start = a_stop.xy
    if t_in is not None:
        last = (t_in, 10**9)
        end = b_stop.xy - pre * np.asarray(e.ob.heading)
    else:
        last = (Turn(float(b_stop.xy[0]), float(b_stop.xy[1]), 0.0, 1, "point"), 10**9)
        end = b_stop.xy
    dp.st.effort += 1
    if dp.st.effort > MAX_CHAINS:
        dp.st.out_of_effort = True  # solve stops at the end of this leg
        return None
    res = chain([first, *e.turns, last], start, end, m)
    if res is None:
        return None
    length, pieces = res
    # A free start / end needs a straight of length c along its first / last line.
    if t_out is None and not _starts_straight(pieces[:1], a_stop.half):
        return None
    if t_in is None and not _starts_straight(pieces[-1:], pre):
        return None
    return _with_run_in(e, t_in, pre, end, length, pieces)


def _with_run_in(
    e: _Ends, t_in: Turn | None, pre: float, end: np.ndarray, length: float, pieces: list[Piece]
) -> Chain:
    """The leg's pieces marked with the stops their turns belong to, and its run-in from
    ``end`` (where the turn into the stop ends)."""
    m, b_stop = e.m, e.b_stop
    for p in pieces:
        if p.kind == "arc" and p.turn is e.t_out:
            p.stop = m
        elif p.kind == "arc" and p.turn is t_in:
            p.stop = m + 1
    if t_in is not None and pre > b_stop.half * (1 + 1e-9):
        # The run-in: straight from the end of the turn in to the stop's extension line.
        h = np.asarray(e.ob.heading)
        run = Piece("line", end, b_stop.xy - b_stop.half * h, leg=m, slot=10**9, stop=m + 1)
        pieces = [*pieces, run]
        length += pre - b_stop.half
    elif t_in is None and pre > b_stop.half * (1 + 1e-9):
        pieces[-1].stop = m + 1  # the free end's last line is its run-in
    return length, pieces


def _starts_straight(pieces: list[Piece], c: float) -> bool:
    """Whether ``pieces`` is one line at least ``c`` long."""
    return bool(pieces) and pieces[0].kind == "line" and _length(pieces[0]) >= c * (1 + 1e-9)


def _length(p: Piece) -> float:
    return float(np.hypot(*(p.q - p.p)))
