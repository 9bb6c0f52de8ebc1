"""Property tests of path prediction on random scenes (hypothesis draws the scene's seed and size).

Raw zones (clearance 0) are checked against extremitypathfinder, an independent exact solver;
grown zones against the clearance they promise.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from extremitypathfinder import PolygonEnvironment
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from planner.errors import UnreachableError
from planner.paths import PathPlanner

SIZE = 100.0
SETTINGS = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


def random_zones(rng: np.random.Generator, n: int, disjoint: bool) -> list[list[tuple]]:
    """Star-shaped polygons (convex and concave), pairwise apart when ``disjoint``."""
    zones: list[list[tuple]] = []
    polys: list[Polygon] = []
    for _ in range(200):
        if len(zones) == n:
            break
        centre = rng.uniform(0, SIZE, 2)
        k = int(rng.integers(3, 9))
        angle = np.sort(rng.uniform(0, 2 * np.pi, k))
        radius = rng.uniform(3, 14) * (rng.uniform(0.35, 1.0, k) if rng.random() < 0.5 else 1)
        pts = centre + np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
        poly = Polygon(pts)
        if not poly.is_valid or poly.area < 2:
            continue
        if disjoint and any(poly.distance(q) < 0.5 for q in polys):
            continue
        zones.append([tuple(p) for p in pts])
        polys.append(poly)
    return zones


def free_points(rng, zones, m: int, clearance: float) -> list[tuple[float, float]]:
    raw = shapely.union_all([Polygon(z) for z in zones])
    out: list[tuple[float, float]] = []
    while len(out) < m:
        p = rng.uniform(-5, SIZE + 5, 2)
        if raw.distance(shapely.Point(p)) >= clearance + 1e-6:
            out.append((float(p[0]), float(p[1])))
    return out


def crosses_interior(points: np.ndarray, raw) -> bool:
    """The polyline enters a zone's interior deeper than float noise."""
    core = raw.buffer(-1e-7, join_style="mitre")
    return bool(shapely.LineString(points).intersects(core)) if len(points) > 1 else False


scenes = st.tuples(st.integers(0, 2**31), st.integers(1, 9), st.integers(2, 7))


@SETTINGS
@given(scenes)
def test_raw_lengths_match_extremitypathfinder(scene):
    seed, n_zones, n_points = scene
    rng = np.random.default_rng(seed)
    zones = random_zones(rng, n_zones, disjoint=True)
    pts = free_points(rng, zones, n_points, 0.0)
    planner = PathPlanner(zones)
    costs = planner.cost_matrix(pts)
    env = PolygonEnvironment()
    boundary = [(-50.0, -50.0), (SIZE + 50, -50.0), (SIZE + 50, SIZE + 50), (-50.0, SIZE + 50)]
    holes = [
        np.asarray(shapely.orient_polygons(Polygon(z), exterior_cw=True).exterior.coords)[:-1]
        for z in zones
    ]
    env.store(boundary, holes, validate=False)
    raw = shapely.union_all([Polygon(z) for z in zones])
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            _, reference = env.find_shortest_path(pts[i], pts[j])
            assert costs.lengths[i, j] == pytest.approx(reference, rel=1e-9)
            route = costs.route(i, j)
            assert not crosses_interior(route.points, raw)
            assert planner.route(pts[i], pts[j]).length == pytest.approx(reference, rel=1e-9)


@SETTINGS
@given(scenes, st.floats(1.0, 3.0))
def test_lambda_one_equals_dijkstra_and_weighted_is_bounded(scene, lam):
    seed, n_zones, n_points = scene
    rng = np.random.default_rng(seed)
    zones = random_zones(rng, n_zones, disjoint=False)  # overlapping zones merge
    pts = free_points(rng, zones, n_points, 0.0)
    planner = PathPlanner(zones)
    costs = planner.cost_matrix(pts)
    raw = shapely.union_all([Polygon(z) for z in zones])
    for i in range(len(pts)):
        for j in range(len(pts)):
            if not np.isfinite(costs.lengths[i, j]):
                with pytest.raises(UnreachableError):
                    planner.route(pts[i], pts[j])
                continue
            exact = planner.route(pts[i], pts[j])
            assert exact.length == pytest.approx(costs.lengths[i, j], rel=1e-12, abs=1e-12)
            greedy = planner.route(pts[i], pts[j], lam=lam)
            assert exact.length - 1e-9 <= greedy.length <= lam * exact.length + 1e-9
            assert not crosses_interior(greedy.points, raw)


@SETTINGS
@given(scenes, st.floats(0.5, 4.0))
def test_clearance_routes_keep_their_distance(scene, d):
    seed, n_zones, n_points = scene
    rng = np.random.default_rng(seed)
    zones = random_zones(rng, n_zones, disjoint=False)
    pts = free_points(rng, zones, n_points, d)
    # Points exactly at the clearance from a zone corner, some in circumscribed caps.
    corner = np.array(zones[0][0])
    raw = shapely.union_all([Polygon(z) for z in zones])
    for bearing in rng.uniform(0, 2 * np.pi, 4):
        p = corner + d * np.array([np.cos(bearing), np.sin(bearing)])
        if raw.distance(shapely.Point(p)) >= d * (1 - 1e-12):
            pts.append((float(p[0]), float(p[1])))
    planner = PathPlanner(zones, clearance=d, keep_free=pts)
    costs = planner.cost_matrix(pts)
    exact_raw = PathPlanner(zones).cost_matrix(pts).lengths
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            if not np.isfinite(costs.lengths[i, j]):
                with pytest.raises(UnreachableError):
                    planner.route(pts[i], pts[j])
                continue
            route = costs.route(i, j)
            assert raw.distance(shapely.LineString(route.points)) >= d - 1e-6
            assert costs.lengths[i, j] >= exact_raw[i, j] - 1e-9
            assert planner.route(pts[i], pts[j]).length == pytest.approx(
                costs.lengths[i, j], rel=1e-12
            )
