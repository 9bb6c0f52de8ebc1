"""Turn-aware route lengths: what flying a route costs beyond its shortest-path legs.

The path predictor's legs are polylines with corners; a fixed-wing vehicle flies them with
turns of a planned radius r, a straight run-in into each task and a short straight out of it
(:mod:`planner.tracks.smooth`, geometry from :mod:`planner.tracks.turns`). Where the route
turns, the flown track is longer than the polyline; where two stops are close, it may have
to loop. This module models that, so that the assignment optimises, and "predicted" reports,
what is flown.

**Headings through the stops.** A vehicle that flies straight along direction a, turns by
theta on a circle of radius r onto heading h and then flies a straight of length s to a point
V is longer than the straight line to V, in the limit of a long leg, by

    side(theta, s) = r (theta - sin theta) + s (1 - cos theta)                   (1)

(the arc r theta against its chord's projection r sin theta, the straight s against its
projection s cos theta). Through a task where the route turns by delta (between the arriving
leg's last segment and the departing leg's first segment), the track turns by theta_in
before the task and delta - theta_in after it; theta_in minimises

    side(theta_in, s_in(theta_in)) + side(delta - theta_in, s_out)                (2)

and gives the task's heading. The start's heading is the vehicle's (free when it has none);
a free end (the last task with no leg after it, and home) takes any heading.

**Legs.** A straight leg (one segment) between two stops with headings h_a and h_b is flown
as: the straight out of the first stop, the shortest turn-straight-turn path (Dubins CSC,
:func:`dubins_csc`; to a free end :func:`dubins_to_point`) to the start of the second stop's
run-in, and the run-in. That is the tracks' own construction, and it shows the loops close
stops force. A leg that bends round zones is its shortest path plus eq. (1) at each end. A
leg's flown length is never below its shortest path.

:class:`TurnModel` holds, for a problem, the direction of every leg's first and last segment,
which legs are straight, and the per-vehicle geometry; :meth:`TurnModel.route_terms` gives the
flown legs of many routes at once, :meth:`TurnModel.legs` those of any legs given their end
headings (what the insertion heuristics need for the few legs a move changes). The model is
measured against the smoothed tracks in ``benchmarks/turn_costs.py``.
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
    """The geometry :mod:`planner.tracks.smooth` builds ``vehicle``'s track with, as the
    pipeline asks for it (:func:`planner.tracks.turns.planned_radius` and
    :func:`planner.tracks.turns.run_in_length`).

    Stop turns have radius ``r_plan / (1 - inset)`` (``smooth.state.turn_params``: the spline
    runs inside its circles by ``inset``); each task is entered on a straight of
    ``max(c, run_in_length(turn))`` (``smooth.stops.stop_run_in``) and left on one of c, the
    start is left on one of c along the heading, with ``c = 2 r sin(step / 2)``
    (``smooth.stops.size_stops``).
    Not modelled: a run-in shortened to half the distance from the previous stop, or for want
    of room between zones.
    """
    from planner.tracks.smooth import ARC_STEP_DEG, TURN_MARGIN
    from planner.tracks.turns import planned_radius, run_in_length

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


def stop_tables(geometry: TrackGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (2) on the grid of delta: (extra on the arriving leg, extra on the departing leg,
    the turn theta_in before the task) at the best split."""
    delta = np.linspace(0.0, math.pi, GRID)[:, None]
    theta_in = delta * np.linspace(0.0, 1.0, SPLITS)[None, :]
    theta_out = delta - theta_in
    e_in = side_extra(theta_in, geometry.radius, geometry.run_in(theta_in))
    e_out = side_extra(theta_out, geometry.radius, geometry.run_out(theta_out))
    # ties (a symmetric geometry) go to the split nearest the bisector: the middle column first
    order = np.argsort(np.abs(np.arange(SPLITS) - (SPLITS - 1) / 2), kind="stable")
    best = order[np.argmin((e_in + e_out)[:, order], axis=1)]
    rows = np.arange(GRID)
    return e_in[rows, best], e_out[rows, best], theta_in[rows, best]


def deflection(arr: np.ndarray, dep: np.ndarray) -> np.ndarray:
    """Angle in [0, pi] between headings ``arr`` and ``dep`` (rad); NaN where either is NaN."""
    return np.abs(_signed(arr, dep))


def _signed(arr: np.ndarray, dep: np.ndarray) -> np.ndarray:
    """The turn from heading ``arr`` to ``dep`` in [-pi, pi) (> 0: left)."""
    d = np.asarray(dep, dtype=float) - np.asarray(arr, dtype=float)
    return (d + math.pi) % (2.0 * math.pi) - math.pi


def _lookup(table: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``table`` (on the uniform grid over [0, pi]) at ``angle``;
    ``table[0]`` at NaN (an undefined direction: a zero-length leg, or no leg at all)."""
    x = np.clip(np.fmax(angle, 0.0) * ((GRID - 1) / math.pi), 0.0, GRID - 1.0)  # NaN -> 0
    k = np.minimum(x.astype(np.intp), GRID - 2)
    frac = x - k
    return table[k] * (1.0 - frac) + table[k + 1] * frac


#: Straight legs shorter than this many planned radii (plus the run-in) get the exact
#: turn-straight-turn length, longer ones eq. (1) at both ends. Eq. (1) converges slowly (its
#: error falls like 1 / length: at 5 r it misses up to 2 km on a leg, at 20 r up to 400 m),
#: so every straight leg gets the exact length.
SHORT_LEG_RADII = math.inf


@dataclass(frozen=True, eq=False)
class TurnModel:
    """Leg end directions and per-vehicle geometry of one problem (index order of
    :class:`.problem.Problem`). Angles are math headings (rad, atan2(dy, dx)); NaN where
    a leg has no direction (zero length, unreachable) or a vehicle no initial heading.

    A task's heading is its route turn split by eq. (2): ``arr + theta_in(delta)`` towards
    the departing leg (free, NaN, at a free end). A leg's length given the headings at its
    ends (:meth:`legs`): for a straight leg shorter than :data:`SHORT_LEG_RADII`, the straight
    out of the first stop, the shortest turn-straight-turn path (:func:`dubins_csc`; to a free
    end :func:`dubins_to_point`) and the run-in of the second; otherwise the leg's length plus
    eq. (1) at both ends."""

    start_dep: np.ndarray  # (N, M) heading leaving vehicle i's start towards task j
    start_arr: np.ndarray  # (N, M) heading arriving at task j from vehicle i's start
    task_dep: np.ndarray  # (M, M) heading leaving task j towards task k
    task_arr: np.ndarray  # (M, M) heading arriving at task k from task j
    home_dep: np.ndarray  # (M, N) heading leaving task j towards vehicle i's start
    start_direct: np.ndarray  # (N, M) bool: the leg is one straight segment
    task_direct: np.ndarray  # (M, M) bool
    home_direct: np.ndarray  # (M, N) bool
    heading: np.ndarray  # (N,) initial heading; NaN: free
    radius: np.ndarray  # (N,) planned turn radius
    straight: np.ndarray  # (N,) straight after the start and after each task (c)
    run_in: np.ndarray  # (N, GRID) straight before a task, over the turn just before it
    theta_in: np.ndarray  # (N, GRID) eq. (2): turn before the task, over the route's turn

    def check(self, n: int, m: int) -> str | None:
        """Why the arrays do not fit n vehicles and m tasks, or None."""
        shapes = {
            "start_dep": (n, m),
            "start_arr": (n, m),
            "task_dep": (m, m),
            "task_arr": (m, m),
            "home_dep": (m, n),
            "start_direct": (n, m),
            "task_direct": (m, m),
            "home_direct": (m, n),
            "heading": (n,),
            "radius": (n,),
            "straight": (n,),
            "run_in": (n, GRID),
            "theta_in": (n, GRID),
        }
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                return f"TurnModel.{name} has shape {np.shape(getattr(self, name))}, not {shape}"
        return None

    def restrict(self, v: np.ndarray, t: np.ndarray) -> TurnModel:
        """The model of a sub-problem (see :meth:`planner.assignment.problem.Problem.restrict`)."""
        vt, tt, tv = np.ix_(v, t), np.ix_(t, t), np.ix_(t, v)
        return TurnModel(
            start_dep=self.start_dep[vt],
            start_arr=self.start_arr[vt],
            task_dep=self.task_dep[tt],
            task_arr=self.task_arr[tt],
            home_dep=self.home_dep[tv],
            start_direct=self.start_direct[vt],
            task_direct=self.task_direct[tt],
            home_direct=self.home_direct[tv],
            heading=self.heading[v],
            radius=self.radius[v],
            straight=self.straight[v],
            run_in=self.run_in[v],
            theta_in=self.theta_in[v],
        )

    def task_heading(self, i: int, arr: np.ndarray, dep: np.ndarray) -> np.ndarray:
        """Vehicle i's heading through tasks arrived at ``arr`` and left at ``dep`` (NaN where
        ``dep`` is: a free end; ``dep`` where ``arr`` is NaN)."""
        turn = _signed(arr, dep)
        theta = _lookup(self.theta_in[i], np.abs(turn))
        h = np.asarray(arr, dtype=float) + np.sign(turn) * theta
        return np.where(np.isnan(arr), dep, h)

    def legs(
        self,
        i: int,
        d: np.ndarray,
        direct: np.ndarray,
        dep: np.ndarray,
        arr: np.ndarray,
        h_a: np.ndarray,
        h_b: np.ndarray,
    ) -> np.ndarray:
        """Flown length of legs of length ``d`` (``direct``: one straight segment) leaving at
        ``dep``, arriving at ``arr``, with heading ``h_a`` through the first stop and ``h_b``
        through the second (NaN: free). Never below ``d``."""
        d, direct, dep, arr, h_a, h_b = np.broadcast_arrays(d, direct, dep, arr, h_a, h_b)
        r, c = float(self.radius[i]), float(self.straight[i])
        free_a, free_b = np.isnan(h_a), np.isnan(h_b)
        post = np.where(free_a, 0.0, c)
        ha = np.where(free_a, dep, h_a)
        hb = np.where(free_b, arr, h_b)
        theta_out = np.fmax(deflection(ha, dep), 0.0)  # NaN (no direction): no turn
        theta_in = np.fmax(deflection(arr, hb), 0.0)
        # the run-in, at most half the leg (planner.tracks.smooth: half the distance between stops)
        pre = np.where(
            free_b, 0.0, np.maximum(c, np.minimum(_lookup(self.run_in[i], theta_in), d / 2))
        )
        out = d + side_extra(theta_out, r, post) + side_extra(theta_in, r, pre)
        short = direct & (d < SHORT_LEG_RADII * r + pre) & (d > 0) & np.isfinite(d)
        if short.any():
            k = np.flatnonzero(short.ravel())
            d_k, dep_k = d.ravel()[k], dep.ravel()[k]
            ha_k, hb_k = ha.ravel()[k], hb.ravel()[k]
            post_k, pre_k = post.ravel()[k], pre.ravel()[k]
            # from the end of the first stop's straight to the start of the run-in
            x = d_k * np.cos(dep_k) - post_k * np.cos(ha_k) - pre_k * np.cos(hb_k)
            y = d_k * np.sin(dep_k) - post_k * np.sin(ha_k) - pre_k * np.sin(hb_k)
            length = post_k + pre_k + dubins_csc(x, y, ha_k, hb_k, r)
            fb = free_b.ravel()[k]
            if fb.any():  # a free end: any final heading
                cos, sin = np.cos(ha_k[fb]), np.sin(ha_k[fb])
                xf = d_k[fb] * np.cos(dep_k[fb]) - post_k[fb] * cos
                yf = d_k[fb] * np.sin(dep_k[fb]) - post_k[fb] * sin
                length[fb] = post_k[fb] + dubins_to_point(
                    xf * cos + yf * sin, yf * cos - xf * sin, r
                )
            flat = out.ravel().copy()
            flat[k] = np.maximum(length, d_k)
            out = flat.reshape(out.shape)
        return np.where(d > 0, out, d)

    def leg_angles(self, i: int, orders: np.ndarray, home: bool):
        """(dep, arr, direct) of every leg of each row of ``orders`` (C, L): legs start->j_1,
        ..., j_{L-1}->j_L and, with ``home``, j_L->start (whose arrival is NaN: free)."""
        o = np.asarray(orders, dtype=np.intp)
        first, a, b = o[:, :1], o[:, :-1], o[:, 1:]
        dep = np.concatenate((self.start_dep[i, first], self.task_dep[a, b]), axis=1)
        arr = np.concatenate((self.start_arr[i, first], self.task_arr[a, b]), axis=1)
        direct = np.concatenate((self.start_direct[i, first], self.task_direct[a, b]), axis=1)
        if home:
            dep = np.concatenate((dep, self.home_dep[o[:, -1:], i]), axis=1)
            arr = np.concatenate((arr, np.full((len(o), 1), np.nan)), axis=1)
            direct = np.concatenate((direct, self.home_direct[o[:, -1:], i]), axis=1)
        return dep, arr, direct

    def route_terms(self, i: int, orders: np.ndarray, base: np.ndarray, home: bool) -> RouteTurns:
        """The flown legs of each row of ``orders`` (C, L >= 1) whose legs have lengths
        ``base`` (C, L or L + 1 with the leg home), and what the heuristics cache."""
        orders = np.asarray(orders, dtype=np.intp)
        c, n = orders.shape
        dep, arr, direct = self.leg_angles(i, orders, home)
        nan = np.full((c, 1), np.nan)
        dep_next = dep[:, 1:] if home else np.concatenate((dep[:, 1:], nan), axis=1)
        h = self.task_heading(i, arr[:, :n], dep_next)
        h_a = np.concatenate((np.full((c, 1), self.heading[i]), h[:, : dep.shape[1] - 1]), axis=1)
        h_b = h if not home else np.concatenate((h, nan), axis=1)
        legs = self.legs(i, base, direct, dep, arr, h_a, h_b)
        return RouteTurns(legs, dep, arr, direct, h)


@dataclass(frozen=True, eq=False)
class RouteTurns:
    """The turn terms along routes (C rows of L tasks): what the heuristics cache per route."""

    legs: np.ndarray  # (C, L or L + 1) flown length of each leg (the leg home last)
    dep: np.ndarray  # (C, L or L + 1) heading leaving along each leg
    arr: np.ndarray  # (C, L or L + 1) heading arriving along each leg (NaN: home)
    direct: np.ndarray  # (C, L or L + 1) bool: the leg is one straight segment
    heading: np.ndarray  # (C, L) heading through each task (NaN: a free end)


def _geometries(vehicles: Sequence) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per vehicle: radius, straight c, run-in and theta_in tables (once per kind of vehicle)."""
    cache: dict[tuple, tuple] = {}
    rows = []
    theta = np.linspace(0.0, math.pi, GRID)
    for v in vehicles:
        key = (v.speed, v.max_turn_rate, repr(getattr(v, "guidance", None)))
        if key not in cache:
            g = track_geometry(v)
            cache[key] = (g.radius, g.start_straight, g.run_in(theta), stop_tables(g)[2])
        rows.append(cache[key])
    n = len(rows)
    return (
        np.array([r[0] for r in rows], dtype=float).reshape(n),
        np.array([r[1] for r in rows], dtype=float).reshape(n),
        np.array([r[2] for r in rows], dtype=float).reshape(n, GRID),
        np.array([r[3] for r in rows], dtype=float).reshape(n, GRID),
    )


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


def scenario_turns(scenario, matrix) -> TurnModel:
    """The turn model of ``scenario`` with cost matrix ``matrix`` (a
    :class:`planner.paths.CostMatrix` over ``scenario.points``: starts, then tasks)."""
    n = len(scenario.vehicles)
    dep, arr = matrix.end_directions()
    direct = matrix.direct
    heading = np.array(
        [
            math.atan2(h[1], h[0]) if (h := v.heading_vector) is not None else np.nan
            for v in scenario.vehicles
        ],
        dtype=float,
    ).reshape(n)
    radius, straight, run_in, theta_in = _geometries(scenario.vehicles)
    return TurnModel(
        start_dep=dep[:n, n:].copy(),
        start_arr=arr[:n, n:].copy(),
        task_dep=dep[n:, n:].copy(),
        task_arr=arr[n:, n:].copy(),
        home_dep=dep[n:, :n].copy(),
        start_direct=direct[:n, n:].copy(),
        task_direct=direct[n:, n:].copy(),
        home_direct=direct[n:, :n].copy(),
        heading=heading,
        radius=radius,
        straight=straight,
        run_in=run_in,
        theta_in=theta_in,
    )


def _mod2pi(a: np.ndarray) -> np.ndarray:
    return np.mod(a, 2.0 * math.pi)


def dubins_csc(
    dx: np.ndarray, dy: np.ndarray, h_a: np.ndarray, h_b: np.ndarray, radius: float
) -> np.ndarray:
    """Length of the shortest turn-straight-turn path (Dubins' LSL, RSR, LSR, RSL) of radius
    ``radius`` from the origin, heading ``h_a``, to (dx, dy), heading ``h_b`` (rad, arrays,
    broadcast). These are the paths :mod:`planner.tracks.smooth` joins its circles with (Shkel and
    Lumelsky 2001, normalised form)."""
    dx, dy, h_a, h_b = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (dx, dy, h_a, h_b))
    )
    d = np.hypot(dx, dy) / radius
    theta = np.arctan2(dy, dx)
    a, b = _mod2pi(h_a - theta), _mod2pi(h_b - theta)
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    cab = np.cos(a - b)
    best = np.full(d.shape, np.inf)
    with np.errstate(invalid="ignore"):
        # LSL
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
        tmp = np.arctan2(cb - ca, d + sa - sb)
        length = _mod2pi(tmp - a) + np.sqrt(p2) + _mod2pi(b - tmp)
        best = np.minimum(best, np.where(p2 >= 0, length, np.inf))
        # RSR
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
        tmp = np.arctan2(ca - cb, d - sa + sb)
        length = _mod2pi(a - tmp) + np.sqrt(p2) + _mod2pi(tmp - b)
        best = np.minimum(best, np.where(p2 >= 0, length, np.inf))
        # LSR
        p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
        p = np.sqrt(p2)
        tmp = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
        length = _mod2pi(tmp - a) + p + _mod2pi(tmp - b)
        best = np.minimum(best, np.where(p2 >= 0, length, np.inf))
        # RSL
        p2 = d * d - 2.0 + 2.0 * cab - 2.0 * d * (sa + sb)
        p = np.sqrt(p2)
        tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        length = _mod2pi(a - tmp) + p + _mod2pi(b - tmp)
        best = np.minimum(best, np.where(p2 >= 0, length, np.inf))
    return best * radius
