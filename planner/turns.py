"""The turns a track is built from: safety circles about zone points, a stop's turns in and out.

Every circle is a :class:`planner.arcs.Turn`. :class:`TurnParams` holds the radii of one
smoothing round (they grow when a check fails); :class:`Stop` and :class:`Option` describe a
point the track must pass (start, task, end) and one way of passing it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.arcs import Turn


@dataclass(frozen=True)
class Option:
    """How the track passes one stop: heading h (None: free end) and its turn sides."""

    heading: tuple[float, float] | None
    side_in: int = 0  # side of the turn into the stop (0: none)
    side_out: int = 0


@dataclass
class Stop:
    """A point the track passes exactly: the start, a task, or the end (last task or home).

    ``options`` are the ways of passing it tried this round, ``banned`` those a check rejected,
    ``extended`` whether the longer list of headings is in use, ``half`` the half-length c of
    its straight (the spacing of its extension points)."""

    xy: np.ndarray
    kind: str  # "start" | "task" | "end"
    label: str
    options: list[Option] = field(default_factory=list)
    banned: set[int] = field(default_factory=set)
    extended: bool = False
    half: float = 0.0  # half-length c of its straight


@dataclass
class TurnParams:
    """Radii of one smoothing round (they carry the margins; see :mod:`planner.smooth`)."""

    r_turn: float  # radius of task / start turns, and minimum radius of every turn
    r_safe: float  # radius of safety circles about zone points
    step: float  # arc step, rad
    inset: float = 0.0  # how far the spline runs inside its circles, relative to the radius


def unit(v: np.ndarray) -> np.ndarray:
    """v / |v| (v itself when zero)."""
    n = float(np.hypot(v[0], v[1]))
    return v / n if n > 0 else v


def cross(a: np.ndarray, b: np.ndarray) -> float:
    """z component of a x b (> 0: b turns left of a)."""
    return float(a[0] * b[1] - a[1] * b[0])


def fillet_turn(
    v: np.ndarray, d_in: np.ndarray, d_out: np.ndarray, side: int, params: TurnParams
) -> Turn:
    """A plain fillet of the minimum radius tangent to both legs at a vertex with no zone near
    (a route only turns there if something made it, but be safe)."""
    inward = unit(d_out - d_in)
    half = 0.5 * math.acos(max(-1.0, min(1.0, float(d_in @ d_out))))
    centre = v + inward * params.r_turn / max(math.cos(half), 1e-6)
    return Turn(float(centre[0]), float(centre[1]), params.r_turn, side, "zone")


def safety_turn(z: np.ndarray, away: np.ndarray, side: int, params: TurnParams, kind: str) -> Turn:
    """Circle about zone point ``z`` keeping r_safe from it, of radius >= r_turn: when r_turn is
    larger, the centre moves along ``away`` (into the zone) so the circle still contains the
    safety circle of z."""
    radius = max(params.r_safe, params.r_turn)
    # The spline runs inside the circle by radius * inset: keep that much more room.
    centre = z + unit(away) * (radius - params.r_safe) * (1.0 - params.inset)
    return Turn(float(centre[0]), float(centre[1]), radius, side, kind, radius > params.r_safe)


def stop_turns(stop: Stop, opt: Option, params: TurnParams) -> tuple[Turn | None, Turn | None]:
    """Turn into and out of ``stop`` for option ``opt`` (tangent to its straight's ends)."""
    if opt.heading is None:
        return None, None
    h = np.asarray(opt.heading)
    left = np.array([-h[1], h[0]])
    c, r = stop.half, params.r_turn
    t_in = t_out = None
    if opt.side_in:
        ctr = stop.xy - c * h + opt.side_in * r * left
        t_in = Turn(float(ctr[0]), float(ctr[1]), r, opt.side_in, "task_in")
    if opt.side_out:
        ctr = stop.xy + c * h + opt.side_out * r * left
        t_out = Turn(float(ctr[0]), float(ctr[1]), r, opt.side_out, "task_out")
    return t_in, t_out
