"""The turns a track is built from: safety circles about zone points, a stop's turns in and out.

Every circle is a :class:`planner.tracks.arcs.Turn`. :class:`TurnParams` holds the radii of one
smoothing round (they grow when a check fails); :class:`Stop` and :class:`Option` describe a
point the track must pass (start, task, end) and one way of passing it.

The geometry is designed for the autopilot that flies it, not only for the turn-rate limit
(issue 11): :func:`planned_radius` and :func:`run_in_length` state it, so that the
assignment's leg costs can model the same track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.guidance import Guidance  # the flight model's defaults, one place
from planner.tracks.arcs import Turn, cross, unit

#: Turns at stops are planned this many times r_min: flying a turn at r_min leaves the
#: autopilot no turn rate to correct its lag (an L1-guided 90 deg turn at r_min is flown 370 m
#: off; at 1.5 r_min, 120 m), and the remaining third of the rate absorbs the lag.
PLANNED_RADIUS_FACTOR = 1.5
#: Straight run-in before a task, in L1 distances, after a turn of RUN_IN_FULL_TURN or more.
#: Leg-by-leg L1 guidance settles on the run-in's line within about 2 L1: measured after
#: turns of 30-180 deg at 1.5 r_min, the closest approach to the task is <= 0.27 L1 with no
#: run-in, <= 0.15 L1 after 1 L1, <= 0.08 L1 after 1.5 L1, <= 0.04 L1 after 2 L1.
RUN_IN_L1 = 1.5
#: Turns from this angle up get the whole run-in; smaller turns a proportional share (the
#: transient after a turn grows with its last heading change, about 20-30 deg per waypoint
#: chord on an arc, and saturates there).
RUN_IN_FULL_TURN = math.radians(30.0)


def _l1_distance(vehicle) -> float:
    """The vehicle's L1 distance (ArduPlane NAVL1_PERIOD / NAVL1_DAMPING, library defaults
    20 s / 0.75 when the scenario gives no guidance): damping * period * speed / pi."""
    guidance = getattr(vehicle, "guidance", None) or Guidance()
    return float(guidance.l1_distance(vehicle.speed))


def planned_radius(vehicle) -> float:
    """Radius of every turn the track makes at its start and tasks, m:
    ``PLANNED_RADIUS_FACTOR * r_min`` = 1.5 V / u_max. Zone turns use
    ``max(safety circle, planned_radius)`` (a larger circle pushed into the zone so it still
    contains the safety circle). The track's curvature stays <= 1 / r_min with a third of
    the turn rate to spare."""
    return PLANNED_RADIUS_FACTOR * float(vehicle.r_min)


def run_in_length(vehicle, turn_angle_rad: float) -> float:
    """Length (m) of the straight the track flies into a task after a turn of
    ``turn_angle_rad``: ``RUN_IN_L1 * L1 * min(1, |turn| / 30 deg)`` with the vehicle's L1
    distance ``L1 = damping * period * speed / pi`` (955 m at 200 m/s with the defaults,
    so 1.43 km after any turn of 30 deg or more). The track leaves the task on a short
    run-out (one control-point spacing, about 0.09 planned radius) and then turns.

    The smoothing takes as the turn the larger of the route's (arrival direction to the
    task's heading) and what the track's arcs sweep within a full run-in before it; the
    run-in is at most half the distance from the previous stop, halved while a zone leaves
    no room (noted), and 1.6x a full-turn run-in per retry where the flight check finds the
    task flown > 0.8 acceptance radius off. With the turns at :func:`planned_radius`, a task
    where the route turns by a costs about this much extra length over the route through it
    (measured at 200 m/s, 6 deg/s, in r_min): 0.16 (60 deg), 0.51 (90), 1.07 (120),
    1.85 (150), 2.86 (180)."""
    share = min(1.0, abs(float(turn_angle_rad)) / RUN_IN_FULL_TURN)
    return RUN_IN_L1 * _l1_distance(vehicle) * share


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
    its straight (the spacing of its extension points); ``pre`` / ``post`` how far its
    straight reaches before / after it (>= c: the run-in and run-out), ``run_in`` the run-in
    wanted for a turn of angle a (None: c), ``run_in_scale`` a factor on it."""

    xy: np.ndarray
    kind: str  # "start" | "task" | "end"
    label: str
    options: list[Option] = field(default_factory=list)
    banned: set[int] = field(default_factory=set)
    extended: bool = False
    half: float = 0.0  # half-length c of its straight
    pre: float = 0.0  # straight before the stop (run-in), >= half
    post: float = 0.0  # straight after the stop (run-out), >= half
    run_in: object = None  # callable turn angle (rad) -> run-in length (m), or None
    run_in_scale: float = 1.0  # multiplies run_in; lowered where a zone is in the way


@dataclass
class TurnParams:
    """Radii of one smoothing round (they carry the margins; see :mod:`planner.tracks.smooth`)."""

    r_turn: float  # radius of task / start turns, and minimum radius of every turn
    r_safe: float  # radius of safety circles about zone points
    step: float  # arc step, rad
    inset: float = 0.0  # how far the spline runs inside its circles, relative to the radius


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


def stop_turns(
    stop: Stop, opt: Option, params: TurnParams, pre: float | None = None
) -> tuple[Turn | None, Turn | None]:
    """Turn into and out of ``stop`` for option ``opt``, tangent to its straight's ends: the
    run-in ``pre`` (default ``stop.pre``) before it and ``stop.post`` after it."""
    if opt.heading is None:
        return None, None
    h = np.asarray(opt.heading)
    left = np.array([-h[1], h[0]])
    r = params.r_turn
    t_in = t_out = None
    if opt.side_in:
        back = stop.pre if pre is None else pre
        ctr = stop.xy - back * h + opt.side_in * r * left
        t_in = Turn(float(ctr[0]), float(ctr[1]), r, opt.side_in, "task_in")
    if opt.side_out:
        ctr = stop.xy + stop.post * h + opt.side_out * r * left
        t_out = Turn(float(ctr[0]), float(ctr[1]), r, opt.side_out, "task_out")
    return t_in, t_out


def _sides(a: np.ndarray, b: np.ndarray) -> tuple[int, ...]:
    """The side of a turn from direction a to b; both when they are within 3 deg."""
    c, d = cross(a, b), float(a @ b)
    if abs(math.atan2(c, d)) < math.radians(3.0):
        return (1, -1)
    return (1,) if c > 0 else (-1,)


def task_options(d_in: np.ndarray, d_out: np.ndarray, extended: bool) -> list[Option]:
    """Ways through a task where the route turns from d_in to d_out.

    Headings: the bisector, and for sharper turns the bisector rotated by 1/6 and 1/3 of
    the turn either way (the shortest path through a point is not always symmetric about
    it), plus both perpendiculars for turns above 90 deg (loops either way). The bisector
    gets every combination of turn sides, the others the sides that fit them (both when
    within 3 deg of the route). Extended: more headings, every side combination.
    """
    turn = math.acos(max(-1.0, min(1.0, float(d_in @ d_out))))
    sign = 1.0 if cross(d_in, d_out) >= 0 else -1.0
    base = math.atan2(d_in[1], d_in[0]) + sign * turn / 2  # the bisector
    offsets = [0.0]
    if turn > math.radians(40.0):
        offsets += [f * turn for f in (-1 / 3, -1 / 6, 1 / 6, 1 / 3)]
    heads = [base + o for o in offsets]
    if turn > math.radians(90.0):
        perp = math.atan2(d_in[1], d_in[0]) + math.pi / 2
        heads += [perp, perp + math.pi]
    if extended:
        heads += [math.atan2(d_in[1], d_in[0]), math.atan2(d_out[1], d_out[0])]
        heads += [base + math.radians(o) for o in (-45.0, 45.0, 180.0)]
    options = []
    for i, a in enumerate(heads):
        h = np.array([math.cos(a), math.sin(a)])
        every = extended or i == 0  # the bisector: every side combination (S-bends too)
        sides_in = (1, -1) if every else _sides(d_in, h)
        sides_out = (1, -1) if every else _sides(h, d_out)
        options += [Option(tuple(h), si, so) for si in sides_in for so in sides_out]
    return options
