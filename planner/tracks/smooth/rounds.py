"""One vehicle's smoothing, steps 1 to 5 in rounds (:class:`Smoother`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely

import planner.tracks.bspline as bspline
from planner.tracks.arcs import (
    Piece,
    Turn,
    chain,
    cross,
    piece_length,
    trim_end,
    trim_start,
    unit,
)
from planner.tracks.control_points import control_points
from planner.tracks.smooth.state import (
    ARC_STEP_DEG,
    MAX_CHAINS,
    MAX_FIXES,
    SAMPLES_PER_SPAN,
    TURN_MARGIN,
    Failure,
)
from planner.tracks.track import (
    CLEARANCE_TOL,
    Track,
    polyline_clearance,
)
from planner.tracks.turns import (
    Option,
    Stop,
    TurnParams,
    fillet_turn,
    safety_turn,
    stop_turns,
    task_options,
)


def _starts_straight(pieces: list[Piece], c: float) -> bool:
    """Whether ``pieces`` is one line at least ``c`` long."""
    return bool(pieces) and pieces[0].kind == "line" and _length(pieces[0]) >= c * (1 + 1e-9)


def _length(p: Piece) -> float:
    return float(np.hypot(*(p.q - p.p)))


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


class Smoother:
    """One vehicle's smoothing: its stops and their options, the length-minimising choice (DP),
    the control points, and the check-and-fix rounds of :meth:`run`."""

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
        turn_radius: float | None = None,
        run_in=None,
        run_in_scale: Sequence[float] | None = None,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.r_min = r_min
        # Planned radius of stop turns (>= r_min (1 + TURN_MARGIN)); see planner.tracks.turns.
        self.r_plan = max(turn_radius or 0.0, r_min * (1.0 + TURN_MARGIN))
        self.safety = safety
        self.zones = zones
        self.union = shapely.union_all(zones) if zones else None
        self.notes: list[str] = []
        self.legs = legs
        self.n_tasks = len(legs) - (1 if return_home else 0)
        self.stops = _stops(legs, return_home, task_ids, run_in, run_in_scale)
        self.start_heading = None if start_heading is None else unit(np.array(start_heading))
        # Obstacle slots of each leg: zone-vertex turns, then wraps added by fixes.
        self.obstacle_vertices = [self._vertices(leg) for leg in legs]
        # Wraps per leg: (distance along the leg, zone point, push direction, side).
        self.wraps: list[list[tuple[float, np.ndarray, np.ndarray, int]]] = [[] for _ in legs]
        self.curv_margin = 0.0  # extra on the planned radius, grown by curvature fixes
        self.effort = 0  # chains evaluated, bounded by MAX_CHAINS
        self.out_of_effort = False
        self.last_x = self.stops[0].xy  # where the last violation was
        self.stop_samples: list[int] = []  # the sample index of each stop, set by _track
        self._near: dict[tuple[float, float], np.ndarray | None] = {}
        self._chains: dict[tuple, tuple[float, list[Piece]] | None] = {}
        self._pres: dict[tuple, float] = {}  # run-in per (stop, option, turn, scale, c)
        self._params_key: tuple = ()
        self.clear_margin = 1e-4 * safety + 0.01

    # ---- setup

    @staticmethod
    def _vertices(leg: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        out = []
        for i in range(1, len(leg) - 1):
            d_in, d_out = unit(leg[i] - leg[i - 1]), unit(leg[i + 1] - leg[i])
            out.append((leg[i], d_in, d_out))
        return out

    def _params(self) -> TurnParams:
        step = math.radians(ARC_STEP_DEG)
        # The spline runs inside a circle through its control points by at most about
        # (1 - cos step) / 3 of the radius (a hair more between knots, hence 1.01).
        inset = 1.01 * (1.0 - math.cos(step)) / 3.0
        r_turn = self.r_plan * (1.0 + self.curv_margin) / (1.0 - inset)
        r_safe = (self.safety + self.clear_margin) / (1.0 - inset)
        return TurnParams(r_turn, r_safe, step, inset)

    def _directions(self, k: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Route direction arriving at stop k and leaving it."""
        d_in = d_out = None
        if k > 0:
            leg = self.legs[k - 1]
            d_in = unit(leg[-1] - leg[-2]) if len(leg) > 1 else None
        if k < len(self.legs):
            leg = self.legs[k]
            d_out = unit(leg[1] - leg[0]) if len(leg) > 1 else None
        return d_in, d_out

    def _options(self, k: int) -> list[Option]:
        stop = self.stops[k]
        d_in, d_out = self._directions(k)
        if stop.kind == "start" and self.start_heading is not None:
            h = tuple(self.start_heading)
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
                        Option(h, 0, s) if stop.kind == "start" else Option(h, s, 0)
                        for s in (1, -1)
                    ]
            return opts
        return task_options(d_in, d_out, stop.extended)

    # ---- build

    def _leg_turns(self, m: int, params: TurnParams) -> list[tuple[Turn, int]]:
        """Obstacle turns of leg m in route order, each with its slot number.

        Consecutive route vertices around the same zone point (the bevels of a grown corner)
        make one turn: their circles would nearly coincide and tangents between them loop.
        """
        leg = self.legs[m]
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(leg, axis=0).T))])
        groups: list[list] = []  # [along, zone point or None, side, [vertices], d_in, d_out, slot]
        for i, (v, d_in, d_out) in enumerate(self.obstacle_vertices[m]):
            turn = cross(d_in, d_out)
            if abs(turn) < 1e-9 and float(d_in @ d_out) > 0:
                continue
            side = 1 if turn > 0 else -1
            z = self._near_zone(v)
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
                t = fillet_turn(vs[len(vs) // 2], d_in, d_out, side, params)
            else:
                t = safety_turn(z, z - np.mean(vs, axis=0), side, params, "zone")
            slots.append((along, t, slot))
        base = len(self.obstacle_vertices[m])
        for w, (along, z, away, side) in enumerate(self.wraps[m]):
            slots.append((along, safety_turn(z, away, side, params, "wrap"), base + w))
        slots.sort(key=lambda s: s[0])
        return [(t, slot) for _, t, slot in slots]

    def _near_zone(self, v: np.ndarray) -> np.ndarray | None:
        """The raw zone point nearest route vertex v, if a zone is what the route turns around
        (cached: the same vertices come back every round)."""
        if self.union is None:
            return None
        key = (float(v[0]), float(v[1]))
        if key not in self._near:
            line = shapely.shortest_line(shapely.Point(v), self.union)
            p = np.asarray(shapely.get_coordinates(line)[1])
            self._near[key] = p if float(np.hypot(*(p - v))) < 3.0 * self.safety else None
        return self._near[key]

    def _size_stops(self, params: TurnParams) -> None:
        """Each stop's options, and its extension length c: one control spacing, at most a
        quarter of the distance to either neighbour."""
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
            stop.post = stop.half  # a short run-out; the run-in is per option (_pre)
            stop.pre = stop.half

    def _solve(self, params: TurnParams) -> _Solved | _NoChoice | None:
        """Step 3: one option per stop minimising the total length (dynamic programming over
        the legs). :class:`_NoChoice` names the first stop no option reaches; None: out of
        effort (``MAX_CHAINS``)."""
        self._size_stops(params)
        turns_of = [self._leg_turns(m, params) for m in range(len(self.legs))]
        self._params_key = dataclasses.astuple(params)
        self._cur_params = params
        first = self.stops[0]
        cost = [math.inf if i in first.banned else 0.0 for i in range(len(first.options))]
        back: list[list[tuple[int, list[Piece]] | None]] = []
        for m in range(len(self.legs)):
            cost, arg = self._dp_leg(m, cost, turns_of[m], params)
            if self.out_of_effort:
                return None
            back.append(arg)
            if not any(math.isfinite(c) for c in cost):
                return _NoChoice(m + 1)
        return self._backtrack(cost, back)

    def _dp_leg(self, m: int, cost: list[float], turns, params: TurnParams):
        """One DP step over leg m: the best cost of reaching each option of stop m + 1, and
        from which option of stop m with which pieces."""
        a_stop, b_stop = self.stops[m], self.stops[m + 1]
        new_cost: list[float] = []
        new_back: list[tuple[int, list[Piece]] | None] = []
        for j, ob in enumerate(b_stop.options):
            best, arg = math.inf, None
            if j not in b_stop.banned:
                t_in, _ = stop_turns(b_stop, ob, params, self._pre(m + 1, ob))
                for i, oa in enumerate(a_stop.options):
                    if not math.isfinite(cost[i]):
                        continue
                    _, t_out = stop_turns(a_stop, oa, params)
                    res = self._leg_chain(m, a_stop, oa, t_out, b_stop, ob, t_in, turns)
                    if res is not None and cost[i] + res[0] < best:
                        best, arg = cost[i] + res[0], (i, res[1])
            new_cost.append(best)
            new_back.append(arg)
        return new_cost, new_back

    def _backtrack(self, cost: list[float], back: list) -> _Solved:
        """The DP's choice per stop and pieces per leg, from the cheapest last option back."""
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
        """Length and pieces of leg m between options oa and ob (None: infeasible). Cached:
        most rounds only ban an option, so the other legs' chains come back unchanged."""
        key = (
            m,
            oa,
            ob,
            a_stop.half,
            b_stop.half,
            b_stop.run_in_scale,
            self._params_key,
            len(self.wraps[m]),
        )
        if key not in self._chains:
            self._chains[key] = self._new_leg_chain(m, a_stop, oa, t_out, b_stop, ob, t_in, turns)
        return self._chains[key]

    def _new_leg_chain(self, m, a_stop, oa, t_out, b_stop, ob, t_in, turns):
        pre = self._pre(m + 1, ob)
        res = self._build_leg(m, a_stop, oa, t_out, b_stop, ob, t_in, turns, pre)
        if res is None or t_in is None or b_stop.run_in is None or b_stop.run_in_scale <= 0:
            return res
        # The run-in was sized for the route's turn; the turn flown into the stop is what the
        # arcs before it sweep (within a full run-in's length: earlier turns have died out by
        # the time the vehicle is there). Where that is wider, size the run-in for it (if the
        # leg still fits).
        swept, span, reach = 0.0, 0.0, self._pre(m + 1, ob, math.pi)
        for p in reversed(res[1]):
            if span > reach:
                break
            if p.kind == "arc":
                swept += p.angle
            span += piece_length(p)
        want = self._pre(m + 1, ob, max(self._turn_in(m + 1, ob), swept))
        if want <= pre * 1.05:
            return res
        t_in2, _ = stop_turns(b_stop, ob, self._cur_params, want)
        wider = self._build_leg(m, a_stop, oa, t_out, b_stop, ob, t_in2, turns, want)
        return wider if wider is not None else res

    def _build_leg(self, m, a_stop, oa, t_out, b_stop, ob, t_in, turns, pre):
        """Lines and arcs of leg m from option oa to ob, with run-in ``pre`` into stop m+1."""
        if t_out is not None:
            first = (t_out, -1)
            start = a_stop.xy + a_stop.half * np.asarray(oa.heading)
        else:
            first = (Turn(float(a_stop.xy[0]), float(a_stop.xy[1]), 0.0, 1, "point"), -1)
            start = a_stop.xy
        if t_in is not None:
            last = (t_in, 10**9)
            end = b_stop.xy - pre * np.asarray(ob.heading)
        else:
            last = (Turn(float(b_stop.xy[0]), float(b_stop.xy[1]), 0.0, 1, "point"), 10**9)
            end = b_stop.xy
        self.effort += 1
        if self.effort > MAX_CHAINS:
            self.out_of_effort = True  # _solve stops at the end of this leg
            return None
        res = chain([first, *turns, last], start, end, m)
        if res is None:
            return None
        length, pieces = res
        # A free start / end needs a straight of length c along its first / last line.
        if t_out is None and not _starts_straight(pieces[:1], a_stop.half):
            return None
        if t_in is None and not _starts_straight(pieces[-1:], pre):
            return None
        for p in pieces:
            if p.kind == "arc" and p.turn is t_out:
                p.stop = m
            elif p.kind == "arc" and p.turn is t_in:
                p.stop = m + 1
        if t_in is not None and pre > b_stop.half * (1 + 1e-9):
            # The run-in: straight from the end of the turn in to the stop's extension line.
            h = np.asarray(ob.heading)
            run = Piece("line", end, b_stop.xy - b_stop.half * h, leg=m, slot=10**9, stop=m + 1)
            pieces = [*pieces, run]
            length += pre - b_stop.half
        elif t_in is None and pre > b_stop.half * (1 + 1e-9):
            pieces[-1].stop = m + 1  # the free end's last line is its run-in
        return length, pieces

    def _turn_in(self, k: int, opt: Option) -> float:
        """The turn before stop k with option ``opt`` (rad): from the route's arrival
        direction to the option's heading; a free end: pi (its turn is not known)."""
        d_in, _ = self._directions(k)
        if opt.heading is None or d_in is None:
            return math.pi
        cos = float(d_in @ np.asarray(opt.heading))
        return math.acos(max(-1.0, min(1.0, cos)))

    def _pre(self, k: int, opt: Option, turn: float | None = None) -> float:
        """Run-in of stop k with option ``opt``: ``run_in(turn)`` for ``turn`` (default: from
        the route's arrival direction to the option's heading; a free end: pi; a stop whose
        scale the flight check raised above 1: pi), times the stop's scale, at most half the
        distance from the previous stop (unless the scale is above 1), at least c."""
        stop = self.stops[k]
        if stop.run_in is None or stop.run_in_scale <= 0.0:
            return stop.half
        key = (k, opt, turn, stop.run_in_scale, stop.half)
        if key not in self._pres:
            self._pres[key] = self._new_pre(k, opt, turn)
        return self._pres[key]

    def _new_pre(self, k: int, opt: Option, turn: float | None) -> float:
        stop = self.stops[k]
        if turn is None:
            turn = self._turn_in(k, opt)
        if stop.run_in_scale > 1.0:  # flown too far off: the run-in of a full turn, and more
            turn = math.pi
        want = stop.run_in(turn) * stop.run_in_scale
        room = 0.5 * float(np.hypot(*(stop.xy - self.stops[k - 1].xy)))
        if stop.run_in_scale > 1.0:
            # Flown too far off with the run-in the previous stop left room for: the whole
            # run-in, even if the track must loop away from that stop and come back.
            room = math.inf
        return max(stop.half, min(want, room))

    def _assemble(self, choice: list[int], legs_pieces: list[list[Piece]]) -> list[Piece]:
        """Whole path: extension line through each stop, then the legs' pieces."""
        path: list[Piece] = []
        for k, stop in enumerate(self.stops):
            opt = stop.options[choice[k]]
            if opt.heading is not None:
                h = np.asarray(opt.heading)
            elif k == 0:
                h = unit(legs_pieces[0][0].q - legs_pieces[0][0].p)
            else:
                h = unit(legs_pieces[-1][-1].q - legs_pieces[-1][-1].p)
            c = stop.half
            path.append(Piece("ext", stop.xy - c * h, stop.xy + c * h, stop=k, mid=stop.xy.copy()))
            if k < len(legs_pieces):
                pieces = legs_pieces[k]
                if opt.heading is None:  # free start: the first line begins at the stop
                    pieces = trim_start(pieces, c)
                if self.stops[k + 1].options[choice[k + 1]].heading is None:
                    pieces = trim_end(pieces, self.stops[k + 1].half)
                path += pieces
        return path

    def _shorten_run_in(self, stops: Sequence[Stop]) -> bool:
        """Halve the run-in of the first of ``stops`` that has one (no run-in below a tenth),
        with its options allowed again; False when none has a run-in left."""
        for stop in stops:
            if stop.run_in is not None and stop.run_in_scale > 0.0:
                stop.run_in_scale = 0.5 * stop.run_in_scale if stop.run_in_scale > 0.2 else 0.0
                stop.banned.clear()  # noted with its length by _note_run_ins
                return True
        return False

    def _can_extend(self, stop: Stop) -> bool:
        """Whether more ways through ``stop`` remain to be tried (a given heading is fixed)."""
        return not stop.extended and not (stop.kind == "start" and self.start_heading is not None)

    # ---- measure and fix

    def run(self) -> Track | Failure:
        """Steps 3 to 5 in rounds: choose, build the spline, measure it; apply one fix for
        the worst violation and go again, until the spline meets every bound (the track) or
        the fixes run out (a :class:`Failure` naming the place and why)."""
        last_problem = "nowhere near a zone"
        for _round in range(MAX_FIXES):
            solved = self._solve(self._params())
            if solved is None:
                break  # out of effort
            if isinstance(solved, _NoChoice):
                if self._more_ways(solved.stop):
                    continue
                return self._no_way(solved.stop, last_problem)
            spline = self._spline(*solved)
            problem = self._fix(spline)
            if isinstance(problem, _Stuck):
                a, b = self.stops[problem.leg], self.stops[problem.leg + 1]
                return Failure(
                    f"vehicle {self.vehicle_id}: no flyable way from {a.label} to {b.label} "
                    f"with turn radius {self.r_min:.0f} m and {self.safety:g} m clearance "
                    f"(every way tried comes {problem.where})"
                )
            if problem is None:
                self._note_turns(spline.path)
                self._note_run_ins(spline.choice)
                return self._track(spline)
            last_problem = problem
        near = min(self.stops, key=lambda s: float(np.hypot(*(s.xy - self.last_x))))
        return Failure(
            f"vehicle {self.vehicle_id}: no track near {near.label} "
            f"({near.xy[0]:.0f}, {near.xy[1]:.0f}) meets turn radius {self.r_min:.0f} m and "
            f"{self.safety:g} m clearance (the closest attempt comes {last_problem})"
        )

    def _more_ways(self, k: int) -> bool:
        """No option reaches stop k: try more headings at it or the stop before, else a
        shorter run-in; False when neither is left."""
        ends = [self.stops[k], self.stops[k - 1]]
        stop = next((s for s in ends if self._can_extend(s)), None)
        if stop is not None:
            stop.extended = True
            stop.banned.clear()
            self.notes.append(f"more headings tried at {stop.label}")
            return True
        return self._shorten_run_in(ends)

    def _no_way(self, k: int, last_problem: str) -> Failure:
        a, b = self.stops[k - 1], self.stops[k]
        return Failure(
            f"vehicle {self.vehicle_id}: no flyable way from {a.label} "
            f"({a.xy[0]:.0f}, {a.xy[1]:.0f}) to {b.label} ({b.xy[0]:.0f}, {b.xy[1]:.0f}) "
            f"with turn radius {self.r_min:.0f} m and {self.safety:g} m clearance "
            f"(every way tried comes {last_problem})"
        )

    def _spline(self, choice: list[int], legs_pieces: list[list[Piece]]) -> _Spline:
        """Step 4: the whole path of the choice, its control points, the spline sampled."""
        path = self._assemble(choice, legs_pieces)
        control, owner, stop_idx = control_points(path)
        u = bspline.sample_parameters(control, SAMPLES_PER_SPAN)
        pts = bspline.evaluate(control, u)
        kappa = bspline.curvature(control, u)
        return _Spline(path, choice, control, owner, stop_idx, u, pts, kappa)

    def _fix(self, s: _Spline) -> str | _Stuck | None:
        """Step 5: measure the spline and apply one fix for the worst violation. None when it
        meets every bound; else where the violation is (or :class:`_Stuck`: no fix left)."""
        if s.kappa.max() > 1.0 / self.r_min:
            i = int(s.kappa.argmax())
            self.curv_margin = max(TURN_MARGIN, 2.0 * self.curv_margin)
            self.notes.append(f"turn radii enlarged (margin {self.curv_margin:.0%})")
            return (
                f"turn radius {1 / s.kappa.max():.0f} m at ({s.pts[i, 0]:.0f}, {s.pts[i, 1]:.0f})"
            )
        if not self.zones:
            return None
        line = shapely.LineString(s.pts)
        gap = float(shapely.distance(line, self.union))
        if gap >= self.safety - CLEARANCE_TOL:
            return None
        return self._fix_clearance(s, line, gap)

    def _closest(
        self, s: _Spline, line: shapely.LineString
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The closest approach of the sampled polyline to the zones (exact, not just at the
        samples): the track point, the zone point, and the spline parameter there."""
        x, z = (
            np.asarray(c) for c in shapely.get_coordinates(shapely.shortest_line(line, self.union))
        )
        seg = np.hypot(*np.diff(s.pts, axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        i = int(
            np.clip(
                np.searchsorted(cum, shapely.line_locate_point(line, shapely.Point(x))),
                1,
                len(s.u) - 1,
            )
        )
        frac = (float(np.hypot(*(x - s.pts[i - 1]))) / seg[i - 1]) if seg[i - 1] > 0 else 0.0
        return x, z, s.u[i - 1] + frac * (s.u[i] - s.u[i - 1])

    def _fix_clearance(self, s: _Spline, line: shapely.LineString, gap: float) -> str | _Stuck:
        """Too close to a zone: ban the stop's choice where the track is a stop's own turn or
        straight; widen the safety circles where the spline dips inside one; else wrap the
        track about the zone point (or, where a wrap did not help, change the leg's ends)."""
        x, z, ux = self._closest(s, line)
        piece = s.path[s.owner[min(round(ux), len(s.owner) - 1)]]
        where = f"{gap:.0f} m from a zone at ({x[0]:.0f}, {x[1]:.0f})"
        self.last_x = x
        if piece.stop >= 0 or piece.kind == "ext":
            k = piece.stop
            self.stops[k].banned.add(s.choice[k])
            self.notes.append(f"heading at {self.stops[k].label} changed to keep clear of a zone")
            return where
        if gap > self.safety - 0.02 * self.safety and piece.kind == "arc":
            # The spline itself dips inside a safety circle: widen every safety circle.
            self.clear_margin = 2.0 * self.clear_margin + (self.safety - gap)
            self.notes.append("safety circles widened")
            return where
        m = piece.leg
        tangent_dir = unit(bspline.evaluate(s.control, np.array([ux]), 1)[0])
        side = 1 if cross(tangent_dir, z - x) > 0 else -1
        away = z - x
        if gap <= 1e-9 * max(1.0, float(np.abs(x).max())):
            z, away, side = self._way_round(m, x, tangent_dir)
        if any(float(np.hypot(*(w[1] - z))) < self.safety for w in self.wraps[m]):
            # A wrap here did not help (its circle could not be flown from the neighbouring
            # turns): change how the track passes the stops at either end of this leg instead.
            return self._change_leg_ends(m, x, s.choice, where)
        self.wraps[m].append((self._along(m, x), z, away, side))
        self.notes.append(f"track wrapped around a zone point at ({z[0]:.0f}, {z[1]:.0f})")
        return where

    def _change_leg_ends(self, m: int, x: np.ndarray, choice: list[int], where: str):
        """Another way through the stop at the nearer end of leg m (a banned choice, more
        headings, a shorter run-in), or :class:`_Stuck` when none is left."""
        ends = sorted((m, m + 1), key=lambda k: float(np.hypot(*(self.stops[k].xy - x))))
        for k in ends:
            stop = self.stops[k]
            if len(stop.options) > 1 and len(stop.banned) + 1 < len(stop.options):
                stop.banned.add(choice[k])
                self.notes.append(f"heading at {stop.label} changed to keep clear of a zone")
                return where
            if self._can_extend(stop):
                stop.extended = True
                stop.banned.clear()
                self.notes.append(f"more headings tried at {stop.label}")
                return where
        if self._shorten_run_in([self.stops[k] for k in ends]):
            return where
        return _Stuck(where, m)

    def _note_run_ins(self, choice: list[int]) -> None:
        """Note every task whose run-in a zone shortened: the autopilot may pass it farther
        off. (A run-in cut to half the distance from a close previous stop is not noted: the
        flight check says whether that task is missed.)"""
        for k, stop in enumerate(self.stops):
            if stop.run_in is None or stop.run_in_scale >= 1.0:
                continue
            opt = stop.options[choice[k]]
            got = self._pre(k, opt)
            want = stop.run_in(self._turn_in(k, opt))
            if got < 0.9 * want:
                self.notes.append(
                    f"run-in to {stop.label} shortened to {got:.0f} m of {want:.0f} m "
                    "(a zone in the way)"
                )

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

    def _way_round(
        self, m: int, x: np.ndarray, t: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """For a track crossing a zone at x (on leg m, direction t): the zone point to wrap
        around, the direction from the track to it, and the turn side. The route of the leg
        passes that zone safely: go round it the same way, about the zone point nearest the
        route. Without such a hint, go round where the zone sticks out least."""
        parts = shapely.get_parts(self.union)
        zone = parts[int(np.argmin(shapely.distance(parts, shapely.Point(x))))]
        route = shapely.LineString(self.legs[m])
        if float(shapely.distance(route, zone)) < 1.5 * self.safety:
            r, z = (
                np.asarray(c) for c in shapely.get_coordinates(shapely.shortest_line(route, zone))
            )
            s = float(shapely.line_locate_point(route, shapely.Point(r)))
            ahead = np.asarray(
                shapely.get_coordinates(route.interpolate(min(s + 1.0, route.length)))
            )[0]
            behind = np.asarray(shapely.get_coordinates(route.interpolate(max(s - 1.0, 0.0))))[0]
            side = 1 if cross(ahead - behind, z - r) > 0 else -1
            return z, z - r, side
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

    def _track(self, s: _Spline) -> Track:
        """The track of spline ``s``: its samples, exact at the stops, and what was measured."""
        pts, u, stop_idx, kmax = s.pts, s.u, s.stop_idx, float(s.kappa.max())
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


@dataclass(frozen=True)
class _NoChoice:
    stop: int  # the first stop no option reaches


@dataclass(frozen=True)
class _Stuck:
    where: str
    leg: int  # the leg no fix is left for


_Solved = tuple[list[int], list[list[Piece]]]  # the option per stop, the pieces per leg


@dataclass(frozen=True, eq=False)
class _Spline:
    """One round's path (its pieces and the choice they come from) and its sampled spline."""

    path: list[Piece]
    choice: list[int]
    control: np.ndarray
    owner: list[int]
    stop_idx: list[int]
    u: np.ndarray
    pts: np.ndarray
    kappa: np.ndarray
