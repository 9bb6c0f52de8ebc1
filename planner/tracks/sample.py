"""Sampling a track into waypoints: as few as keep the polyline within a tolerance of the curve.

Waypoints are chosen among the track's dense samples; the start, every task and the end are
always waypoints. Between two of those, a greedy *farthest reach* walk picks, from the current
waypoint i, the farthest sample j such that every sample between i and j lies within
``max_deviation`` of the segment i-j (all candidates of a window are tested at once). When
feasibility is hereditary (a sub-chord of a feasible chord is feasible, true on arcs of one
sign and on straight runs) greedy farthest reach is optimal; on S-bends it may use one more
waypoint than the optimum (the tests compare it with an exact dynamic programme). A section
that ends on a task is walked backwards from the task, so the waypoint leg into each task is
the longest chord ending there (it covers the track's run-in, see :mod:`planner.tracks.turns`).
"""

from __future__ import annotations

import itertools

import numpy as np

from planner.tracks.track import Track


def segment_deviation(points: np.ndarray, i: int, js: np.ndarray) -> np.ndarray:
    """For each j in ``js`` (> i): the largest distance of points[i+1 : j] to segment i-j."""
    w = int(js.max()) - i
    a = points[i]
    inner = points[i + 1 : i + w]  # candidates' interior points, k = i+1 .. i+w-1
    b = points[js]  # (J, 2)
    ab = b - a  # (J, 2)
    ak = inner - a  # (K, 2)
    ab2 = np.einsum("jd,jd->j", ab, ab)
    t = np.clip((ak @ ab.T) / np.where(ab2 > 0, ab2, 1.0), 0.0, 1.0)  # (K, J)
    px = a[0] + t * ab[:, 0] - inner[:, :1]
    py = a[1] + t * ab[:, 1] - inner[:, 1:]
    dist = np.hypot(px, py)
    k_index = np.arange(i + 1, i + w)[:, None]
    dist = np.where(k_index < js[None, :], dist, 0.0)
    return dist.max(axis=0) if len(inner) else np.zeros(len(js))


def _section(points: np.ndarray, start: int, stop: int, tol: float) -> list[int]:
    """Greedy farthest-reach waypoint indices after ``start`` up to and including ``stop``."""
    chosen = []
    i = start
    while i < stop:
        window = 64
        while True:
            hi = min(stop, i + window)
            js = np.arange(i + 1, hi + 1)
            ok = segment_deviation(points, i, js) <= tol
            best = int(js[np.nonzero(ok)[0][-1]]) if ok.any() else i + 1
            if best < hi or hi == stop:
                break
            window *= 2
        chosen.append(best)
        i = best
    return chosen


def sample_waypoints(track: Track, max_deviation: float) -> tuple[np.ndarray, tuple[int, ...]]:
    """Waypoints (w, 2) along ``track`` and the index of the waypoint on each task.

    The first waypoint is the start, the last the track's end; one sits exactly on every task;
    every dense sample of the curve lies within ``max_deviation`` of the polyline segment
    between the waypoints around it.
    """
    pts = np.asarray(track.points, dtype=float)
    fixed = sorted({0, *track.task_indices, len(pts) - 1})
    tasks = set(track.task_indices)
    idx = [0]
    for a, b in itertools.pairwise(fixed):
        if b in tasks:
            # Into a task, walk back from it: its leg is then the longest chord ending on
            # it, the whole run-in and more, so the autopilot has the longest straight to
            # settle on before the task (a waypoint inside the run-in would restart its
            # transient).
            back = _section(pts[a : b + 1][::-1], 0, b - a, max_deviation)
            idx += [*sorted(b - k for k in back[:-1]), b]
        else:
            idx += _section(pts, a, b, max_deviation)
    position = {k: n for n, k in enumerate(idx)}
    return pts[idx].copy(), tuple(position[k] for k in track.task_indices)
