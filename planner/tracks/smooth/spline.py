"""Step 4, control points: the whole path of a choice (each stop's extension line, then the
legs' pieces), its control points, the B-spline sampled, and the track it makes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import planner.tracks.bspline as bspline
from planner.tracks.arcs import Piece, trim_end, trim_start, unit
from planner.tracks.control_points import control_points
from planner.tracks.smooth.state import SAMPLES_PER_SPAN, Rounds, Smoothing
from planner.tracks.track import Track, polyline_clearance


@dataclass(frozen=True, eq=False)
class Spline:
    """One round's path (its pieces and the choice they come from) and its sampled spline."""

    path: list[Piece]
    choice: list[int]
    control: np.ndarray
    owner: list[int]
    stop_idx: list[int]
    u: np.ndarray
    pts: np.ndarray
    kappa: np.ndarray


@dataclass(frozen=True, eq=False)
class Smoothed:
    """A spline's track, and the sample index of each stop on it."""

    track: Track
    stop_samples: list[int]


def spline(st: Rounds, choice: list[int], legs_pieces: list[list[Piece]]) -> Spline:
    """Step 4: the whole path of the choice, its control points, the spline sampled."""
    path = _assemble(st, choice, legs_pieces)
    control, owner, stop_idx = control_points(path)
    u = bspline.sample_parameters(control, SAMPLES_PER_SPAN)
    pts = bspline.evaluate(control, u)
    kappa = bspline.curvature(control, u)
    return Spline(path, choice, control, owner, stop_idx, u, pts, kappa)


def _assemble(st: Rounds, choice: list[int], legs_pieces: list[list[Piece]]) -> list[Piece]:
    """Whole path: extension line through each stop, then the legs' pieces."""
    path: list[Piece] = []
    for k, stop in enumerate(st.stops):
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
            if st.stops[k + 1].options[choice[k + 1]].heading is None:
                pieces = trim_end(pieces, st.stops[k + 1].half)
            path += pieces
    return path


def spline_track(inp: Smoothing, st: Rounds, s: Spline) -> Smoothed:
    """The track of spline ``s``: its samples, exact at the stops, and what was measured."""
    pts, u, stop_idx, kmax = s.pts, s.u, s.stop_idx, float(s.kappa.max())
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.searchsorted(u, np.asarray(stop_idx, dtype=float))
    stop_samples = [int(a) for a in at]
    task_at = tuple(int(a) for a in at[1 : 1 + inp.n_tasks])
    leg_lengths = tuple(float(x) for x in np.diff(cum[at]))
    predicted = float(sum(np.hypot(*np.diff(leg, axis=0).T).sum() for leg in inp.legs))
    pts = pts.copy()
    pts[at] = [s.xy for s in st.stops]  # exact up to rounding already; make it exact
    track = Track(
        vehicle_id=inp.vehicle_id,
        points=pts,
        task_indices=task_at,
        length=float(cum[-1]),
        leg_lengths=leg_lengths,
        max_curvature=kmax,
        min_clearance=polyline_clearance(pts, inp.zones),
        notes=tuple(dict.fromkeys(st.notes)),
        predicted_length=predicted,
    )
    return Smoothed(track, stop_samples)
