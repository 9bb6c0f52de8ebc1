"""Random scenes for the smoothing property tests: zones, stops, routes from PathPlanner."""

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
