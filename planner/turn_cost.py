"""Turn-aware route lengths: what flying a route costs beyond its shortest-path legs.

The path predictor's legs are polylines with corners; a fixed-wing vehicle flies them with
turns of a planned radius r and a straight through each task (:mod:`planner.smooth`). Where
the route turns by an angle, the flown track is longer than the polyline. This module models
that extra length so that the assignment optimises, and "predicted" reports, what is flown.

**Model (far-leg Dubins terms).** A vehicle that flies straight along direction a, turns by
theta on a circle of radius r onto heading h and then flies a straight of length s to a point
V is longer than the straight line to V, in the limit of a long leg, by

    side(theta, s) = r (theta - sin theta) + s (1 - cos theta)                   (1)

(the arc r theta against its chord's projection r sin theta, and the straight s against its
projection s cos theta). Through a task where the route turns by delta (the angle between
the arriving leg's last segment and the departing leg's first segment), the track turns by
theta_in before the task and theta_out = delta - theta_in after it; its extra length is

    side(theta_in, s_in) + side(theta_out, s_out), minimised over theta_in,       (2)

the first term flown on the arriving leg, the second on the departing one. At the start the
vehicle flies its straight along its heading and turns by theta (the heading against the
first leg): ``side(theta, s_start)``, which holds up to theta = pi. A free end (the last task
with no leg after it, or home) adds nothing. Terms (1)-(2) are exact for long legs and
ignore the interaction of turns closer than a few r; the model is validated
against the smoothed tracks in ``benchmarks/turn_costs.py``.

**Geometry.** :func:`track_geometry` gives r, s_in(theta), s_out(theta) and s_start for a
vehicle: the one place that says what the track construction does.

:class:`TurnModel` holds, for a problem, the direction of every leg's first and last segment
and the per-vehicle tables of (2); :meth:`TurnModel.leg_extras` adds (1)-(2) to routes, many
at once. The extra is never negative, so a turn-aware length is never below the shortest path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

#: Points of the tables of (2) over delta in [0, pi] (and of the start term over theta).
GRID = 721
#: Fractions of delta tried as theta_in when minimising (2).
SPLITS = 101


@dataclass(frozen=True)
class TrackGeometry:
    """How a vehicle's track turns: radius, and the straights before / after a task and at the
    start. ``run_in(theta)`` / ``run_out(theta)`` take the turn just before / after the task's
    straight (rad, arrays) and return its length (m)."""

    radius: float
    run_in: Callable[[np.ndarray], np.ndarray]
    run_out: Callable[[np.ndarray], np.ndarray]
    start_straight: float


def track_geometry(vehicle) -> TrackGeometry:
    """The geometry :mod:`planner.smooth` builds ``vehicle``'s track with, as the pipeline
    asks for it (:func:`planner.turns.planned_radius` and :func:`planner.turns.run_in_length`).

    Stop turns have radius ``r_plan / (1 - inset)`` (``_Smoother._params``: the spline runs
    inside its circles by ``inset``); each task is entered on a straight of
    ``max(c, run_in_length(turn))`` (``_Smoother._pre``) and left on one of c, the start is
    left on one of c along the heading, with ``c = 2 r sin(step / 2)`` (``_Smoother._solve``).
    Not modelled: a run-in shortened to half the distance from the previous stop, or for want
    of room between zones.
    """
    from planner.smooth import ARC_STEP_DEG, TURN_MARGIN
    from planner.turns import planned_radius, run_in_length

    step = math.radians(ARC_STEP_DEG)
    inset = 1.01 * (1.0 - math.cos(step)) / 3.0
    r_plan = max(planned_radius(vehicle), vehicle.r_min * (1.0 + TURN_MARGIN))
    radius = r_plan / (1.0 - inset)
    c = radius * 2.0 * math.sin(step / 2.0)
    # run_in_length is a scalar function: sample it once, finely (0.09 deg), and interpolate
    grid = np.linspace(0.0, math.pi, 2001)
    runs = np.array([max(c, run_in_length(vehicle, float(a))) for a in grid])

    def run(theta: np.ndarray) -> np.ndarray:
        return np.interp(theta, grid, runs)

    def run_out(theta: np.ndarray) -> np.ndarray:
        return np.full(np.shape(theta), c)

    return TrackGeometry(radius, run, run_out, c)


def side_extra(theta: np.ndarray, radius: float, straight: np.ndarray) -> np.ndarray:
    """Eq. (1): extra length of turning by ``theta`` then flying ``straight`` to the point."""
    theta = np.asarray(theta, dtype=float)
    return radius * (theta - np.sin(theta)) + straight * (1.0 - np.cos(theta))


def stop_tables(geometry: TrackGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2) on the grid of delta: (extra on the arriving leg, extra on the departing leg)."""
    delta = np.linspace(0.0, math.pi, GRID)[:, None]
    theta_in = delta * np.linspace(0.0, 1.0, SPLITS)[None, :]
    theta_out = delta - theta_in
    e_in = side_extra(theta_in, geometry.radius, geometry.run_in(theta_in))
    e_out = side_extra(theta_out, geometry.radius, geometry.run_out(theta_out))
    # ties (a symmetric geometry) go to the split nearest the bisector: the middle column first
    order = np.argsort(np.abs(np.arange(SPLITS) - (SPLITS - 1) / 2), kind="stable")
    best = order[np.argmin((e_in + e_out)[:, order], axis=1)]
    rows = np.arange(GRID)
    return e_in[rows, best], e_out[rows, best]


def deflection(arr: np.ndarray, dep: np.ndarray) -> np.ndarray:
    """Angle in [0, pi] between headings ``arr`` and ``dep`` (rad); NaN where either is NaN."""
    d = np.asarray(dep, dtype=float) - np.asarray(arr, dtype=float)
    return np.abs((d + math.pi) % (2.0 * math.pi) - math.pi)


def _lookup(table: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``table`` (on the uniform grid over [0, pi]) at ``angle``; 0 at
    NaN (an undefined direction: a zero-length leg, or no leg at all)."""
    x = np.nan_to_num(np.asarray(angle, dtype=float), nan=0.0) * ((GRID - 1) / math.pi)
    x = np.clip(x, 0.0, GRID - 1.0)
    k = np.minimum(x.astype(np.intp), GRID - 2)
    frac = x - k
    out = table[k] * (1.0 - frac) + table[k + 1] * frac
    return np.where(np.isnan(angle), 0.0, out)


@dataclass(frozen=True, eq=False)
class TurnModel:
    """Leg end directions and per-vehicle turn tables of one problem (index order of
    :class:`planner.problem.Problem`). Angles are math headings (rad, atan2(dy, dx)); NaN where
    a leg has no direction (zero length, unreachable)."""

    start_dep: np.ndarray  # (N, M) heading leaving vehicle i's start towards task j
    start_arr: np.ndarray  # (N, M) heading arriving at task j from vehicle i's start
    task_dep: np.ndarray  # (M, M) heading leaving task j towards task k
    task_arr: np.ndarray  # (M, M) heading arriving at task k from task j
    home_dep: np.ndarray  # (M, N) heading leaving task j towards vehicle i's start
    start_cost: np.ndarray  # (N, M) the start term of vehicle i flying first to task j
    stop_in: np.ndarray  # (N, GRID) eq. (2), share on the arriving leg
    stop_out: np.ndarray  # (N, GRID) eq. (2), share on the departing leg

    def check(self, n: int, m: int) -> str | None:
        """Why the arrays do not fit n vehicles and m tasks, or None."""
        shapes = {
            "start_dep": (n, m),
            "start_arr": (n, m),
            "task_dep": (m, m),
            "task_arr": (m, m),
            "home_dep": (m, n),
            "start_cost": (n, m),
            "stop_in": (n, GRID),
            "stop_out": (n, GRID),
        }
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                return f"TurnModel.{name} has shape {np.shape(getattr(self, name))}, not {shape}"
        return None

    def restrict(self, v: np.ndarray, t: np.ndarray) -> TurnModel:
        """The model of a sub-problem (see :meth:`planner.problem.Problem.restrict`)."""
        return TurnModel(
            start_dep=self.start_dep[np.ix_(v, t)],
            start_arr=self.start_arr[np.ix_(v, t)],
            task_dep=self.task_dep[np.ix_(t, t)],
            task_arr=self.task_arr[np.ix_(t, t)],
            home_dep=self.home_dep[np.ix_(t, v)],
            start_cost=self.start_cost[np.ix_(v, t)],
            stop_in=self.stop_in[v],
            stop_out=self.stop_out[v],
        )

    def stop(self, i: int, arr: np.ndarray, dep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (2) for vehicle i through tasks arrived at heading ``arr``, left at ``dep``:
        (extra on the arriving leg, extra on the departing leg); 0 where ``dep`` is NaN (no
        leg after it: a free end)."""
        delta = deflection(arr, dep)
        return _lookup(self.stop_in[i], delta), _lookup(self.stop_out[i], delta)

    def leg_angles(self, i: int, orders: np.ndarray, home: bool) -> tuple[np.ndarray, np.ndarray]:
        """(dep, arr) headings of every leg of each row of ``orders`` (C, L): legs start->j_1,
        ..., j_{L-1}->j_L and, with ``home``, j_L->start (whose arrival is NaN: free)."""
        orders = np.asarray(orders, dtype=np.intp)
        dep = np.concatenate(
            (self.start_dep[i, orders[:, :1]], self.task_dep[orders[:, :-1], orders[:, 1:]]),
            axis=1,
        )
        arr = np.concatenate(
            (self.start_arr[i, orders[:, :1]], self.task_arr[orders[:, :-1], orders[:, 1:]]),
            axis=1,
        )
        if home:
            dep = np.concatenate((dep, self.home_dep[orders[:, -1:], i]), axis=1)
            arr = np.concatenate((arr, np.full((len(orders), 1), np.nan)), axis=1)
        return dep, arr

    def route_terms(self, i: int, orders: np.ndarray, home: bool) -> RouteTurns:
        """Eq. (1)-(2) along each row of ``orders`` (C, L), L >= 1 (see :class:`RouteTurns`)."""
        orders = np.asarray(orders, dtype=np.intp)
        c, n = orders.shape
        dep, arr = self.leg_angles(i, orders, home)
        dep_next = dep[:, 1:] if home else np.concatenate((dep[:, 1:], np.full((c, 1), np.nan)), 1)
        e_in, e_out = self.stop(i, arr[:, :n], dep_next)
        e_start = self.start_cost[i, orders[:, 0]]
        extras = np.zeros(dep.shape)
        extras[:, :n] += e_in
        extras[:, 1:] += e_out[:, : dep.shape[1] - 1]
        extras[:, 0] += e_start
        return RouteTurns(extras, arr[:, :n], dep_next, e_in, e_out, e_start)


@dataclass(frozen=True, eq=False)
class RouteTurns:
    """The turn terms along routes (C rows of L tasks): what the heuristics cache per route."""

    extras: np.ndarray  # (C, L or L + 1) extra length of each leg (the leg home last)
    arr: np.ndarray  # (C, L) heading arriving at each task
    dep_next: np.ndarray  # (C, L) heading leaving each task (NaN: no leg after it)
    e_in: np.ndarray  # (C, L) eq. (2) share flown before each task
    e_out: np.ndarray  # (C, L) eq. (2) share flown after each task
    e_start: np.ndarray  # (C,) the start term


def _geometries(vehicles: Sequence) -> tuple[list[TrackGeometry], np.ndarray, np.ndarray]:
    """Each vehicle's geometry and tables of eq. (2), computed once per kind of vehicle."""
    cache: dict[tuple, tuple[TrackGeometry, np.ndarray, np.ndarray]] = {}
    out = []
    for v in vehicles:
        key = (v.speed, v.max_turn_rate, repr(getattr(v, "guidance", None)))
        if key not in cache:
            g = track_geometry(v)
            cache[key] = (g, *stop_tables(g))
        out.append(cache[key])
    geometries = [g for g, _, _ in out]
    stop_in = np.array([a for _, a, _ in out]).reshape(-1, GRID)
    stop_out = np.array([b for _, _, b in out]).reshape(-1, GRID)
    return geometries, stop_in, stop_out


def dubins_to_point(x: np.ndarray, y: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Length of the shortest path of curvature <= 1 / radius from the origin, heading +x, to
    the point (x, y) with any final heading (arrays, broadcast): the shorter of the turn-then-
    straight paths (CS, either side) and the two-turn paths (CC, either order) that reach
    points inside a turning circle (Bui, Boissonnat, Soueres and Laumond 1994)."""
    x, y, r = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, radius)))
    best = np.full(x.shape, np.inf)
    two_pi = 2.0 * math.pi
    for sign in (1.0, -1.0):  # left first, then the mirror image (right first)
        ys = sign * y
        # CS: turn on the circle centred (0, r) by alpha, then the tangent straight of length L
        rho2 = x**2 + (ys - r) ** 2
        with np.errstate(invalid="ignore"):
            straight = np.sqrt(rho2 - r**2)
        alpha = np.mod(np.arctan2(ys - r, x) + np.arctan2(r, straight), two_pi)
        cs = np.where(rho2 >= r**2, r * alpha + straight, np.inf)
        best = np.minimum(best, np.nan_to_num(cs, nan=np.inf))
        # CC: turn the other way (centre (0, -r)), then this way on a circle of centre c2 with
        # |c2 - (0, -r)| = 2 r and |c2 - p| = r
        dx, dy = x, ys + r  # p relative to the first centre
        dist = np.hypot(dx, dy)
        ok = (dist >= r) & (dist <= 3.0 * r) & (dist > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            a = (4.0 * r**2 - r**2 + dist**2) / (2.0 * dist)  # along the centre line
            h = np.sqrt(np.maximum(4.0 * r**2 - a**2, 0.0))
            ux, uy = dx / dist, dy / dist
        for s2 in (1.0, -1.0):
            cx = a * ux - s2 * h * uy
            cy = a * uy + s2 * h * ux  # c2 relative to the first centre
            qx, qy = cx / 2.0, cy / 2.0  # the tangency point
            beta = np.mod(math.pi / 2 - np.arctan2(qy, qx), two_pi)  # clockwise from (0, r)
            gamma = np.mod(np.arctan2(dy - cy, dx - cx) - np.arctan2(qy - cy, qx - cx), two_pi)
            cc = np.where(ok, r * (beta + gamma), np.inf)
            best = np.minimum(best, np.nan_to_num(cc, nan=np.inf))
    return best


def start_costs(
    starts: np.ndarray,
    headings: np.ndarray,
    geometries: Sequence[TrackGeometry],
    tasks: np.ndarray,
    first_dep: np.ndarray,
    first_direct: np.ndarray,
) -> np.ndarray:
    """The start term (N, M) of each vehicle flying first to each task.

    The vehicle flies its straight along its heading, then the shortest curvature-bounded path
    (:func:`dubins_to_point`) to the task when the leg is a straight line, or eq. (1) against
    the leg's first segment (``first_dep``) when the leg bends round a zone. 0 without a
    heading.
    """
    n, m = len(starts), len(tasks)
    out = np.zeros((n, m))
    for i in range(n):
        if not np.isfinite(headings[i]):
            continue
        g = geometries[i]
        h = np.array([math.cos(headings[i]), math.sin(headings[i])])
        s = g.start_straight
        rel = tasks - (starts[i] + s * h)
        x, y = rel @ h, rel @ np.array([-h[1], h[0]])
        direct = s + dubins_to_point(x, y, g.radius) - np.hypot(*(tasks - starts[i]).T)
        theta = deflection(headings[i], first_dep[i])
        far = side_extra(theta, g.radius, np.full(m, s))
        out[i] = np.where(first_direct[i], direct, np.nan_to_num(far, nan=0.0))
    return np.maximum(out, 0.0)


def scenario_turns(scenario, matrix) -> TurnModel:
    """The turn model of ``scenario`` with cost matrix ``matrix`` (a
    :class:`planner.paths.CostMatrix` over ``scenario.points``: starts, then tasks)."""
    n = len(scenario.vehicles)
    dep, arr = matrix.end_directions()
    heading = np.array(
        [
            math.atan2(h[1], h[0]) if (h := v.heading_vector) is not None else np.nan
            for v in scenario.vehicles
        ],
        dtype=float,
    ).reshape(n)
    geometries, stop_in, stop_out = _geometries(scenario.vehicles)
    points = np.asarray(scenario.points, dtype=float).reshape(-1, 2)
    start = start_costs(
        points[:n], heading, geometries, points[n:], dep[:n, n:], matrix.direct[:n, n:]
    )
    return TurnModel(
        start_dep=dep[:n, n:].copy(),
        start_arr=arr[:n, n:].copy(),
        task_dep=dep[n:, n:].copy(),
        task_arr=arr[n:, n:].copy(),
        home_dep=dep[n:, :n].copy(),
        start_cost=start,
        stop_in=stop_in,
        stop_out=stop_out,
    )
