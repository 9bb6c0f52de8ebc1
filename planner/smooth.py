"""Flyable tracks: the paper's B-spline smoothing (section 4), with its constraints guaranteed.

The paper builds the control points of a cubic B-spline from the predicted route: around each
turning vertex B it draws the safety circle of radius R_s, takes the tangents from the
neighbours A and C to that circle (they meet at B'), and adds collinear "extension points" so
the curve passes through the start, the tasks and the end (along the tangent at the start and
end, perpendicular to BB' at a vertex): {A1, A, A2, B1, B', B2, C1, C, C2}. That alone bounds
neither the curvature (a reversal at a task, tasks closer than 2 r_min, r_min > R_s, a start
heading away from the route) nor the clearance (a spline cuts inside its control polygon). So
we build the same kind of path, lines tangent to circles, in a form whose curvature and
clearance we control, turn it into control points, and check the spline itself:

1. **Turns.** The route's turning vertices lie on the zones grown by R_s; consecutive ones
   around the same raw zone point P (the bevels of one grown corner) make one turn, flown on
   the paper's safety circle about P: radius R_s' = R_s plus the spline's inset (see 4). When
   r_min' (r_min + ``TURN_MARGIN``) exceeds R_s', the circle gets radius r_min' and its centre
   is pushed into the zone so it still contains the safety circle of P. Each task (and the
   start, along the vehicle heading) becomes a short straight of half-length c through it,
   between a turn of radius r_min' *into* it and one *out of* it (left or right each).
2. **Tangents** (:mod:`planner.arcs`). Consecutive circles are joined by the tangent line that
   fits both turning directions (Dubins' LSL / RSR / LSR / RSL): "the tangents from A and C to
   the safety circle of B", generalised to chains of circles. A zone circle the taut line would
   wrap by more than pi, while the line without it clears it, is dropped; a pushed circle that
   overlaps its neighbour too much for any tangent is dropped too (step 5 wraps if needed).
3. **Choices.** Each task's heading and turn sides are chosen by dynamic programming over the
   whole route, minimising its length: the bisector of the route's turn, and for a reversal
   (turn above 90 deg) both perpendiculars, i.e. a Dubins-style loop around either side; more
   headings only when a check rejects these. Tasks closer than 2 r_min get S-bends or loops
   from the same geometry, never a kink.
4. **Control points** (:mod:`planner.control_points`). Each stop gives the paper's extension
   triple ``X - c h, X, X + c h``: the spline passes exactly through X with heading h. Between
   stops the lines and arcs are resampled at one even spacing <= c, i.e. at most
   ``ARC_STEP_DEG`` apart on the tightest circle. A uniform cubic B-spline over points on a
   circle runs inside it by about r (1 - cos step) / 3 and turns correspondingly tighter, so all
   radii carry that inset: the bounds hold on the spline, not only on the circles.
5. **Check and fix.** The spline is sampled (``SAMPLES_PER_SPAN`` per curved span) and
   measured: analytic curvature at the samples, exact distance of the sampled polyline to the
   raw zones. Too much curvature: the turn margin doubles and the track is rebuilt. Too close
   to a zone: on a task's own turns or straight, that choice is banned and the DP re-runs; on a
   line or a zone arc, a *wrap* circle is added about the offending zone point (the taut path
   then goes around it); where a wrap did not help, the choice at the nearer end of that leg is
   banned instead; a dip of a few centimetres inside a safety circle widens every safety circle.
   When the choices run out, or after ``MAX_FIXES`` rounds or ``MAX_CHAINS`` leg evaluations,
   :class:`TrackError` (a PlanningError) names the vehicle, the place and why.

The result has passed :func:`planner.track.check_track` before it is returned. Not done: a leg
is never re-planned with a larger clearance (``planner`` is accepted for that but unused).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely

from planner import bspline
from planner.arcs import Piece, Turn, chain
from planner.control_points import control_points
from planner.errors import PlanningError
from planner.track import (
    CLEARANCE_TOL,
    Track,
    check_track,
    polyline_clearance,
    zone_polygons,
)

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
#: (about 1 s) deterministically.
MAX_CHAINS = 8_000
#: Route turn (rad) at a task above which only the perpendicular headings are tried.
_REVERSAL = math.radians(120.0)


class TrackError(PlanningError):
    """A vehicle's route cannot be smoothed into a track that meets every constraint."""


@dataclass(frozen=True)
class _Option:
    """How the track passes one stop: heading h (None: free end) and its turn sides."""

    heading: tuple[float, float] | None
    side_in: int = 0  # side of the turn into the stop (0: none)
    side_out: int = 0


@dataclass
class _Stop:
    xy: np.ndarray
    kind: str  # "start" | "task" | "end"
    label: str
    options: list[_Option] = field(default_factory=list)
    banned: set[int] = field(default_factory=set)
    extended: bool = False
    half: float = 0.0  # half-length c of its straight


@dataclass
class _Params:
    r_turn: float  # radius of task / start turns, and minimum radius of every turn
    r_safe: float  # radius of safety circles about zone points
    step: float  # arc step, rad
    inset: float = 0.0  # how far the spline runs inside its circles, relative to the radius


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.hypot(v[0], v[1]))
    return v / n if n > 0 else v


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _leg_points(leg) -> np.ndarray:
    pts = np.asarray(getattr(leg, "points", leg), dtype=float).reshape(-1, 2)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-9 * max(1.0, float(np.abs(pts).max()))
    return pts[keep]


# --------------------------------------------------------------------------------------------
# Turns


def _fillet_turn(
    v: np.ndarray, d_in: np.ndarray, d_out: np.ndarray, side: int, params: _Params
) -> Turn:
    """A plain fillet of the minimum radius tangent to both legs at a vertex with no zone near
    (a route only turns there if something made it, but be safe)."""
    inward = _unit(d_out - d_in)
    half = 0.5 * math.acos(max(-1.0, min(1.0, float(d_in @ d_out))))
    centre = v + inward * params.r_turn / max(math.cos(half), 1e-6)
    return Turn(float(centre[0]), float(centre[1]), params.r_turn, side, "zone")


def _safety_turn(z: np.ndarray, away: np.ndarray, side: int, params: _Params, kind: str) -> Turn:
    """Circle about zone point ``z`` keeping r_safe from it, of radius >= r_turn: when r_turn is
    larger, the centre moves along ``away`` (into the zone) so the circle still contains the
    safety circle of z."""
    radius = max(params.r_safe, params.r_turn)
    # The spline runs inside the circle by radius * inset: keep that much more room.
    centre = z + _unit(away) * (radius - params.r_safe) * (1.0 - params.inset)
    return Turn(float(centre[0]), float(centre[1]), radius, side, kind, radius > params.r_safe)


def _stop_turns(stop: _Stop, opt: _Option, params: _Params) -> tuple[Turn | None, Turn | None]:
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


# --------------------------------------------------------------------------------------------
# The whole route


class _Smoother:
    def __init__(
        self,
        legs: list[np.ndarray],
        vehicle_id: str,
        r_min: float,
        safety: float,
        zones: list[shapely.Polygon],
        start_heading: tuple[float, float] | None,
        return_home: bool,
        task_ids: Sequence[str] | None,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.r_min = r_min
        self.safety = safety
        self.zones = zones
        self.union = shapely.union_all(zones) if zones else None
        self.notes: list[str] = []
        self.legs = legs
        n_tasks = len(legs) - (1 if return_home else 0)
        ids = list(task_ids) if task_ids is not None else [f"#{m + 1}" for m in range(n_tasks)]
        self.stops: list[_Stop] = [_Stop(legs[0][0].copy(), "start", "its start")]
        for m, leg in enumerate(legs):
            last = m == len(legs) - 1
            if last and return_home:
                self.stops.append(_Stop(leg[-1].copy(), "end", "home"))
            else:
                kind = "end" if last else "task"
                self.stops.append(_Stop(leg[-1].copy(), kind, f"task {ids[m]}"))
        self.n_tasks = n_tasks
        self.start_heading = None if start_heading is None else _unit(np.array(start_heading))
        # Obstacle slots of each leg: zone-vertex turns, then wraps added by fixes.
        self.obstacle_vertices = [self._vertices(leg) for leg in legs]
        self.wraps: list[list[tuple[int, np.ndarray, np.ndarray, int]]] = [[] for _ in legs]
        self.curv_margin = TURN_MARGIN
        self.effort = 0  # chains evaluated, bounded by MAX_CHAINS
        self.last_x = self.stops[0].xy  # where the last violation was
        self.clear_margin = 1e-4 * safety + 0.01

    # ---- setup

    @staticmethod
    def _vertices(leg: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        out = []
        for i in range(1, len(leg) - 1):
            d_in, d_out = _unit(leg[i] - leg[i - 1]), _unit(leg[i + 1] - leg[i])
            out.append((leg[i], d_in, d_out))
        return out

    def _params(self) -> _Params:
        step = math.radians(ARC_STEP_DEG)
        # The spline runs inside a circle through its control points by at most about
        # (1 - cos step) / 3 of the radius (a hair more between knots, hence 1.01).
        inset = 1.01 * (1.0 - math.cos(step)) / 3.0
        r_turn = self.r_min * (1.0 + self.curv_margin) / (1.0 - inset)
        r_safe = (self.safety + self.clear_margin) / (1.0 - inset)
        return _Params(r_turn, r_safe, step, inset)

    def _directions(self, k: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Route direction arriving at stop k and leaving it."""
        d_in = d_out = None
        if k > 0:
            leg = self.legs[k - 1]
            d_in = _unit(leg[-1] - leg[-2]) if len(leg) > 1 else None
        if k < len(self.legs):
            leg = self.legs[k]
            d_out = _unit(leg[1] - leg[0]) if len(leg) > 1 else None
        return d_in, d_out

    def _options(self, k: int) -> list[_Option]:
        stop = self.stops[k]
        d_in, d_out = self._directions(k)
        if stop.kind == "start":
            if self.start_heading is None:
                return [_Option(None)]
            h = tuple(self.start_heading)
            return [_Option(h, 0, 1), _Option(h, 0, -1)]
        if stop.kind == "end":
            opts = [_Option(None)]
            if stop.extended and d_in is not None:
                opts += [_Option(tuple(d_in), s, 0) for s in (1, -1)]
            return opts
        headings = self._task_headings(d_in, d_out, stop.extended)
        return [_Option(tuple(h), a, b) for h in headings for a in (1, -1) for b in (1, -1)]

    @staticmethod
    def _task_headings(d_in, d_out, extended: bool) -> list[np.ndarray]:
        deflection = math.acos(max(-1.0, min(1.0, float(d_in @ d_out))))
        heads = []
        if deflection < _REVERSAL:
            heads.append(_unit(d_in + d_out))
        if deflection > _REVERSAL - math.radians(30.0) or extended:
            perp = np.array([-d_in[1], d_in[0]])
            heads += [perp, -perp]
        if extended:
            heads += [d_in, d_out]
            base = math.atan2(d_in[1] + d_out[1], d_in[0] + d_out[0])
            for off in (-45, 45, 180):
                a = base + math.radians(off)
                heads.append(np.array([math.cos(a), math.sin(a)]))
        return heads

    # ---- build

    def _leg_turns(self, m: int, params: _Params) -> list[tuple[Turn, int]]:
        """Obstacle turns of leg m in route order, each with its slot number.

        Consecutive route vertices around the same zone point (the bevels of a grown corner)
        make one turn: their circles would nearly coincide and tangents between them loop.
        """
        leg = self.legs[m]
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(leg, axis=0).T))])
        groups: list[list] = []  # [along, zone point or None, side, [vertices], d_in, d_out, slot]
        for i, (v, d_in, d_out) in enumerate(self.obstacle_vertices[m]):
            turn = _cross(d_in, d_out)
            if abs(turn) < 1e-9 and float(d_in @ d_out) > 0:
                continue
            side = 1 if turn > 0 else -1
            z = self._near_zone(v, params)
            last = groups[-1] if groups else None
            if (
                last is not None
                and z is not None
                and last[1] is not None
                and last[2] == side
                and float(np.hypot(*(last[1] - z))) < 1e-6 * max(1.0, self.safety)
            ):
                last[3].append(v)
                last[5] = d_out
                continue
            groups.append([float(cum[i + 1]), z, side, [v], d_in, d_out, i])
        slots: list[tuple[float, Turn, int]] = []
        for along, z, side, vs, d_in, d_out, slot in groups:
            if z is None:
                t = _fillet_turn(vs[len(vs) // 2], d_in, d_out, side, params)
            else:
                t = _safety_turn(z, z - np.mean(vs, axis=0), side, params, "zone")
            slots.append((along, t, slot))
        base = len(self.obstacle_vertices[m])
        for w, (along, z, away, side) in enumerate(self.wraps[m]):
            slots.append((along, _safety_turn(z, away, side, params, "wrap"), base + w))
        slots.sort(key=lambda s: s[0])
        return [(t, slot) for _, t, slot in slots]

    def _near_zone(self, v: np.ndarray, params: _Params) -> np.ndarray | None:
        """The raw zone point nearest route vertex v, if a zone is what the route turns around."""
        if self.union is None:
            return None
        line = shapely.shortest_line(shapely.Point(v), self.union)
        p = np.asarray(shapely.get_coordinates(line)[1])
        return p if float(np.hypot(*(p - v))) < 3.0 * params.r_safe else None

    def _solve(self, params: _Params) -> tuple[list[int], list[list[Piece]]]:
        """Choose one option per stop minimising total length (dynamic programming)."""
        for k, stop in enumerate(self.stops):
            stop.options = self._options(k)
            near = []
            if k > 0:
                near.append(float(np.hypot(*(stop.xy - self.stops[k - 1].xy))))
            if k + 1 < len(self.stops):
                near.append(float(np.hypot(*(stop.xy - self.stops[k + 1].xy))))
            stop.half = min(
                [params.r_turn * 2.0 * math.sin(params.step / 2)] + [d / 4 for d in near]
            )
        turns_of = [self._leg_turns(m, params) for m in range(len(self.legs))]
        cost = [
            0.0 if i not in self.stops[0].banned else math.inf
            for i in range(len(self.stops[0].options))
        ]
        back: list[list[tuple[int, list[Piece]] | None]] = []
        for m in range(len(self.legs)):
            a_stop, b_stop = self.stops[m], self.stops[m + 1]
            new_cost, new_back = [], []
            for j, ob in enumerate(b_stop.options):
                best, arg = math.inf, None
                if j not in b_stop.banned:
                    t_in, _ = _stop_turns(b_stop, ob, params)
                    for i, oa in enumerate(a_stop.options):
                        if not math.isfinite(cost[i]):
                            continue
                        _, t_out = _stop_turns(a_stop, oa, params)
                        res = self._leg_chain(m, a_stop, oa, t_out, b_stop, ob, t_in, turns_of[m])
                        if res is not None and cost[i] + res[0] < best:
                            best, arg = cost[i] + res[0], (i, res[1])
                new_cost.append(best)
                new_back.append(arg)
            cost, back = new_cost, [*back, new_back]
            if not any(math.isfinite(c) for c in cost):
                raise _NoChoice(m + 1)
        j = int(np.argmin(cost))
        choice = [j]
        legs_pieces: list[list[Piece]] = []
        for m in range(len(self.legs) - 1, -1, -1):
            i, pieces = back[m][j]
            legs_pieces.append(pieces)
            choice.append(i)
            j = i
        return choice[::-1], legs_pieces[::-1]

    def _leg_chain(self, m, a_stop, oa, t_out, b_stop, ob, t_in, turns):
        if t_out is not None:
            first = (t_out, -1)
            start = a_stop.xy + a_stop.half * np.asarray(oa.heading)
        else:
            first = (Turn(float(a_stop.xy[0]), float(a_stop.xy[1]), 0.0, 1, "point"), -1)
            start = a_stop.xy
        if t_in is not None:
            last = (t_in, 10**9)
            end = b_stop.xy - b_stop.half * np.asarray(ob.heading)
        else:
            last = (Turn(float(b_stop.xy[0]), float(b_stop.xy[1]), 0.0, 1, "point"), 10**9)
            end = b_stop.xy
        self.effort += 1
        if self.effort > MAX_CHAINS:
            raise _OutOfEffort()
        res = chain([first, *turns, last], start, end, m)
        if res is None:
            return None
        length, pieces = res
        # A free start / end needs a straight of length c along its first / last line.
        if t_out is None and (not pieces or pieces[0].kind != "line"):
            return None
        if t_in is None and (not pieces or pieces[-1].kind != "line"):
            return None
        for p in pieces:
            if p.kind == "arc" and p.turn is t_out:
                p.stop = m
            elif p.kind == "arc" and p.turn is t_in:
                p.stop = m + 1
        return length, pieces

    def _assemble(self, choice: list[int], legs_pieces: list[list[Piece]]) -> list[Piece]:
        """Whole path: extension line through each stop, then the legs' pieces."""
        path: list[Piece] = []
        for k, stop in enumerate(self.stops):
            opt = stop.options[choice[k]]
            if opt.heading is not None:
                h = np.asarray(opt.heading)
            elif k == 0:
                h = _unit(legs_pieces[0][0].q - legs_pieces[0][0].p)
            else:
                h = _unit(legs_pieces[-1][-1].q - legs_pieces[-1][-1].p)
            c = stop.half
            path.append(Piece("ext", stop.xy - c * h, stop.xy + c * h, stop=k, mid=stop.xy.copy()))
            if k < len(legs_pieces):
                pieces = legs_pieces[k]
                if opt.heading is None:  # free start: the first line begins at the stop
                    pieces = self._trim_start(pieces, c)
                if self.stops[k + 1].options[choice[k + 1]].heading is None:
                    pieces = self._trim_end(pieces, self.stops[k + 1].half)
                path += pieces
        return path

    @staticmethod
    def _trim_start(pieces: list[Piece], c: float) -> list[Piece]:
        first = pieces[0]
        u = _unit(first.q - first.p)
        rest = float(np.hypot(*(first.q - first.p))) - c
        out = list(pieces[1:])
        if rest > 1e-9:
            out.insert(0, Piece("line", first.p + c * u, first.q, leg=first.leg, slot=first.slot))
        return out

    @staticmethod
    def _trim_end(pieces: list[Piece], c: float) -> list[Piece]:
        last = pieces[-1]
        u = _unit(last.q - last.p)
        rest = float(np.hypot(*(last.q - last.p))) - c
        out = list(pieces[:-1])
        if rest > 1e-9:
            out.append(Piece("line", last.p, last.q - c * u, leg=last.leg, slot=last.slot))
        return out

    # ---- control points

    # ---- measure and fix

    def run(self) -> Track:
        last_problem = "nowhere near a zone"
        for _attempt in range(MAX_FIXES):
            params = self._params()
            try:
                choice, legs_pieces = self._solve(params)
            except _OutOfEffort:
                break
            except _NoChoice as exc:
                ends = [self.stops[exc.stop], self.stops[exc.stop - 1]]
                stop = next((s for s in ends if not s.extended and s.kind != "start"), None)
                if stop is not None:
                    stop.extended = True
                    stop.banned.clear()
                    self.notes.append(f"more headings tried at {stop.label}")
                    continue
                a, b = ends[1], ends[0]
                raise TrackError(
                    f"vehicle {self.vehicle_id}: no flyable way from {a.label} "
                    f"({a.xy[0]:.0f}, {a.xy[1]:.0f}) to {b.label} ({b.xy[0]:.0f}, {b.xy[1]:.0f}) "
                    f"with turn radius {self.r_min:.0f} m and {self.safety:g} m clearance "
                    f"(every way tried comes {last_problem})"
                ) from None
            path = self._assemble(choice, legs_pieces)
            control, owner, stop_idx = control_points(path)
            u = bspline.sample_parameters(control, SAMPLES_PER_SPAN)
            pts = bspline.evaluate(control, u)
            kappa = bspline.curvature(control, u)
            try:
                problem = self._fix(path, control, owner, u, pts, kappa, choice)
            except _Stuck as exc:
                a, b = self.stops[exc.leg], self.stops[exc.leg + 1]
                raise TrackError(
                    f"vehicle {self.vehicle_id}: no flyable way from {a.label} to {b.label} "
                    f"with turn radius {self.r_min:.0f} m and {self.safety:g} m clearance "
                    f"(every way tried comes {exc.where})"
                ) from None
            if problem is None:
                self._note_turns(path)
                return self._track(pts, u, stop_idx, float(kappa.max()))
            last_problem = problem
        where = last_problem
        near = min(self.stops, key=lambda s: float(np.hypot(*(s.xy - self.last_x))))
        raise TrackError(
            f"vehicle {self.vehicle_id}: no track near {near.label} "
            f"({near.xy[0]:.0f}, {near.xy[1]:.0f}) meets turn radius {self.r_min:.0f} m and "
            f"{self.safety:g} m clearance (the closest attempt comes {where})"
        )

    def _fix(self, path, control, owner, u, pts, kappa, choice) -> str | None:
        """Apply one fix for the worst violation; None when the spline meets everything."""
        if kappa.max() > 1.0 / self.r_min:
            i = int(kappa.argmax())
            self.curv_margin *= 2.0
            self.notes.append(f"turn radii enlarged (margin {self.curv_margin:.0%})")
            return f"turn radius {1 / kappa.max():.0f} m at ({pts[i, 0]:.0f}, {pts[i, 1]:.0f})"
        if not self.zones:
            return None
        line = shapely.LineString(pts)
        gap = float(shapely.distance(line, self.union))
        if gap >= self.safety - CLEARANCE_TOL:
            return None
        # The closest approach of the sampled polyline (exact, not just at the samples).
        x, z = (
            np.asarray(c) for c in shapely.get_coordinates(shapely.shortest_line(line, self.union))
        )
        seg = np.hypot(*np.diff(pts, axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        i = int(
            np.clip(
                np.searchsorted(cum, shapely.line_locate_point(line, shapely.Point(x))),
                1,
                len(u) - 1,
            )
        )
        frac = (float(np.hypot(*(x - pts[i - 1]))) / seg[i - 1]) if seg[i - 1] > 0 else 0.0
        ux = u[i - 1] + frac * (u[i] - u[i - 1])
        piece = path[owner[min(round(ux), len(owner) - 1)]]
        where = f"{gap:.0f} m from a zone at ({x[0]:.0f}, {x[1]:.0f})"
        self.last_x = x
        if piece.stop >= 0 or piece.kind == "ext":
            k = piece.stop
            self.stops[k].banned.add(choice[k])
            self.notes.append(f"heading at {self.stops[k].label} changed to keep clear of a zone")
            return where
        if gap > self.safety - 0.02 * self.safety and piece.kind == "arc":
            # The spline itself dips inside a safety circle: widen every safety circle.
            self.clear_margin = 2.0 * self.clear_margin + (self.safety - gap)
            self.notes.append("safety circles widened")
            return where
        m = piece.leg
        tangent_dir = _unit(bspline.evaluate(control, np.array([ux]), 1)[0])
        side = 1 if _cross(tangent_dir, z - x) > 0 else -1
        away = z - x
        if gap <= 1e-9 * max(1.0, float(np.abs(x).max())):
            z, away, side = self._way_round(x, tangent_dir)
        if any(float(np.hypot(*(w[1] - z))) < self.safety for w in self.wraps[m]):
            # A wrap here did not help (its circle could not be flown from the neighbouring
            # turns): change how the track passes the stops at either end of this leg instead.
            ends = sorted((m, m + 1), key=lambda k: float(np.hypot(*(self.stops[k].xy - x))))
            for k in ends:
                stop = self.stops[k]
                if len(stop.options) > 1 and len(stop.banned) + 1 < len(stop.options):
                    stop.banned.add(choice[k])
                    self.notes.append(f"heading at {stop.label} changed to keep clear of a zone")
                    return where
                if not stop.extended and stop.kind != "start":
                    stop.extended = True
                    stop.banned.clear()
                    self.notes.append(f"more headings tried at {stop.label}")
                    return where
            raise _Stuck(where, m)
        along = self._along(m, x)
        self.wraps[m].append((along, z, away, side))
        self.notes.append(f"track wrapped around a zone point at ({z[0]:.0f}, {z[1]:.0f})")
        return where

    def _note_turns(self, path: list[Piece]) -> None:
        """Note every stop where the track turns much more than the route (loops, reversals)."""
        turned = [0.0] * len(self.stops)
        for p in path:
            if p.kind == "arc" and p.stop >= 0:
                turned[p.stop] += p.angle
        for k, stop in enumerate(self.stops):
            d_in, d_out = self._directions(k)
            if k == 0 and self.start_heading is not None:
                d_in = self.start_heading  # the turn from the heading onto the route
            route = 0.0
            if d_in is not None and d_out is not None:
                route = math.acos(max(-1.0, min(1.0, float(d_in @ d_out))))
            if turned[k] > math.radians(150.0) or turned[k] > route + math.radians(45.0):
                self.notes.append(
                    f"{math.degrees(turned[k]):.0f} deg of turns at {stop.label} "
                    f"(the route turns {math.degrees(route):.0f} deg there)"
                )

    def _way_round(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """For a track crossing a zone at x with direction t: the zone vertex to wrap around,
        the direction from the track to it, and the turn side, going round on the side where
        the zone sticks out least."""
        parts = shapely.get_parts(self.union)
        zone = parts[int(np.argmin(shapely.distance(parts, shapely.Point(x))))]
        v = np.asarray(zone.exterior.coords)[:-1]
        left = np.array([-t[1], t[0]])
        d = (v - x) @ left
        if d.max() <= -d.min():  # pass left of the zone: it is on the right, a right turn
            return v[int(d.argmax())], -left, -1
        return v[int(d.argmin())], left, 1

    def _along(self, m: int, x: np.ndarray) -> float:
        """Distance along leg m's route polyline of the point nearest x."""
        line = shapely.LineString(self.legs[m])
        return float(shapely.line_locate_point(line, shapely.Point(x)))

    def _track(self, pts, u, stop_idx, kmax) -> Track:
        seg = np.hypot(*np.diff(pts, axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        at = np.searchsorted(u, np.asarray(stop_idx, dtype=float))
        self.stop_samples = [int(a) for a in at]
        task_at = tuple(int(a) for a in at[1 : 1 + self.n_tasks])
        leg_lengths = tuple(float(x) for x in np.diff(cum[at]))
        predicted = float(sum(np.hypot(*np.diff(leg, axis=0).T).sum() for leg in self.legs))
        pts = pts.copy()
        pts[at] = [s.xy for s in self.stops]  # exact up to rounding already; make it exact
        return Track(
            vehicle_id=self.vehicle_id,
            points=pts,
            task_indices=task_at,
            length=float(cum[-1]),
            leg_lengths=leg_lengths,
            max_curvature=kmax,
            min_clearance=polyline_clearance(pts, self.zones),
            notes=tuple(dict.fromkeys(self.notes)),
            predicted_length=predicted,
        )


class _OutOfEffort(Exception):
    pass


class _Stuck(Exception):
    def __init__(self, where: str, leg: int) -> None:
        super().__init__(where)
        self.where = where
        self.leg = leg


class _NoChoice(Exception):
    def __init__(self, stop: int) -> None:
        super().__init__(stop)
        self.stop = stop


def smooth_route(
    legs: Sequence,
    *,
    vehicle_id: str,
    r_min: float,
    safety_distance: float,
    zones: Sequence = (),
    start_heading: tuple[float, float] | None = None,
    planner=None,
    return_home: bool | None = None,
    task_ids: Sequence[str] | None = None,
) -> Track:
    """The flyable track of one vehicle along its predicted route.

    ``legs[m]`` is the polyline (array (k, 2) or a Route with ``.points``) of leg m: start ->
    task 1, task 1 -> task 2, ..., and last task -> home when ``return_home`` (None: inferred
    from the last leg ending at the start). The track leaves the start along ``start_heading``
    (when given), passes exactly through every task and the end, keeps curvature <= 1 / r_min
    and ``safety_distance`` from every raw zone; it has passed :func:`check_track`. Raises
    :class:`TrackError` (a PlanningError) naming the vehicle, the place and why when no such
    track is found. ``planner`` is accepted for re-planning legs (not needed so far).
    """
    pts = [_leg_points(leg) for leg in legs]
    if not pts:
        raise TrackError(f"vehicle {vehicle_id}: no route to smooth")
    if return_home is None:
        return_home = bool(np.allclose(pts[-1][-1], pts[0][0], atol=1e-6))
    zone_list = zone_polygons(zones)
    n_tasks = len(pts) - int(return_home)
    ids = list(task_ids) if task_ids is not None else [f"#{m + 1}" for m in range(n_tasks)]
    # A leg of zero length (a task where the previous stop is) is not flown: its stop shares
    # the previous one's sample. Stop k (k >= 1) ends leg k - 1; kept[k] is its smoothed stop.
    flown = [m for m, p in enumerate(pts) if len(p) >= 2]
    kept = [0]
    for m in range(len(pts)):
        kept.append(len([f for f in flown if f <= m]))
    if not flown:
        start = pts[0][:1].copy()
        return Track(
            vehicle_id,
            start,
            (0,) * n_tasks,
            0.0,
            (0.0,) * len(pts),
            0.0,
            polyline_clearance(start, zone_list),
            (),
            0.0,
        )
    home = return_home and flown[-1] == len(pts) - 1
    flown_ids = [ids[m] for m in flown if m < n_tasks]
    smoother = _Smoother(
        [pts[m] for m in flown],
        vehicle_id,
        r_min,
        safety_distance,
        zone_list,
        start_heading,
        home,
        flown_ids,
    )
    track = smoother.run()
    at = smoother.stop_samples
    if len(flown) != len(pts):
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(track.points, axis=0).T))])
        stop_at = [at[kept[k]] for k in range(len(pts) + 1)]
        track = dataclasses.replace(
            track,
            task_indices=tuple(stop_at[1 : 1 + n_tasks]),
            leg_lengths=tuple(float(x) for x in np.diff(cum[stop_at])),
        )
    task_points = [p[-1] for p in pts[:n_tasks]]
    problems = check_track(
        track,
        r_min=r_min,
        safety_distance=safety_distance,
        zones=zone_list,
        task_points=task_points,
        start_heading=start_heading,
    )
    if problems:
        raise TrackError("; ".join(problems))
    return track
