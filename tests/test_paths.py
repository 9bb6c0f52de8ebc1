"""Path prediction: hand-checked geometry, degenerate cases, scenario matrices, `mavplan route`."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from click.testing import CliRunner

from groundstation.cli import main
from planner.errors import UnreachableError
from planner.paths import (
    PathPlanner,
    cost_matrix,
    scenario_planner,
    unreachable_message,
)
from planner.scenario import MissionSettings, NoFlyZone, Origin, Scenario, Task, Vehicle
from tests.conftest import MISSIONS

SQUARE = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]


def clearance(points: np.ndarray, zones) -> float:
    raw = shapely.union_all([shapely.Polygon(z) for z in zones])
    return float(shapely.distance(raw, shapely.LineString(points)))


def test_around_a_square_exact_length():
    planner = PathPlanner([SQUARE])
    route = planner.route((-5.0, 5.0), (15.0, 5.0))
    assert route.length == pytest.approx(2 * math.hypot(5, 5) + 10, rel=1e-12)
    assert route.points.shape == (4, 2)
    assert {tuple(p) for p in route.points[1:-1]} in ({(0, 10), (10, 10)}, {(0, 0), (10, 0)})


def test_straight_line_when_visible_and_along_an_edge():
    planner = PathPlanner([SQUARE])
    assert planner.route((-5.0, -1.0), (15.0, -1.0)).length == pytest.approx(20.0)
    # Running exactly along the bottom edge is allowed (touching is not crossing).
    along = planner.route((-5.0, 0.0), (15.0, 0.0))
    assert along.length == pytest.approx(20.0, rel=1e-12)
    assert len(along.points) == 2


def test_collinear_vertices_change_nothing():
    dense = [(0.0, 0.0), (5.0, 0.0), (10.0, 0.0), (10.0, 5.0), (10.0, 10.0), (5.0, 10.0), (0, 10)]
    pairs = [((-5.0, 5.0), (15.0, 5.0)), ((-3.0, -4.0), (14.0, 13.0)), ((5.0, -2.0), (5.0, 12.0))]
    for a, b in pairs:
        assert PathPlanner([dense]).route(a, b).length == pytest.approx(
            PathPlanner([SQUARE]).route(a, b).length, rel=1e-12
        )


def test_points_on_a_vertex_and_on_an_edge():
    planner = PathPlanner([SQUARE])
    # From a vertex straight outward.
    assert planner.route((10.0, 10.0), (-5.0, 15.0)).length == pytest.approx(math.hypot(15, 5))
    # From the middle of the right edge to the far side: up the edge, across the top, down.
    route = planner.route((10.0, 5.0), (-5.0, 5.0))
    assert route.length == pytest.approx(5 + 10 + math.hypot(5, 5), rel=1e-12)
    # Straight through the square is never allowed, even between two boundary points.
    assert planner.route((10.0, 5.0), (0.0, 5.0)).length == pytest.approx(20.0, rel=1e-12)
    # A diagonal between two vertices of the same polygon goes around it.
    assert planner.route((0.0, 0.0), (10.0, 10.0)).length == pytest.approx(20.0, rel=1e-12)


def test_zones_sharing_an_edge_are_one_obstacle():
    right = [(10.0, 0.0), (20.0, 0.0), (20.0, 10.0), (10.0, 10.0)]
    planner = PathPlanner([SQUARE, right])
    route = planner.route((-1.0, 5.0), (21.0, 5.0))
    assert route.length == pytest.approx(2 * math.hypot(1, 5) + 20, rel=1e-12)


def test_zones_touching_at_a_vertex():
    upper = [(10.0, 10.0), (20.0, 10.0), (20.0, 20.0), (10.0, 20.0)]
    a, b = (12.0, 5.0), (8.0, 15.0)  # the straight segment passes exactly through (10, 10)
    # Raw zones: the zero-width gap can be grazed (no interior is crossed).
    assert PathPlanner([SQUARE, upper]).route(a, b).length == pytest.approx(math.hypot(4, 10))
    # With a clearance the gap is closed and the route goes around.
    safe = PathPlanner([SQUARE, upper], clearance=1.0).route(a, b)
    assert safe.length > math.hypot(4, 10) + 10
    assert clearance(safe.points, [SQUARE, upper]) >= 1.0 - 1e-6


def test_start_equals_goal():
    planner = PathPlanner([SQUARE], clearance=2.0)
    route = planner.route((20.0, 20.0), (20.0, 20.0))
    assert route.length == 0.0
    assert route.points.shape == (2, 2)
    costs = planner.cost_matrix([(20.0, 20.0), (20.0, 20.0), (-5.0, 5.0)])
    assert costs.lengths[0, 1] == 0.0
    assert np.all(np.diag(costs.lengths) == 0.0)


def test_point_inside_a_zone_is_unreachable():
    planner = PathPlanner([SQUARE])
    with pytest.raises(UnreachableError, match="inside a no-fly zone"):
        planner.route((5.0, 5.0), (20.0, 20.0))
    costs = planner.cost_matrix([(5.0, 5.0), (20.0, 20.0), (-5.0, -5.0)])
    assert np.isinf(costs.lengths[0, 1:]).all() and np.isinf(costs.lengths[1:, 0]).all()
    assert np.isfinite(costs.lengths[1:, 1:]).all()
    with pytest.raises(UnreachableError):
        costs.route(0, 1)


def test_clearance_closes_a_narrow_passage():
    left = [(0.0, 0.0), (10.0, 0.0), (10.0, 30.0), (0.0, 30.0)]
    right = [(13.0, 0.0), (23.0, 0.0), (23.0, 30.0), (13.0, 30.0)]  # 3 m gap
    a, b = (11.5, -5.0), (11.5, 35.0)
    assert PathPlanner([left, right], clearance=1.4).route(a, b).length == pytest.approx(40.0)
    narrow = PathPlanner([left, right], clearance=1.6).route(a, b)
    assert narrow.length > 50.0
    assert clearance(narrow.points, [left, right]) >= 1.6 - 1e-6


def test_clearance_arc_is_circumscribed_and_close_to_exact():
    d = 2.0
    planner = PathPlanner([SQUARE], clearance=d)
    route = planner.route((-10.0, 5.0), (20.0, 5.0))
    # Exact buffered path: tangent to the radius-d circles around the two top corners.
    c1, a = np.array([0.0, 10.0]), np.array([-10.0, 5.0])
    dist = np.linalg.norm(c1 - a)
    tangent = math.sqrt(dist**2 - d**2)
    turn = math.atan2(5, 10) + math.asin(d / dist)  # heading change at each corner
    exact = 2 * tangent + 10 + 2 * d * turn
    assert clearance(route.points, [SQUARE]) >= d - 1e-9
    assert exact <= route.length <= exact * 1.003


def test_point_in_a_circumscribed_cap_is_reachable():
    d, step = 3.0, 15.0
    # Bearing of the middle of an arc step around the corner (10, 10): the circumscribed vertex
    # is there at radius d / cos(7.5 deg), so a point at exactly d lies inside the polygon.
    bearing = math.radians(step / 2)
    p = (10.0 + d * math.cos(bearing), 10.0 + d * math.sin(bearing))
    planner = PathPlanner([SQUARE], clearance=d, max_step_deg=step)
    assert shapely.contains_xy(planner.obstacles.geometry, *p)
    route = planner.route(p, (-10.0, -10.0))
    assert math.isfinite(route.length)
    assert clearance(route.points, [SQUARE]) >= d - 1e-6
    costs = planner.cost_matrix([p, (-10.0, -10.0), (25.0, -5.0)])
    assert np.isfinite(costs.lengths).all()
    assert costs.lengths[0, 1] == pytest.approx(route.length, rel=1e-12)


def test_lambda_above_one_bounded():
    zones = [SQUARE, [(20.0, -5.0), (30.0, -5.0), (30.0, 20.0), (20.0, 20.0)]]
    planner = PathPlanner(zones)
    best = planner.route((-5.0, 5.0), (40.0, 3.0)).length
    greedy = planner.route((-5.0, 5.0), (40.0, 3.0), lam=3.0).length
    assert best <= greedy <= 3.0 * best
    with pytest.raises(ValueError):
        planner.route((-5.0, 5.0), (40.0, 3.0), lam=0.5)


def _enclosed_scenario() -> Scenario:
    # Four walls around (50, 50), touching at the corners: task "trapped" is enclosed.
    walls = [
        [(30.0, 30.0), (70.0, 30.0), (70.0, 34.0), (30.0, 34.0)],
        [(66.0, 30.0), (70.0, 30.0), (70.0, 70.0), (66.0, 70.0)],
        [(30.0, 66.0), (70.0, 66.0), (70.0, 70.0), (30.0, 70.0)],
        [(30.0, 30.0), (34.0, 30.0), (34.0, 70.0), (30.0, 70.0)],
    ]
    return Scenario(
        name="enclosed",
        origin=Origin(47.0, 8.0),
        safety_distance=1.0,
        mission=MissionSettings(),
        vehicles=(Vehicle("v", (0.0, 0.0), speed=20.0, max_turn_rate=20.0),),
        tasks=(Task("open", (90.0, 90.0), score=1.0), Task("trapped", (50.0, 50.0), score=1.0)),
        zones=tuple(NoFlyZone(str(k), tuple(w)) for k, w in enumerate(walls)),
    )


def test_enclosed_task_is_inf_and_named():
    scenario = _enclosed_scenario()
    costs = cost_matrix(scenario)
    assert np.isfinite(costs.lengths[0, 1])
    assert np.isinf(costs.lengths[0, 2]) and np.isinf(costs.lengths[2, 1])
    assert costs.lengths[2, 2] == 0.0
    message = unreachable_message(scenario, costs)
    assert message is not None and "trapped" in message and "open" not in message
    with pytest.raises(UnreachableError):
        scenario_planner(scenario).route((0.0, 0.0), (50.0, 50.0))


def test_paper_matrix_consistent_with_routes(paper_scenario):
    costs = cost_matrix(paper_scenario)
    planner = scenario_planner(paper_scenario)
    pts = paper_scenario.points
    zones = [z.polygon for z in paper_scenario.zones]
    lengths = costs.lengths
    assert lengths.shape == (16, 16)
    assert np.isfinite(lengths).all() and np.allclose(lengths, lengths.T, rtol=0, atol=0)
    straight = np.hypot(*(np.array(pts)[:, None] - np.array(pts)[None]).transpose(2, 0, 1))
    assert (lengths >= straight - 1e-6).all()
    assert unreachable_message(paper_scenario, costs) is None
    for i in range(16):
        for j in range(16):
            route = costs.route(i, j)
            poly_len = float(np.hypot(*np.diff(route.points, axis=0).T).sum())
            assert poly_len == pytest.approx(lengths[i, j], rel=1e-12, abs=1e-9)
            assert tuple(route.points[0]) == pts[i] and tuple(route.points[-1]) == pts[j]
            if i < j:
                assert clearance(route.points, zones) >= paper_scenario.safety_distance - 1e-6
                astar = planner.route(pts[i], pts[j])
                assert astar.length == pytest.approx(lengths[i, j], rel=1e-12)


def test_cli_route_between_ids_and_points(paper_scenario):
    runner = CliRunner()
    path = str(MISSIONS / "paper-4x12.yaml")
    costs = cost_matrix(paper_scenario)
    result = runner.invoke(main, ["route", path, "vehicle:1", "task:10"])
    assert result.exit_code == 0, result.output
    first = result.output.splitlines()[0]
    assert first.startswith("vehicle 1 -> task 10:")
    assert f"{costs.lengths[0, 4 + 9]:.1f} m" in first
    rows = result.output.splitlines()[2:]
    assert rows[0].split()[1:3] == ["4000.0", "8000.0"]
    assert rows[-1].split()[1:3] == ["110000.0", "95000.0"]
    assert float(rows[0].split()[3]) == pytest.approx(
        paper_scenario.frame.to_geodetic(4000, 8000)[0]
    )

    point = runner.invoke(main, ["route", path, "5", "-20000,60000"])  # "5" is only a task
    assert point.exit_code == 0, point.output
    assert point.output.startswith("task 5 -> point (-20000, 60000):")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["1", "task:2"], "both a vehicle and a task"),
        (["vehicle:9", "task:2"], "no vehicle '9'"),
        (["nope", "task:2"], "no vehicle or task id"),
        (["30000,40000", "task:2"], "closer than 3000 m"),
    ],
)
def test_cli_route_errors_are_one_line(args, message):
    result = CliRunner().invoke(main, ["route", str(MISSIONS / "paper-4x12.yaml"), *args])
    assert result.exit_code == 1
    assert message in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert "Traceback" not in result.output
