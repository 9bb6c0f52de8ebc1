"""The turn-aware route length model (planner.assignment.turn_cost) and the solvers that use it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.assignment import solve, solvers
from planner.assignment.exact import solve_exact
from planner.assignment.insertion import evaluate, evaluate_orders, insertion_gains
from planner.assignment.insertion import profitable as _profitable
from planner.assignment.objective import leg_lengths, objective
from planner.assignment.problem import Problem
from planner.assignment.turn_cost import (
    TrackGeometry,
    deflection,
    dubins_csc,
    dubins_to_point,
    side_extra,
    stop_tables,
    track_geometry,
)
from planner.paths import cost_matrix, scenario_planner
from planner.pipeline import plan_scenario
from planner.scenario import MissionSettings, Origin, Scenario, Task, Vehicle
from planner.synthetic import random_scenario

R = 1000.0


def vehicle(**changes) -> Vehicle:
    base = dict(id="1", position=(0.0, 0.0), speed=200.0, max_turn_rate=6.0, heading=90.0)
    return Vehicle(**{**base, **changes})


def scene(tasks, *, end="none", **vehicle_changes) -> Scenario:
    return Scenario(
        name="hand",
        origin=Origin(45.0, 7.0),
        safety_distance=0.0,
        mission=MissionSettings(end=end),
        vehicles=(vehicle(**vehicle_changes),),
        tasks=tuple(
            Task(id=str(k + 1), position=p, score=100.0, discount=0.0005)
            for k, p in enumerate(tasks)
        ),
        zones=(),
    )


def test_side_term_by_hand() -> None:
    # a quarter turn of radius 1000 m: arc 1570.8 m against its projection 1000 m
    assert side_extra(math.pi / 2, R, 0.0) == pytest.approx(R * (math.pi / 2 - 1.0))
    # plus a straight of 100 m after it, of which nothing counts along the old direction
    assert side_extra(math.pi / 2, R, 100.0) == pytest.approx(R * (math.pi / 2 - 1.0) + 100.0)
    assert side_extra(0.0, R, 100.0) == 0.0
    assert deflection(0.1, 0.1 + 2 * math.pi - 0.3) == pytest.approx(0.3)


def test_turn_split_minimises_eq_2() -> None:
    g = track_geometry(vehicle())
    e_in, e_out, theta_in = stop_tables(g)
    delta = np.linspace(0.0, math.pi, len(e_in))
    assert np.all((theta_in >= 0) & (theta_in <= delta + 1e-12))
    assert e_in == pytest.approx(side_extra(theta_in, g.radius, g.run_in(theta_in)))
    # no split of a finer grid is better by more than the grid's resolution
    fine = delta[:, None] * np.linspace(0.0, 1.0, 1001)[None, :]
    total = side_extra(fine, g.radius, g.run_in(fine)) + side_extra(
        delta[:, None] - fine, g.radius, g.run_out(delta[:, None] - fine)
    )
    assert np.all(e_in + e_out <= total.min(axis=1) + 1e-3 * g.radius)
    assert np.all(np.diff(e_in + e_out) >= -1e-9)  # a sharper turn never costs less
    # a symmetric geometry turns half before and half after the task
    c = g.start_straight
    sym = TrackGeometry(
        g.radius, lambda t: np.full(np.shape(t), c), lambda t: np.full(np.shape(t), c), c
    )
    e_in, e_out, theta_in = stop_tables(sym)
    k = (len(e_in) - 1) // 2  # delta = pi / 2
    assert theta_in[k] == pytest.approx(math.pi / 4)
    assert e_in[k] == pytest.approx(side_extra(math.pi / 4, g.radius, c)) == e_out[k]


def test_dubins_csc_against_random_paths() -> None:
    assert dubins_csc(10 * R, 0.0, 0.0, 0.0, R) == pytest.approx(10 * R)
    assert dubins_csc(0.0, 2 * R, 0.0, math.pi, R) == pytest.approx(math.pi * R)
    rng = np.random.default_rng(4)
    equal = 0
    for _ in range(3000):
        p, h0 = np.zeros(2), rng.uniform(-math.pi, math.pi)
        h, length = h0, 0.0
        for turn in rng.choice([-1.0, 1.0], 2):
            angle = rng.uniform(0, 2 * math.pi)
            centre = p + turn * R * np.array([-math.sin(h), math.cos(h)])
            a = turn * angle
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            p, h, length = centre + rot @ (p - centre), h + a, length + R * angle
            if length == R * angle:  # the straight between the two turns
                run = rng.uniform(0, 4 * R)
                p, length = p + run * np.array([math.cos(h), math.sin(h)]), length + run
        got = float(dubins_csc(p[0], p[1], h0, h, R))
        assert math.hypot(*p) - 1e-6 <= got <= length + 1e-6
        equal += abs(got - length) < 1e-6
    assert equal > 1000


def test_dubins_to_point_by_hand_and_against_random_paths() -> None:
    assert dubins_to_point(5 * R, 0.0, R) == pytest.approx(5 * R)  # straight ahead
    assert dubins_to_point(0.0, 2 * R, R) == pytest.approx(math.pi * R)  # half a circle
    # straight behind: turn until the tangent meets it, pi + 2 atan(r / D), then D
    d = 1e3 * R
    behind = R * (math.pi + 2 * math.atan(R / d)) + d
    assert dubins_to_point(-d, 0.0, R) == pytest.approx(behind, rel=1e-12)
    # far away it is eq. (1): the arc against its projection
    theta = 1.0
    far = 1e7
    assert dubins_to_point(far * math.cos(theta), far * math.sin(theta), R) - far == (
        pytest.approx(side_extra(theta, R, 0.0), rel=1e-4)
    )
    # endpoints of random turn-straight and turn-turn paths: never longer than that path,
    # never shorter than the straight line, and equal for most of them
    rng = np.random.default_rng(3)
    equal = 0
    for _ in range(3000):
        side = rng.choice([-1.0, 1.0])
        p, h, length = np.zeros(2), 0.0, 0.0
        for turn in (side, -side if rng.random() < 0.5 else 0.0):
            if turn == 0.0:
                run = rng.uniform(0, 3 * R)
                p, length = p + run * np.array([math.cos(h), math.sin(h)]), length + run
                continue
            angle = rng.uniform(0, 2 * math.pi)
            centre = p + turn * R * np.array([-math.sin(h), math.cos(h)])
            a = turn * angle
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            p, h, length = centre + rot @ (p - centre), h + a, length + R * angle
        d = float(dubins_to_point(p[0], p[1], R))
        assert math.hypot(*p) - 1e-6 <= d <= length + 1e-6
        equal += abs(d - length) < 1e-6
    assert equal > 1000


def test_leg_end_directions_are_those_of_the_routes(paper_scenario) -> None:
    matrix = cost_matrix(paper_scenario)
    dep, arr = matrix.end_directions()
    p = len(paper_scenario.points)
    bent = 0
    for i in range(p):
        for j in range(p):
            if i == j:
                assert math.isnan(dep[i, j])
                continue
            pts = matrix.route(i, j).points
            first, last = pts[1] - pts[0], pts[-1] - pts[-2]
            assert dep[i, j] == pytest.approx(math.atan2(first[1], first[0]), abs=1e-12)
            assert arr[i, j] == pytest.approx(math.atan2(last[1], last[0]), abs=1e-12)
            bent += len(pts) > 2
    assert bent > 50  # the paper's zones bend many legs


def split(g, delta: float) -> float:
    _, _, theta_in = stop_tables(g)
    return float(np.interp(delta, np.linspace(0.0, math.pi, len(theta_in)), theta_in))


def pre(g, theta: float) -> float:
    return float(g.run_in(np.array(theta)))


def csc_leg(g, d: float, dep: float, h_a: float, h_b: float | None, post: float) -> float:
    """A straight leg by hand: straight ``post`` along h_a, turn-straight-turn, run-in into
    h_b (None: a free end, any heading)."""
    r = g.radius
    x, y = d * math.cos(dep) - post * math.cos(h_a), d * math.sin(dep) - post * math.sin(h_a)
    if h_b is None:
        u, v = x * math.cos(h_a) + y * math.sin(h_a), y * math.cos(h_a) - x * math.sin(h_a)
        return post + float(dubins_to_point(u, v, r))
    run = pre(g, abs(h_b - dep))
    x, y = x - run * math.cos(h_b), y - run * math.sin(h_b)
    return post + run + float(dubins_csc(x, y, h_a, h_b, r))


def test_hand_route_a_right_angle_at_one_task() -> None:
    # heading east, task 1 100 km ahead, then 100 km north to task 2 (a free end)
    d = 100_000.0
    sc = scene([(d, 0.0), (d, d)])
    problem = Problem.from_scenario(sc, cost_matrix(sc))
    g = track_geometry(sc.vehicles[0])
    c = g.start_straight
    theta = split(g, math.pi / 2)  # turned before task 1; the rest after it
    assert 0 < theta < math.pi / 2
    legs = leg_lengths(problem, 0, [0, 1])
    expected = [csc_leg(g, d, 0.0, 0.0, theta, c), csc_leg(g, d, math.pi / 2, theta, None, c)]
    assert legs == pytest.approx(expected, rel=1e-9)
    # eq. (1) is the limit of long legs: close at 35 turn radii
    far = [
        d + g.radius * (theta - math.sin(theta)) + pre(g, theta) * (1 - math.cos(theta)),
        d + side_extra(math.pi / 2 - theta, g.radius, c),
    ]
    assert legs == pytest.approx(far, rel=3e-3)
    assert np.all(legs > far)  # and approached from above: the lateral offsets add length


def test_short_legs_fly_the_shortest_turn_straight_turn_path() -> None:
    g = track_geometry(vehicle())
    ahead = scene([(3000.0, 0.0)])  # straight ahead along the heading: no turn at all
    assert leg_lengths(Problem.from_scenario(ahead, cost_matrix(ahead)), 0, [0]) == (
        pytest.approx([3000.0])
    )
    behind = scene([(-3000.0, 0.0)])  # behind: the start straight, then a turn back to it
    legs = leg_lengths(Problem.from_scenario(behind, cost_matrix(behind)), 0, [0])
    c = g.start_straight
    assert legs == pytest.approx([c + float(dubins_to_point(-3000.0 - c, 0.0, g.radius))])
    assert legs[0] > 3000.0 + math.pi * g.radius  # about half a circle more
    # two tasks 2 km apart with a right angle between: a loop, far more than eq. (1) says
    close = scene([(50_000.0, 0.0), (50_000.0, 2000.0), (0.0, 2000.0)])
    problem = Problem.from_scenario(close, cost_matrix(close))
    legs = leg_lengths(problem, 0, [0, 1, 2])
    assert legs[1] > 2000.0 + 2 * math.pi * g.radius * 0.5
    assert np.all(legs >= leg_lengths(problem.pairwise(), 0, [0, 1, 2]))


def test_start_without_heading_and_home_leg() -> None:
    d = 100_000.0
    sc = scene([(d, 0.0), (d, d)], heading=None, end="rtl")
    problem = Problem.from_scenario(sc, cost_matrix(sc))
    legs = leg_lengths(problem, 0, [0, 1])
    g = track_geometry(sc.vehicles[0])
    c = g.start_straight
    t1, t2 = split(g, math.pi / 2), split(g, 3 * math.pi / 4)  # 90 deg, then 135 deg
    home = -3 * math.pi / 4  # from task 2 south-west home
    h2 = math.pi / 2 + t2  # task 2's heading: turned left by t2 from north
    # no start heading: the first leg leaves straight along itself; home is a free end
    expected = [
        csc_leg(g, d, 0.0, 0.0, t1, 0.0),
        csc_leg(g, d, math.pi / 2, t1, h2, c),
        csc_leg(g, d * math.sqrt(2), home, h2, None, c),
    ]
    assert legs == pytest.approx(expected, rel=1e-9)


@pytest.fixture(scope="module")
def zoned() -> tuple[Scenario, Problem]:
    sc = random_scenario(4, 24, 4, seed=5, size=150_000.0)
    return sc, Problem.from_scenario(sc, scenario_planner(sc).cost_matrix(sc.points))


def test_never_below_the_shortest_path(zoned) -> None:
    _, problem = zoned
    rng = np.random.default_rng(0)
    for _ in range(200):
        i = int(rng.integers(problem.n_vehicles))
        route = rng.choice(problem.n_tasks, int(rng.integers(1, 9)), replace=False)
        turned = leg_lengths(problem, i, route)
        assert np.all(turned >= leg_lengths(problem.pairwise(), i, route) - 1e-9)


def test_incremental_insertion_equals_evaluating_every_insertion(zoned) -> None:
    _, problem = zoned
    rng = np.random.default_rng(1)
    for _ in range(40):
        i = int(rng.integers(problem.n_vehicles))
        tasks = rng.choice(problem.n_tasks, int(rng.integers(5, 11)), replace=False)
        route, cand = tasks[:-4], tasks[-4:]
        ev = evaluate(problem, i, route)
        if not ev.feasible:
            continue
        gain, pos = insertion_gains(problem, i, ev, cand)
        for k, c in enumerate(cand):
            orders = np.array([np.insert(route, p, c) for p in range(len(route) + 1)])
            values = evaluate_orders(problem, i, orders) - ev.value
            assert gain[k] == pytest.approx(values.max(), abs=1e-9)
            if np.isfinite(gain[k]):
                assert values[pos[k]] == pytest.approx(gain[k], abs=1e-9)
        # one evaluation agrees with the batch one
        assert evaluate_orders(problem, i, route[None])[0] == pytest.approx(ev.value)


def test_solvers_are_valid_on_the_turn_model_and_deterministic(zoned) -> None:
    _, problem = zoned
    for name in solvers():
        if name == "exact":
            continue  # 24 tasks: too many for exact; see the next test
        a = solve(problem, name, seed=2, time_limit_s=0.5)
        assert a.objective == pytest.approx(objective(problem, a.routes))
        assert solve(problem, name, seed=2, time_limit_s=0.5).routes == a.routes


def test_exact_is_exact_on_the_pairwise_model(zoned) -> None:
    _, problem = zoned
    small = problem.restrict(np.arange(2), np.arange(8))
    assert solve_exact(small) == solve_exact(small.pairwise())
    a = solve(small, "exact")
    assert a.objective == pytest.approx(objective(small, a.routes))
    # auto polishes the exact plan on the turn-aware model: never worse there
    assert solve(small, "auto").objective >= a.objective - 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flown_objective_within_one_percent_of_predicted(seed: int) -> None:
    sc = random_scenario(4, 30, 5, seed=seed, size=160_000.0)
    result = plan_scenario(sc, seed=0)
    assert result.flown_objective == pytest.approx(result.predicted_objective, rel=0.01)
    # and the model follows every vehicle's track
    problem = Problem.from_scenario(sc, cost_matrix(sc))
    for i, p in enumerate(result.vehicles):
        if p.has_tasks:
            model = float(np.sum(leg_lengths(problem, i, p.task_indices)))
            assert p.track_length == pytest.approx(model, rel=0.1)


def test_two_phase_lns_is_deterministic_and_never_below_its_pairwise_start() -> None:
    # above 40 tasks the LNS searches the pairwise model first, then the turn-aware one
    sc = random_scenario(5, 60, 5, seed=7, size=200_000.0)
    problem = Problem.from_scenario(sc, scenario_planner(sc).cost_matrix(sc.points))
    # the pairwise phase gets PAIRWISE_SHARE (3/4) of the budget: the same search as a
    # pairwise solve with 3/4 of the time limit
    a = solve(problem, "auto", seed=4, time_limit_s=1.0)
    assert solve(problem, "auto", seed=4, time_limit_s=1.0).routes == a.routes
    pairwise = solve(problem.pairwise(), "auto", seed=4, time_limit_s=0.75)
    start = objective(problem, _profitable(problem, pairwise.routes))
    assert a.objective >= start - 1e-9
    assert a.objective == pytest.approx(objective(problem, a.routes))
