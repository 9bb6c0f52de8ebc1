"""A vehicle's flyable track, and the check every track passes before it is written.

:class:`Track` carries the dense samples of the smoothed curve (fine enough that a polyline
through them is within centimetres of the curve) and what was measured on it.
:func:`check_track` re-measures a track independently of how it was built (discrete curvature
of consecutive samples, polyline distance to the raw zones, distance to each task) and lists
every violated guarantee.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely

#: Relative slack on curvature <= 1 / r_min (rounding only; the smoothing keeps a real margin).
CURVATURE_REL_TOL = 1e-6
#: Absolute slack on clearance >= safety_distance, m.
CLEARANCE_TOL = 1e-6
#: How close the curve must pass to each task, m.
TASK_TOL = 1.0
#: Largest angle between the track's first direction and the requested start heading, rad.
HEADING_TOL = 1e-3


@dataclass(frozen=True, eq=False)
class Track:
    """The smoothed curve of one vehicle, in local metres."""

    vehicle_id: str
    points: np.ndarray  # (n, 2) dense samples of the curve
    task_indices: tuple[int, ...]  # index into points of each task, in visiting order
    length: float  # arc length, m
    leg_lengths: tuple[float, ...]  # start->task1, task1->task2, ... (, last task->home)
    max_curvature: float  # 1/m, measured
    min_clearance: float  # m, measured distance to the raw zones (inf without zones)
    notes: tuple[str, ...] = ()  # fixes applied while smoothing
    predicted_length: float = math.nan  # length of the route it smooths, m


def zone_polygons(zones: Sequence) -> list[shapely.Polygon]:
    """Shapely polygons from Scenario zones, shapely polygons or vertex sequences."""
    out = []
    for z in zones:
        if isinstance(z, shapely.Polygon):
            out.append(z)
        else:
            out.append(shapely.Polygon(getattr(z, "polygon", z)))
    return out


def discrete_curvature(points: np.ndarray) -> np.ndarray:
    """Menger curvature (1/m) of each interior sample: 1 / radius of the circle through it and
    its neighbours (exact on circles, zero on straight runs)."""
    a, b, c = points[:-2], points[1:-1], points[2:]
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    la, lb, lc = (np.hypot(v[:, 0], v[:, 1]) for v in (ab, bc, ca))
    with np.errstate(divide="ignore", invalid="ignore"):
        k = 2.0 * np.abs(cross) / (la * lb * lc)
    return np.where(la * lb * lc > 0, k, np.inf)


def point_clearance(points: np.ndarray, zones: Sequence[shapely.Polygon]) -> np.ndarray:
    """Distance (m) of each point to the nearest raw zone (inf without zones)."""
    if not zones:
        return np.full(len(points), np.inf)
    union = shapely.union_all(list(zones))
    return shapely.distance(shapely.points(points), union)


def polyline_clearance(points: np.ndarray, zones: Sequence[shapely.Polygon]) -> float:
    """Exact distance (m) of the polyline through ``points`` to the nearest raw zone."""
    if not zones:
        return math.inf
    geom = shapely.LineString(points) if len(points) > 1 else shapely.Point(points[0])
    return float(shapely.distance(geom, shapely.union_all(list(zones))))


def check_track(
    track: Track,
    *,
    r_min: float,
    safety_distance: float,
    zones: Sequence,
    task_points: Sequence[tuple[float, float]] | np.ndarray,
    start_heading: tuple[float, float] | None = None,
) -> list[str]:
    """Every guarantee ``track`` violates, as one sentence each (empty when it is flyable).

    Checks: curvature <= 1 / r_min on the samples, the polyline through the samples keeps
    ``safety_distance`` from every raw zone, sample ``task_indices[m]`` is within 1 m of task m,
    and the first direction matches ``start_heading`` when given.
    """
    problems: list[str] = []
    pts = np.asarray(track.points, dtype=float)
    who = f"vehicle {track.vehicle_id}"
    if len(pts) < 1 or not np.all(np.isfinite(pts)):
        return [f"{who}: track has no finite samples"]
    kappa = discrete_curvature(pts)
    if len(kappa) and kappa.max() > (1.0 + CURVATURE_REL_TOL) / r_min:
        i = int(kappa.argmax()) + 1
        problems.append(
            f"{who}: turn radius {1.0 / kappa.max():.1f} m < r_min {r_min:.1f} m "
            f"at ({pts[i, 0]:.0f}, {pts[i, 1]:.0f})"
        )
    polys = zone_polygons(zones)
    clearance = polyline_clearance(pts, polys)
    if clearance < safety_distance - CLEARANCE_TOL:
        d = point_clearance(pts, polys)
        i = int(d.argmin())
        problems.append(
            f"{who}: passes {clearance:.1f} m from a no-fly zone (< {safety_distance:g} m) "
            f"near ({pts[i, 0]:.0f}, {pts[i, 1]:.0f})"
        )
    tasks = np.asarray(task_points, dtype=float).reshape(-1, 2)
    if len(tasks) != len(track.task_indices):
        problems.append(f"{who}: {len(track.task_indices)} task samples for {len(tasks)} tasks")
    else:
        for m, (idx, task) in enumerate(zip(track.task_indices, tasks, strict=True)):
            miss = float(np.hypot(*(pts[idx] - task)))
            if miss > TASK_TOL:
                problems.append(
                    f"{who}: passes {miss:.2f} m from its task #{m + 1} at "
                    f"({task[0]:.0f}, {task[1]:.0f})"
                )
        if any(b < a for a, b in itertools.pairwise(track.task_indices)):
            problems.append(f"{who}: task samples are not in visiting order")
    if start_heading is not None and len(pts) > 1:
        h = np.asarray(start_heading, dtype=float)
        first = pts[1] - pts[0]
        cos = float(first @ h / (np.linalg.norm(first) * np.linalg.norm(h)))
        if math.acos(min(1.0, max(-1.0, cos))) > HEADING_TOL:
            problems.append(f"{who}: does not leave its start along heading {tuple(h)}")
    return problems
