"""The fixed inputs of one smoothing (:class:`Smoothing`) and the state its check-and-fix
rounds accumulate (:class:`Rounds`: the stops' options and bans, the wraps, the margins, the
notes), with the bounds that end the rounds."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely

from planner.errors import PlanningError
from planner.tracks.arcs import Piece, unit
from planner.tracks.turns import Option, Stop, TurnParams

#: Largest angle between consecutive control points on an arc.
ARC_STEP_DEG = 5.0
#: Turns are planned this much wider than r_min (relative): the spline's curvature stays
#: below 1 / r_min with room to spare, and a vehicle flying the waypoints keeps some turn rate
#: to correct tracking errors (with none, any lag on a tightest turn drifts outwards).
TURN_MARGIN = 0.05
#: Samples per curved span of the spline (straight spans need only their ends).
SAMPLES_PER_SPAN = 12
#: Check-and-fix rounds before giving up.
MAX_FIXES = 40
#: Leg chains evaluated (over all rounds) before giving up: bounds the time of hopeless cases
#: (about a second) deterministically.
MAX_CHAINS = 5_000

#: A route vertex: the point, the route's direction into it and out of it.
Vertex = tuple[np.ndarray, np.ndarray, np.ndarray]
#: A wrap on a leg: distance along the leg, zone point, push direction, side.
Wrap = tuple[float, np.ndarray, np.ndarray, int]
#: A cached leg chain: its length and pieces (None: infeasible).
Chain = tuple[float, list[Piece]] | None


class TrackError(PlanningError):
    """A vehicle's route cannot be smoothed into a track that meets every constraint."""


@dataclass(frozen=True)
class Failure:
    """Why no track was built (the message names the vehicle, the place and why)."""

    message: str


@dataclass(frozen=True, eq=False)
class Smoothing:
    """The fixed inputs of one vehicle's smoothing (one build): its legs, radii and zones."""

    vehicle_id: str
    r_min: float
    r_plan: float  # planned radius of stop turns (>= r_min (1 + TURN_MARGIN)); see turns
    safety: float
    zones: list[shapely.Polygon]
    union: shapely.Geometry | None
    legs: list[np.ndarray]
    n_tasks: int
    start_heading: np.ndarray | None
    obstacle_vertices: list[list[Vertex]]  # each leg's zone-vertex turns (its first slots)


@dataclass(eq=False)
class Rounds:
    """What the check-and-fix rounds of one smoothing accumulate: the stops (their options,
    bans, headings tried, run-in scales), the wraps per leg, the margins the fixes grow, the
    notes, the effort spent, and caches of what comes back unchanged every round."""

    stops: list[Stop]
    wraps: list[list[Wrap]]
    clear_margin: float
    last_x: np.ndarray  # where the last violation was
    notes: list[str] = field(default_factory=list)
    curv_margin: float = 0.0  # extra on the planned radius, grown by curvature fixes
    effort: int = 0  # chains evaluated, bounded by MAX_CHAINS
    out_of_effort: bool = False
    near: dict[tuple[float, float], np.ndarray | None] = field(default_factory=dict)
    chains: dict[tuple, Chain] = field(default_factory=dict)
    pres: dict[tuple, float] = field(default_factory=dict)  # run-in per (stop, option, ...)


def leg_points(leg: object) -> np.ndarray:
    """The leg's polyline (array or Route) as (k, 2) floats without repeated points."""
    pts = np.asarray(getattr(leg, "points", leg), dtype=float).reshape(-1, 2)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-9 * max(1.0, float(np.abs(pts).max()))
    return pts[keep]


def smoothing(
    legs: list[np.ndarray],
    vehicle_id: str,
    r_min: float,
    safety: float,
    zones: list[shapely.Polygon],
    start_heading: tuple[float, float] | None,
    return_home: bool,
    turn_radius: float | None = None,
) -> Smoothing:
    """The fixed inputs of smoothing ``legs`` (the flown legs) with these radii."""
    return Smoothing(
        vehicle_id=vehicle_id,
        r_min=r_min,
        r_plan=max(turn_radius or 0.0, r_min * (1.0 + TURN_MARGIN)),
        safety=safety,
        zones=zones,
        union=shapely.union_all(zones) if zones else None,
        legs=legs,
        n_tasks=len(legs) - (1 if return_home else 0),
        start_heading=None if start_heading is None else unit(np.array(start_heading)),
        obstacle_vertices=[_vertices(leg) for leg in legs],
    )


def first_round(
    inp: Smoothing,
    return_home: bool,
    task_ids: Sequence[str] | None,
    run_in: Callable[[float], float] | None = None,
    run_in_scale: Sequence[float] | None = None,
) -> Rounds:
    """The state before the first round: the stops, no wraps, no margins grown."""
    stops = _stops(inp.legs, return_home, task_ids, run_in, run_in_scale)
    wraps: list[list[Wrap]] = [[] for _ in inp.legs]
    return Rounds(stops, wraps, clear_margin=1e-4 * inp.safety + 0.01, last_x=stops[0].xy)


def _vertices(leg: np.ndarray) -> list[Vertex]:
    out = []
    for i in range(1, len(leg) - 1):
        d_in, d_out = unit(leg[i] - leg[i - 1]), unit(leg[i + 1] - leg[i])
        out.append((leg[i], d_in, d_out))
    return out


def _stops(
    legs: list[np.ndarray],
    return_home: bool,
    task_ids: Sequence[str] | None,
    run_in: Callable[[float], float] | None,
    run_in_scale: Sequence[float] | None,
) -> list[Stop]:
    """The points the track passes exactly: the start, each task (with its run-in and scale),
    the end (the last task, or home)."""
    n_tasks = len(legs) - (1 if return_home else 0)
    ids = list(task_ids) if task_ids is not None else [f"#{m + 1}" for m in range(n_tasks)]
    stops = [Stop(legs[0][0].copy(), "start", "its start")]
    for m, leg in enumerate(legs):
        last = m == len(legs) - 1
        if last and return_home:
            stops.append(Stop(leg[-1].copy(), "end", "home"))
        else:
            kind = "end" if last else "task"
            stops.append(Stop(leg[-1].copy(), kind, f"task {ids[m]}"))
    if run_in is not None:
        for m, stop in enumerate(stops[1 : 1 + n_tasks]):
            stop.run_in = run_in
            if run_in_scale is not None:
                stop.run_in_scale = float(run_in_scale[m])
    return stops


def turn_params(inp: Smoothing, st: Rounds) -> TurnParams:
    """This round's radii: the planned and safety radii with the margins the fixes grew."""
    step = math.radians(ARC_STEP_DEG)
    # The spline runs inside a circle through its control points by at most about
    # (1 - cos step) / 3 of the radius (a hair more between knots, hence 1.01).
    inset = 1.01 * (1.0 - math.cos(step)) / 3.0
    r_turn = inp.r_plan * (1.0 + st.curv_margin) / (1.0 - inset)
    r_safe = (inp.safety + st.clear_margin) / (1.0 - inset)
    return TurnParams(r_turn, r_safe, step, inset)


def directions(inp: Smoothing, k: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Route direction arriving at stop k and leaving it."""
    d_in = d_out = None
    if k > 0:
        leg = inp.legs[k - 1]
        d_in = unit(leg[-1] - leg[-2]) if len(leg) > 1 else None
    if k < len(inp.legs):
        leg = inp.legs[k]
        d_out = unit(leg[1] - leg[0]) if len(leg) > 1 else None
    return d_in, d_out


def turn_in(inp: Smoothing, k: int, opt: Option) -> float:
    """The turn before stop k with option ``opt`` (rad): from the route's arrival
    direction to the option's heading; a free end: pi (its turn is not known)."""
    d_in, _ = directions(inp, k)
    if opt.heading is None or d_in is None:
        return math.pi
    cos = float(d_in @ np.asarray(opt.heading))
    return math.acos(max(-1.0, min(1.0, cos)))
