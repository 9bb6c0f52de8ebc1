"""Sampling tracks into waypoints, and a vehicle under ArduPlane's L1 guidance flying them."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from planner.load import load_scenario
from planner.paths import cost_matrix
from planner.tracks.flight import Guidance, deviation_from, fly
from planner.tracks.sample import sample_waypoints, segment_deviation
from planner.tracks.smooth import smooth_route
from planner.tracks.track import Track, point_clearance, zone_polygons
from tests.test_smooth import PAPER_ROUTES

TINY_ROUTES = {"1": ["a", "b"], "2": ["d", "c"]}


def _track(points: np.ndarray, tasks: tuple[int, ...] = ()) -> Track:
    seg = np.hypot(*np.diff(points, axis=0).T)
    return Track("t", points, tasks, float(seg.sum()), (), 0.0, math.inf)


def _optimal_count(points: np.ndarray, tol: float, fixed: set[int]) -> int:
    """Fewest waypoints (exact DP over all sample pairs) with the same rules as the sampler."""
    n = len(points)
    best = [math.inf] * n
    best[0] = 1
    for j in range(1, n):
        lo = max(k for k in fixed | {0} if k < j)  # cannot skip a fixed waypoint
        for i in range(lo, j):
            if best[i] + 1 < best[j] and segment_deviation(points, i, np.array([j]))[0] <= tol:
                best[j] = best[i] + 1
    return int(best[n - 1])


def _check_cover(points: np.ndarray, wp: np.ndarray, tol: float) -> None:
    assert deviation_from(points, wp).max() <= tol + 1e-9


def test_waypoints_cover_the_curve_and_sit_on_tasks():
    t = np.linspace(0, 3 * np.pi, 400)
    pts = np.column_stack([1000 * t, 800 * np.sin(t)])
    tasks = (57, 190, 333)
    wp, on_task = sample_waypoints(_track(pts, tasks), 20.0)
    _check_cover(pts, wp, 20.0)
    assert np.array_equal(wp[0], pts[0]) and np.array_equal(wp[-1], pts[-1])
    assert [tuple(wp[k]) for k in on_task] == [tuple(pts[k]) for k in tasks]
    assert list(on_task) == sorted(on_task)


@pytest.mark.parametrize("shape", ["arc", "s-bend", "wiggle"])
def test_waypoint_count_is_minimal_or_near(shape):
    t = np.linspace(0, 1, 90)
    if shape == "arc":
        pts = 2000 * np.column_stack([np.cos(2.5 * t), np.sin(2.5 * t)])
    elif shape == "s-bend":
        pts = np.column_stack([4000 * t, 600 * np.sin(2 * np.pi * t)])
    else:
        pts = np.column_stack([4000 * t, 300 * np.sin(6 * np.pi * t) + 100 * np.cos(11 * t)])
    tasks = (40,)
    wp, _ = sample_waypoints(_track(pts, tasks), 15.0)
    _check_cover(pts, wp, 15.0)
    optimum = _optimal_count(pts, 15.0, set(tasks))
    assert optimum <= len(wp) <= optimum + (0 if shape == "arc" else 1)


@pytest.fixture(scope="module")
def paper_flights():
    out = []
    for name, rate in (("paper-4x12", 6.0), ("paper-4x12", 2.0), ("tiny-2x4", 15.0)):
        scenario = load_scenario(f"missions/{name}.yaml")
        matrix = cost_matrix(scenario)
        n = len(scenario.vehicles)
        index = {t.id: n + j for j, t in enumerate(scenario.tasks)}
        for i, v in enumerate(scenario.vehicles):
            route = PAPER_ROUTES[v.id] if name == "paper-4x12" else TINY_ROUTES[v.id]
            stops = [i] + [index[t] for t in route]
            if scenario.mission.return_home:
                stops.append(i)
            legs = [matrix.route(a, b) for a, b in itertools.pairwise(stops)]
            r_min = v.speed / math.radians(rate)
            track = smooth_route(
                legs,
                vehicle_id=v.id,
                r_min=r_min,
                safety_distance=scenario.safety_distance,
                zones=scenario.zones,
                start_heading=v.heading_vector,
            )
            wp, on_task = sample_waypoints(track, scenario.mission.max_deviation)
            hx, hy = v.heading_vector or (wp[1] - wp[0])
            heading = math.degrees(math.atan2(hx, hy))
            flight = fly(wp[1:], tuple(wp[0]), heading, v.speed, rate, Guidance(), dt=0.2)
            out.append((scenario, v, rate, track, wp, on_task, flight))
    return out


def test_paper_waypoints_are_few_and_cover_the_track(paper_flights):
    for scenario, _v, _rate, track, wp, on_task, _ in paper_flights:
        tol = scenario.mission.max_deviation
        _check_cover(track.points, wp, tol)
        assert np.array_equal(wp[list(on_task)], track.points[list(track.task_indices)])
        # Each waypoint buys at least a chord of the tightest turn with sagitta tol / 4.
        r_min = _v.speed / math.radians(_rate)
        chord = 2 * math.sqrt(2 * r_min * tol / 4)
        assert len(wp) <= 2 + track.length / chord + len(on_task)


def test_vehicle_flying_the_waypoints_passes_them_all_outside_zones(paper_flights):
    # How close L1 guidance keeps to the waypoints is the flight check's business
    # (tests/test_flight*.py); here: the model flies every sampled mission to its end.
    for scenario, v, rate, _track, _wp, _on_task, flight in paper_flights:
        assert np.abs(flight.turn_rates).max() <= rate + 1e-9
        # Constant speed: each step is a chord of an arc of length V dt, never tighter than
        # the turn rate allows.
        steps = np.hypot(*np.diff(flight.positions, axis=0).T)
        theta = math.radians(rate) * 0.2
        assert steps.max() <= v.speed * 0.2 * (1 + 1e-9), steps.max()
        assert np.all(steps >= 2 * v.speed / math.radians(rate) * math.sin(theta / 2) - 1e-6)
        assert flight.completed, (v.id, rate)  # every waypoint passed, in order
        zones = zone_polygons(scenario.zones)
        assert point_clearance(flight.positions, zones).min() > 0.0


def test_simulated_turns_never_beat_the_turn_rate():
    square = np.array([[0, 0], [2000, 0], [2000, 2000], [0, 2000], [0, 0.0]])
    flight = fly(square[1:], (0.0, 0.0), 90.0, 50.0, 10.0, Guidance(), dt=0.1)
    heading_rate = ((np.diff(flight.headings) + 180.0) % 360.0 - 180.0) / 0.1
    assert np.abs(heading_rate).max() <= 10.0 + 1e-9
    assert flight.completed
