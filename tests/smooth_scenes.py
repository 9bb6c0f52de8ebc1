"""Random scenes for the smoothing property tests: zones, stops, routes from PathPlanner.

Whole random scenarios (for flight tests and benchmarks) are planner.synthetic's."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import shapely

from planner.errors import UnreachableError
from planner.paths import PathPlanner


@dataclass
class Scene:
    zones: list[shapely.Polygon]
    stops: np.ndarray  # start, tasks (, home)
    legs: list[np.ndarray]
    r_min: float
    safety: float
    heading: tuple[float, float] | None
    return_home: bool


def random_scene(seed: int, rmin_factor: tuple[float, float] = (0.2, 2.5)) -> Scene | None:
    """A random scene, or None when its stops cannot be connected (enclosed by zones)."""
    rng = np.random.default_rng(seed)
    safety = float(rng.uniform(100.0, 1000.0))
    r_min = safety * float(rng.uniform(*rmin_factor))
    size = 30.0 * safety
    zones = []
    for _ in range(int(rng.integers(1, 4))):
        centre = rng.uniform(0.2 * size, 0.8 * size, 2)
        radius = safety * rng.uniform(1.0, 4.0)
        ang = np.sort(rng.uniform(0, 2 * np.pi, int(rng.integers(3, 8))))
        pts = centre + radius * np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(
            0.5, 1.0, (len(ang), 1)
        )
        hull = shapely.MultiPoint(pts).convex_hull
        if isinstance(hull, shapely.Polygon) and hull.area > 0:
            zones.append(hull)
    union = shapely.union_all(zones)
    stops = []
    while len(stops) < int(rng.integers(3, 6)):
        p = rng.uniform(0, size, 2)
        if shapely.distance(shapely.Point(p), union) >= 1.01 * safety:
            stops.append(p)
    return_home = bool(rng.integers(0, 2))
    if return_home:
        stops.append(stops[0])
    stops = np.array(stops)
    planner = PathPlanner(
        [list(z.exterior.coords)[:-1] for z in zones], clearance=safety, keep_free=stops
    )
    try:
        legs = [planner.route(a, b).points for a, b in itertools.pairwise(stops)]
    except UnreachableError:
        return None
    heading = None
    if rng.integers(0, 3):
        a = float(rng.uniform(0, 2 * np.pi))
        heading = (float(np.cos(a)), float(np.sin(a)))
    return Scene(zones, stops, legs, r_min, safety, heading, return_home)


def measure_track(points: np.ndarray, zones, windows: tuple[int, ...] = (1, 8, 64)) -> dict:
    """Measured on the samples, independently of planner.tracks.track's check: the largest turning
    rate (1/m, total heading change over a run of segments / the arc length between their
    midpoints, for several run lengths), the least distance (m) of the polyline to each raw
    zone taken alone, and the first direction (unit vector)."""
    pts = np.asarray(points, dtype=float)
    seg = np.diff(pts, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    seg, length = seg[length > 0], length[length > 0]
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    turn = np.abs(np.diff(heading))  # at each interior sample
    between = (length[:-1] + length[1:]) / 2  # arc from one segment's midpoint to the next
    rate = 0.0
    for w in windows:
        if len(turn) < w:
            continue
        c_turn = np.concatenate([[0.0], np.cumsum(turn)])
        c_arc = np.concatenate([[0.0], np.cumsum(between)])
        rate = max(rate, float(np.max((c_turn[w:] - c_turn[:-w]) / (c_arc[w:] - c_arc[:-w]))))
    line = shapely.LineString(pts)
    clearance = min(
        (float(line.distance(shapely.Polygon(getattr(z, "polygon", z)))) for z in zones),
        default=float("inf"),
    )
    return {"rate": rate, "clearance": clearance, "first": seg[0] / length[0]}


def assert_measured_flyable(points, r_min, safety, zones, tasks, heading=None) -> None:
    """The guarantees re-measured by :func:`measure_track` (slack: chord vs arc rounding)."""
    m = measure_track(points, zones)
    assert m["rate"] <= 1.001 / r_min, f"turn radius {1 / m['rate']:.1f} m < r_min {r_min}"
    assert m["clearance"] >= safety - 1e-6, f"{m['clearance']:.2f} m from a zone < {safety}"
    for task in np.asarray(tasks, dtype=float).reshape(-1, 2):
        assert float(np.min(np.hypot(*(np.asarray(points) - task).T))) < 1.0
    if heading is not None:
        h = np.asarray(heading, dtype=float)
        assert float(m["first"] @ h / np.linalg.norm(h)) > np.cos(1e-3)
