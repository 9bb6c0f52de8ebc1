"""Step 1, the turns: each stop's options (headings and turn sides) and sizes (its straight's
half-length c and run-in), and each leg's turns about the zones it passes."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely

from planner.tracks.arcs import Turn, cross
from planner.tracks.smooth.state import Rounds, Smoothing, directions, turn_in
from planner.tracks.turns import (
    Option,
    Stop,
    TurnParams,
    fillet_turn,
    safety_turn,
    task_options,
)


def size_stops(inp: Smoothing, st: Rounds, params: TurnParams) -> None:
    """Each stop's options, and its extension length c: one control spacing, at most a
    quarter of the distance to either neighbour."""
    for k, stop in enumerate(st.stops):
        stop.options = _options(inp, stop, k)
        near = []
        if k > 0:
            near.append(float(np.hypot(*(stop.xy - st.stops[k - 1].xy))))
        if k + 1 < len(st.stops):
            near.append(float(np.hypot(*(stop.xy - st.stops[k + 1].xy))))
        stop.half = min([params.r_turn * 2.0 * math.sin(params.step / 2)] + [d / 4 for d in near])
        stop.post = stop.half  # a short run-out; the run-in is per option (stop_run_in)
        stop.pre = stop.half


def _options(inp: Smoothing, stop: Stop, k: int) -> list[Option]:
    d_in, d_out = directions(inp, k)
    if stop.kind == "start" and inp.start_heading is not None:
        h = tuple(inp.start_heading)
        return [Option(h, 0, 1), Option(h, 0, -1)]
    if stop.kind in ("start", "end"):
        # Free heading: straight onto (off) the first (last) line, or if that fails, a
        # turn off (onto) a few headings near the route's direction.
        opts = [Option(None)]
        if stop.extended:
            d = d_out if stop.kind == "start" else d_in
            base = math.atan2(d[1], d[0])
            for off in (0.0, -45.0, 45.0):
                a = base + math.radians(off)
                h = (math.cos(a), math.sin(a))
                opts += [
                    Option(h, 0, s) if stop.kind == "start" else Option(h, s, 0) for s in (1, -1)
                ]
        return opts
    return task_options(d_in, d_out, stop.extended)


def leg_turns(inp: Smoothing, st: Rounds, m: int, params: TurnParams) -> list[tuple[Turn, int]]:
    """Obstacle turns of leg m in route order, each with its slot number.

    Consecutive route vertices around the same zone point (the bevels of a grown corner)
    make one turn: their circles would nearly coincide and tangents between them loop.
    """
    leg = inp.legs[m]
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(leg, axis=0).T))])
    groups: list[list] = []  # [along, zone point or None, side, [vertices], d_in, d_out, slot]
    for i, (v, d_in, d_out) in enumerate(inp.obstacle_vertices[m]):
        turn = cross(d_in, d_out)
        if abs(turn) < 1e-9 and float(d_in @ d_out) > 0:
            continue
        side = 1 if turn > 0 else -1
        z = _near_zone(inp, st, v)
        last = groups[-1] if groups else None
        if (
            last is not None
            and z is not None
            and last[1] is not None
            and last[2] == side
            and float(np.hypot(*(last[1] - z))) < 1e-6 * max(1.0, inp.safety)
        ):
            last[3].append(v)
            last[5] = d_out
            continue
        groups.append([float(cum[i + 1]), z, side, [v], d_in, d_out, i])
    slots: list[tuple[float, Turn, int]] = []
    for along, z, side, vs, d_in, d_out, slot in groups:
        if z is None:
            t = fillet_turn(vs[len(vs) // 2], d_in, d_out, side, params)
        else:
            t = safety_turn(z, z - np.mean(vs, axis=0), side, params, "zone")
        slots.append((along, t, slot))
    base = len(inp.obstacle_vertices[m])
    for w, (along, z, away, side) in enumerate(st.wraps[m]):
        slots.append((along, safety_turn(z, away, side, params, "wrap"), base + w))
    slots.sort(key=lambda s: s[0])
    return [(t, slot) for _, t, slot in slots]


def _near_zone(inp: Smoothing, st: Rounds, v: np.ndarray) -> np.ndarray | None:
    """The raw zone point nearest route vertex v, if a zone is what the route turns around
    (cached: the same vertices come back every round)."""
    if inp.union is None:
        return None
    key = (float(v[0]), float(v[1]))
    if key not in st.near:
        line = shapely.shortest_line(shapely.Point(v), inp.union)
        p = np.asarray(shapely.get_coordinates(line)[1])
        st.near[key] = p if float(np.hypot(*(p - v))) < 3.0 * inp.safety else None
    return st.near[key]


def stop_run_in(
    inp: Smoothing, st: Rounds, k: int, opt: Option, turn: float | None = None
) -> float:
    """Run-in of stop k with option ``opt``: ``run_in(turn)`` for ``turn`` (default: from
    the route's arrival direction to the option's heading; a free end: pi; a stop whose
    scale the flight check raised above 1: pi), times the stop's scale, at most half the
    distance from the previous stop (unless the scale is above 1), at least c."""
    stop = st.stops[k]
    if stop.run_in is None or stop.run_in_scale <= 0.0:
        return stop.half
    key = (k, opt, turn, stop.run_in_scale, stop.half)
    if key not in st.pres:
        st.pres[key] = _new_run_in(inp, st, k, opt, turn)
    return st.pres[key]


def _new_run_in(inp: Smoothing, st: Rounds, k: int, opt: Option, turn: float | None) -> float:
    stop = st.stops[k]
    if turn is None:
        turn = turn_in(inp, k, opt)
    if stop.run_in_scale > 1.0:  # flown too far off: the run-in of a full turn, and more
        turn = math.pi
    want = stop.run_in(turn) * stop.run_in_scale
    room = 0.5 * float(np.hypot(*(stop.xy - st.stops[k - 1].xy)))
    if stop.run_in_scale > 1.0:
        # Flown too far off with the run-in the previous stop left room for: the whole
        # run-in, even if the track must loop away from that stop and come back.
        room = math.inf
    return max(stop.half, min(want, room))


def shorten_run_in(stops: Sequence[Stop]) -> bool:
    """Halve the run-in of the first of ``stops`` that has one (no run-in below a tenth),
    with its options allowed again; False when none has a run-in left."""
    for stop in stops:
        if stop.run_in is not None and stop.run_in_scale > 0.0:
            stop.run_in_scale = 0.5 * stop.run_in_scale if stop.run_in_scale > 0.2 else 0.0
            stop.banned.clear()  # noted with its length by notes.note_run_ins
            return True
    return False


def can_extend(inp: Smoothing, stop: Stop) -> bool:
    """Whether more ways through ``stop`` remain to be tried (a given heading is fixed)."""
    return not stop.extended and not (stop.kind == "start" and inp.start_heading is not None)
