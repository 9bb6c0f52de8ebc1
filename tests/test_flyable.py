"""Tracks designed for the autopilot (issue 11): flown by ArduPlane's L1 guidance, every task
is passed within its acceptance radius, the flown path keeps its clearance, the start heading
is kept. The flight model is :func:`planner.tracks.flight.fly`, flown here independently of the
pipeline's own closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planner.pipeline as pipeline
import planner.tracks.flyable as flyable
import planner.tracks.retry as retry
from planner.pipeline import plan_scenario
from planner.plan_result import PlanResult
from planner.scenario import Scenario, Vehicle
from planner.synthetic import random_mission
from planner.tracks.flight import Guidance, fly
from planner.tracks.flight_check import clearance_floor, flight_check_error
from planner.tracks.smooth import smooth_route
from planner.tracks.turns import PLANNED_RADIUS_FACTOR, RUN_IN_L1, planned_radius, run_in_length
from tests.smooth_scenes import assert_measured_flyable, random_scene

PAPER_VEHICLE = Vehicle("p", (0.0, 0.0), 200.0, 6.0)


def _flights(scenario: Scenario, result: PlanResult):
    """(plan, flown path, miss per task) for every vehicle with tasks."""
    out = []
    for plan in result.vehicles:
        if not plan.has_tasks:
            continue
        v, wp = plan.vehicle, plan.waypoints
        acc = np.zeros(len(wp))
        acc[list(plan.task_waypoint_indices)] = scenario.mission.acceptance_radius
        heading = v.heading
        if heading is None:
            heading = math.degrees(math.atan2(wp[1, 0] - wp[0, 0], wp[1, 1] - wp[0, 1]))
        flown = fly(wp[1:], tuple(wp[0]), heading, v.speed, v.max_turn_rate, acceptance=acc[1:])
        miss = [float(flown.miss_m[k - 1]) for k in plan.task_waypoint_indices]
        out.append((plan, flown, miss))
    return out


def _assert_flyable(scenario: Scenario, result: PlanResult) -> None:
    zones = [shapely.Polygon(z.polygon) for z in scenario.zones]
    union = shapely.union_all(zones) if zones else None
    radius = scenario.mission.acceptance_radius
    for plan, flown, miss in _flights(scenario, result):
        who = f"vehicle {plan.vehicle.id}"
        assert flown.completed, who
        for task_id, m in zip(plan.task_ids, miss, strict=True):
            assert m <= radius, f"{who}: task {task_id} passed {m:.0f} m off (> {radius:g})"
        if union is not None:
            clearance = float(shapely.distance(shapely.LineString(flown.positions), union))
            floor = clearance_floor(scenario)
            assert clearance >= floor, f"{who}: flown {clearance:.0f} m from a zone (< {floor})"
        # The track leaves the start along the vehicle's heading, and so does the flight.
        # measured here, not by check_track (which smooth_route has already passed)
        assert_measured_flyable(
            plan.track.points,
            plan.vehicle.r_min,
            scenario.safety_distance - scenario.mission.max_deviation,
            scenario.zones,
            [scenario.tasks[j].position for j in plan.task_indices],
            plan.vehicle.heading_vector,
        )
        if plan.vehicle.heading is not None:
            assert flown.headings[0] == pytest.approx(plan.vehicle.heading % 360.0, abs=1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 100_000))
def test_random_missions_are_flown_through_every_task(seed):
    scenario = random_mission(seed)
    _assert_flyable(scenario, plan_scenario(scenario))


def test_fixed_random_missions_are_flown_through_every_task():
    # Fixed seeds, among them a vehicle at 232 m/s, 14.8 deg/s threading two zones (66) whose
    # run-ins were once given up too early.
    for seed in (0, 4, 9, 10, 17, 66):
        scenario = random_mission(seed)
        _assert_flyable(scenario, plan_scenario(scenario))


def test_paper_scenario_is_flown_through_every_task(paper_scenario, paper_plan_flyable):
    _assert_flyable(paper_scenario, paper_plan_flyable)
    misses = [m for _, _, miss in _flights(paper_scenario, paper_plan_flyable) for m in miss]
    assert len(misses) == len(paper_scenario.tasks)
    # Designed with margin: measured worst 66 m of the 100 m radius.
    assert max(misses) <= 0.8 * paper_scenario.mission.acceptance_radius


@pytest.fixture(scope="module")
def paper_plan_flyable(paper_scenario):
    return plan_scenario(paper_scenario)


def test_the_construction_is_stated_by_two_functions():
    l1 = Guidance().l1_distance(200.0)
    assert l1 == pytest.approx(0.75 * 20.0 * 200.0 / math.pi)
    assert planned_radius(PAPER_VEHICLE) == pytest.approx(PLANNED_RADIUS_FACTOR * 1909.86, 1e-4)
    assert run_in_length(PAPER_VEHICLE, math.pi) == pytest.approx(RUN_IN_L1 * l1)
    assert run_in_length(PAPER_VEHICLE, math.radians(30)) == pytest.approx(RUN_IN_L1 * l1)
    assert run_in_length(PAPER_VEHICLE, math.radians(15)) == pytest.approx(RUN_IN_L1 * l1 / 2)
    assert run_in_length(PAPER_VEHICLE, 0.0) == 0.0
    # The guidance the scenario gives is the one used: a longer period, a longer L1.
    slow = type("V", (), {"speed": 200.0, "r_min": 1.0, "guidance": Guidance(period=30.0)})()
    assert run_in_length(slow, math.pi) == pytest.approx(1.5 * run_in_length(PAPER_VEHICLE, 3.2))


def _straight_before(track, k: int, tol: float = 1.0) -> float:
    """How far back from its sample k the track stays within ``tol`` of its tangent line
    there (the straight the autopilot settles on before the task), m."""
    pts = track.points[: k + 1]
    t = pts[-1] - pts[-2]
    t = t / np.hypot(*t)
    rel = pts - pts[-1]
    off = np.abs(rel[:, 0] * t[1] - rel[:, 1] * t[0])
    outside = np.nonzero(off > tol)[0]
    first = outside[-1] + 1 if len(outside) else 0
    return float(np.hypot(*(pts[first] - pts[-1])))


def test_each_task_is_entered_on_a_run_in_after_a_wide_turn():
    # Start towards a task 36 km north-east, then a reversal to a task back west: the turns
    # into both tasks are wider than 30 deg, so both get the whole run-in.
    r_min = PAPER_VEHICLE.r_min
    legs = [
        np.array([[0.0, 0.0], [30_000.0, 20_000.0]]),
        np.array([[30_000.0, 20_000.0], [0.0, 25_000.0]]),
    ]
    run_in = lambda a: run_in_length(PAPER_VEHICLE, a)  # noqa: E731
    heading = (30_000.0 / 36_055.5, 20_000.0 / 36_055.5)
    track = smooth_route(
        legs,
        vehicle_id="1",
        r_min=r_min,
        safety_distance=3000.0,
        start_heading=heading,
        turn_radius=planned_radius(PAPER_VEHICLE),
        run_in=run_in,
        return_home=False,
    )
    # measured here, not by check_track (which smooth_route has already passed)
    assert_measured_flyable(
        track.points,
        r_min,
        3000.0,
        (),
        [legs[0][-1], legs[1][-1]],
        heading,
    )
    full = run_in_length(PAPER_VEHICLE, math.pi)
    for k in track.task_indices:
        # The spline blends the turn into the straight over about one control spacing:
        # within 1 m of the line for at least 95 % of the run-in.
        assert _straight_before(track, k) >= 0.95 * full
    # No tighter than the planned radius (the spline's inset aside).
    assert track.max_curvature <= 1.0 / (0.99 * planned_radius(PAPER_VEHICLE))


def test_no_room_for_a_run_in_is_said_and_the_track_still_meets_every_bound():
    # Seeded scene 45 of the smoothing scenes: a task 1.01 safety distances from a zone, in a
    # notch; a run-in of 2 r_min does not fit, so the track is built without (and says so),
    # still within every bound (the flight check then reports how far off it is flown).
    scene = random_scene(45, (0.2, 1.0))
    r_min = scene.r_min
    track = smooth_route(
        scene.legs,
        vehicle_id="v",
        r_min=r_min,
        safety_distance=scene.safety,
        zones=scene.zones,
        start_heading=scene.heading,
        return_home=scene.return_home,
        turn_radius=1.5 * r_min,
        run_in=lambda a: 2.0 * r_min * min(1.0, a / math.radians(30.0)),
    )
    assert any("run-in" in n for n in track.notes), track.notes
    n_tasks = len(scene.stops) - 1 - int(scene.return_home)
    # measured here, not by check_track (which smooth_route has already passed)
    assert_measured_flyable(
        track.points,
        r_min,
        scene.safety,
        scene.zones,
        scene.stops[1 : 1 + n_tasks],
        scene.heading,
    )


def test_closed_loop_lengthens_the_run_in_of_a_task_flown_too_far_off(paper_scenario, monkeypatch):
    # Run-ins a third as long as designed: some tasks are flown > 0.8 acceptance radius off;
    # the loop lengthens their run-ins and re-smooths until every task is within the radius.
    monkeypatch.setattr(flyable, "run_in_length", lambda v, a: run_in_length(v, a) / 3.0)
    rounds: list[np.ndarray] = []
    loop_flight = flyable._loop_flight

    def spy(*args):
        miss, flown = loop_flight(*args)
        rounds.append(miss)
        return miss, flown

    monkeypatch.setattr(flyable, "_loop_flight", spy)
    result = plan_scenario(paper_scenario)
    first = np.concatenate(rounds[:1])
    limit = retry.RETRY_MISS_FRACTION * paper_scenario.mission.acceptance_radius
    assert len(rounds) > len(paper_scenario.vehicles)  # some vehicle was re-smoothed
    assert any((r > limit).any() for r in rounds), first
    _assert_flyable(paper_scenario, result)


def _no_clearance_retries(monkeypatch) -> None:
    """The closed loop without its clearance retries (no room to widen any track)."""
    monkeypatch.setattr(flyable, "_clearance_room", lambda *args: 0.0)


def _min_flown_clearance(result: PlanResult) -> float:
    return min(p.flight.clearance_m for p in result.vehicles if p.flight is not None)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_zone_dense_scenes_are_flown_outside_the_clearance_floor(seed):
    # 3 vehicles, 20 tasks, 8 zones in a 100 km square (the benchmark's generator): turns
    # next to zones, where the guidance cuts or overshoots towards them.
    from planner.synthetic import random_scenario

    scenario = random_scenario(3, 20, n_zones=8, seed=seed, size=100_000.0)
    result = plan_scenario(scenario)
    _assert_flyable(scenario, result)
    assert _min_flown_clearance(result) >= clearance_floor(scenario)
    assert flight_check_error(result, scenario) is None


@pytest.mark.timeout(300)
def test_the_loop_widens_a_track_whose_flown_path_cuts_the_floor(monkeypatch):
    # Seed 0 of the scenes above: vehicle 2 on the route (tasks 6 16 5 7 18 1) turns next to
    # zone Z1 with its track 3119 m off, and overshoots to 2954 m (floor 2950: inside the
    # loop's 10 m margin). Without the clearance retries it stays there; with them the track
    # is rebuilt wider. The route is pinned: the solver's choice of routes may change.
    from planner.assignment.problem import Problem
    from planner.paths import cost_matrix
    from planner.synthetic import random_scenario
    from planner.tracks.flight_check import check_flight

    scenario = random_scenario(3, 20, n_zones=8, seed=0, size=100_000.0)
    matrix = cost_matrix(scenario)
    problem = Problem.from_scenario(scenario, matrix)
    route = tuple(int(t) - 1 for t in ("6", "16", "5", "7", "18", "1"))

    def flown(i: int = 1):
        plan = pipeline._vehicle_plan(scenario, problem, matrix, i, route)
        return plan, check_flight(scenario, problem, i, plan)

    floor = clearance_floor(scenario)
    margin = retry.LOOP_CLEARANCE_MARGIN
    widened, flight = flown()
    assert flight.clearance_m >= floor + margin
    assert any("heading at task" in n for n in widened.notes)
    _no_clearance_retries(monkeypatch)
    _, plain = flown()
    assert plain.clearance_m < floor + margin


@pytest.mark.timeout(300)
def test_the_20x200_vehicle_that_cut_the_floor_is_flown_outside_it(monkeypatch):
    # The benchmark's random-300km 20x200 (seed 0): vehicle 8's route (tasks 55 37 192 131
    # 125 99 195) was flown 2938 m from zone Z5 (floor 2950 m), the L1 guidance cutting the
    # corner of a waypoint on the arc around it. Plan that vehicle alone on that route.
    from planner.assignment.problem import Problem
    from planner.paths import scenario_planner
    from planner.synthetic import random_scenario
    from planner.tracks.flight_check import check_flight

    scenario = random_scenario(20, 200, seed=0, size=300_000.0)
    planner = scenario_planner(scenario)
    matrix = planner.cost_matrix(scenario.points)
    problem = Problem.from_scenario(scenario, matrix)
    route = tuple(int(t) - 1 for t in ("55", "37", "192", "131", "125", "99", "195"))

    def flown(i: int = 7):
        plan = pipeline._vehicle_plan(scenario, problem, matrix, i, route)
        return plan, check_flight(scenario, problem, i, plan)

    floor = clearance_floor(scenario)
    plan, flight = flown()
    assert flight.clearance_m >= floor, flight.zone_clearance_m
    assert all(t.within for t in flight.tasks)
    assert plan.track.min_clearance >= scenario.safety_distance
    _no_clearance_retries(monkeypatch)
    _, before = flown()
    assert before.zone_clearance_m["Z5"] < floor  # what the loop now repairs


@pytest.mark.timeout(600)
def test_the_20x200_benchmark_plan_is_flyable():
    from planner.synthetic import random_scenario

    scenario = random_scenario(20, 200, seed=0, size=300_000.0)
    result = plan_scenario(scenario)
    _assert_flyable(scenario, result)
    assert flight_check_error(result, scenario) is None
