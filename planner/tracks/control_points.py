"""Control points of the cubic B-spline from a path of lines and arcs (paper section 4).

The paper makes the spline pass through the start, each task and the end with "extension
points": three collinear control points ``X - c h, X, X + c h`` put the curve exactly on X with
heading h (:mod:`planner.tracks.bspline`). Everything between two such triples is resampled here.
"""

from __future__ import annotations

import math

import numpy as np

from planner.tracks.arcs import Piece, piece_length, point_on


def control_points(path: list[Piece]) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Control points, the piece each came from, and the control index of every stop.

    Each stop gives its extension triple ``X - c h, X, X + c h``. Between two stops the path
    is resampled at a uniform arc-length step close to c (at most ``step`` of angle on any
    arc): a uniform cubic B-spline over evenly spaced control points follows them with
    curvature close to theirs, whereas mixed spacings (a tiny arc next to a long line) make
    curvature spikes. Deep inside long lines the points are dropped (collinear runs stay
    straight whatever their spacing).
    """
    pts: list[np.ndarray] = []
    owner: list[int] = []
    stops: list[int] = []
    run: list[int] = []  # indices of the pieces between two extension lines

    def flush(spacing: float) -> None:
        if not run:
            return
        lengths = np.array([piece_length(path[i]) for i in run])
        total = float(lengths.sum())
        n = max(1, math.ceil(total / spacing - 1e-9))
        s_all = total * np.arange(1, n) / n
        ends = np.concatenate([[0.0], np.cumsum(lengths)])
        which = np.clip(np.searchsorted(ends, s_all, side="right") - 1, 0, len(run) - 1)
        step = total / n
        for s_i, w in zip(s_all, which, strict=True):
            piece = path[run[w]]
            local = s_i - ends[w]
            if piece.kind == "line" and min(local, lengths[w] - local) > 2.5 * step:
                continue
            pts.append(point_on(piece, local))
            owner.append(run[w])
        run.clear()

    for i, p in enumerate(path):
        if p.kind == "ext":
            flush(float(np.hypot(*(p.q - p.p))) / 2)
            for q in (p.p, p.mid, p.q):
                pts.append(q)
                owner.append(i)
            stops.append(len(pts) - 2)
        else:
            run.append(i)
    return np.array(pts), np.array(owner), stops
