"""Oriented circles and the tangent lines between them (the geometry of Dubins paths).

A *turn* is a circle flown in one direction: ``side = +1`` counter-clockwise (a left turn),
``-1`` clockwise (a right turn). A point is a turn of radius 0. A path that flies from one turn
to the next leaves the first along the unique tangent line that is consistent with both
directions (Dubins' LSL, RSR, LSR, RSL) and follows each circle between the point where it
arrives and the point where it leaves.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi
#: A zone circle whose arc would sweep more than this is not touched by the taut path (a taut
#: path turns by less than pi around any one convex corner).
DROP_SWEEP = 1.05 * math.pi


@dataclass(frozen=True)
class Turn:
    """A circle of ``radius`` about ``centre`` flown with ``side`` (+1 left / CCW, -1 right / CW).

    ``kind`` says why it is there: "point" (start / end, radius 0), "task_in" / "task_out" (the
    turns either side of a task's straight), "zone" (around a zone vertex), "wrap" (added by a
    clearance fix).
    """

    cx: float
    cy: float
    radius: float
    side: int
    kind: str = "zone"
    pushed: bool = False  # a zone circle whose centre was moved off the zone point


def tangent(a: Turn, b: Turn) -> tuple[float, float, float, float] | None:
    """The line leaving turn ``a`` and arriving on turn ``b``, as (x0, y0, x1, y1), or None when
    no such line exists (the circles overlap too much for this pair of directions)."""
    dx, dy = b.cx - a.cx, b.cy - a.cy
    d = math.hypot(dx, dy)
    k = a.radius * a.side - b.radius * b.side
    if d <= 1e-12 or abs(k) > d:
        return None
    # Direction psi of the line: D . m = k with m = (sin psi, -cos psi), positive length.
    psi = math.atan2(dy, dx) + math.asin(k / d)
    ux, uy = math.cos(psi), math.sin(psi)
    mx, my = uy, -ux  # points from a centre to its tangent point, times side
    ra, rb = a.radius * a.side, b.radius * b.side
    return (a.cx + ra * mx, a.cy + ra * my, b.cx + rb * mx, b.cy + rb * my)


def angle_on(turn: Turn, x: float, y: float) -> float:
    """Polar angle of point (x, y) about the turn's centre."""
    return math.atan2(y - turn.cy, x - turn.cx)


def sweep(turn: Turn, start: tuple[float, float], end: tuple[float, float]) -> float:
    """Angle (0 .. 2 pi) flown on ``turn`` from ``start`` to ``end`` (both on the circle)."""
    if turn.radius <= 0.0:
        return 0.0
    a0 = angle_on(turn, *start)
    a1 = angle_on(turn, *end)
    s = (turn.side * (a1 - a0)) % TWO_PI
    # A whisker below 2 pi is a rounding error of a zero turn.
    return 0.0 if s > TWO_PI - 1e-9 else s


@dataclass
class Piece:
    """A line from p to q, an arc on ``turn`` from p to q sweeping ``angle``, or an extension
    line ("ext") through a stop at its midpoint ``mid``. ``leg`` and ``slot`` say where a fix
    goes (the leg, and the obstacle slot the piece follows); ``stop`` which stop's straight or
    turn it is (-1: none)."""

    kind: str
    p: np.ndarray
    q: np.ndarray
    turn: Turn | None = None
    angle: float = 0.0
    leg: int = -1
    slot: int = -1
    stop: int = -1
    mid: np.ndarray | None = None  # forced midpoint (a stop) of an extension line


def clears(a: Turn, b: Turn, c: Turn) -> bool:
    """Whether the tangent from a to b passes outside circle c (so c can be left out)."""
    t = tangent(a, b)
    if t is None:
        return False
    px, py, dx, dy = t[0], t[1], t[2] - t[0], t[3] - t[1]
    d2 = dx * dx + dy * dy
    f = ((c.cx - px) * dx + (c.cy - py) * dy) / d2 if d2 > 0 else 0.0
    f = min(1.0, max(0.0, f))
    return math.hypot(px + f * dx - c.cx, py + f * dy - c.cy) >= c.radius * (1.0 - 1e-9)


def piece_length(p: Piece) -> float:
    if p.kind == "arc":
        return p.turn.radius * p.angle
    return float(np.hypot(*(p.q - p.p)))


def point_on(p: Piece, s: float) -> np.ndarray:
    """Point at arc length s along piece p."""
    if p.kind == "arc":
        t = p.turn
        a = math.atan2(p.p[1] - t.cy, p.p[0] - t.cx) + t.side * s / t.radius
        return np.array([t.cx + t.radius * math.cos(a), t.cy + t.radius * math.sin(a)])
    return p.p + (p.q - p.p) * (s / float(np.hypot(*(p.q - p.p))))


def chain(
    nodes: list[tuple[Turn, int]], start: np.ndarray, end: np.ndarray, leg: int
) -> tuple[float, list[Piece]] | None:
    """Lines and arcs from ``start`` (on nodes[0]) to ``end`` (on nodes[-1]) around the turns
    in between (each with its obstacle slot), or None when a tangent does not exist."""
    nodes = list(nodes)
    while True:
        lines = []
        missing = None
        for i, ((a, _), (b, _)) in enumerate(itertools.pairwise(nodes)):
            t = tangent(a, b)
            if t is None:
                missing = i
                break
            lines.append(t)
        if missing is not None:
            # Overlapping circles. A circle pushed into the zone to get a radius >= r_min (see
            # planner.tracks.smooth) is only one of many that would do: drop it and let the
            # clearance check wrap the path if it must. Otherwise this way of passing is infeasible.
            i = missing
            drop = [j for j in (i + 1, i) if 0 < j < len(nodes) - 1]
            drop = [j for j in drop if nodes[j][0].kind in ("zone", "wrap") and nodes[j][0].pushed]
            if not drop:
                return None
            del nodes[drop[0]]
            continue
        arrive = [tuple(start)] + [(t[2], t[3]) for t in lines]
        leave = [(t[0], t[1]) for t in lines] + [tuple(end)]
        sweeps = [sweep(n, arrive[i], leave[i]) for i, (n, _) in enumerate(nodes)]
        droppable = [
            i
            for i in range(1, len(nodes) - 1)
            if nodes[i][0].kind in ("zone", "wrap")
            and sweeps[i] > DROP_SWEEP
            and clears(nodes[i - 1][0], nodes[i + 1][0], nodes[i][0])
        ]
        if not droppable:
            break
        del nodes[max(droppable, key=lambda i: sweeps[i])]
    pieces: list[Piece] = []
    length = 0.0
    for i, (n, slot) in enumerate(nodes):
        if sweeps[i] > 0.0:
            pieces.append(
                Piece("arc", np.array(arrive[i]), np.array(leave[i]), n, sweeps[i], leg, slot)
            )
            length += n.radius * sweeps[i]
        if i < len(lines):
            t = lines[i]
            p, q = np.array(t[:2]), np.array(t[2:])
            seg = float(np.hypot(*(q - p)))
            if seg > 0.0:
                pieces.append(Piece("line", p, q, leg=leg, slot=slot))
                length += seg
    return length, pieces


def unit(v: np.ndarray) -> np.ndarray:
    """v / |v| (v itself when zero)."""
    n = float(np.hypot(v[0], v[1]))
    return v / n if n > 0 else v


def cross(a: np.ndarray, b: np.ndarray) -> float:
    """z component of a x b (> 0: b turns left of a)."""
    return float(a[0] * b[1] - a[1] * b[0])


def trim_start(pieces: list[Piece], c: float) -> list[Piece]:
    """``pieces`` without their first ``c`` m (a line): a free start begins at the stop."""
    first = pieces[0]
    u = unit(first.q - first.p)
    rest = float(np.hypot(*(first.q - first.p))) - c
    out = list(pieces[1:])
    if rest > 1e-9:
        out.insert(0, Piece("line", first.p + c * u, first.q, leg=first.leg, slot=first.slot))
    return out


def trim_end(pieces: list[Piece], c: float) -> list[Piece]:
    """``pieces`` without their last ``c`` m (a line): a free end stops at the stop."""
    last = pieces[-1]
    u = unit(last.q - last.p)
    rest = float(np.hypot(*(last.q - last.p))) - c
    out = list(pieces[:-1])
    if rest > 1e-9:
        out.append(Piece("line", last.p, last.q - c * u, leg=last.leg, slot=last.slot))
    return out
