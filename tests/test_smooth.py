"""Smoothing routes into flyable tracks: the guarantees on the paper's scenario and hard cases."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import PlanningError
from planner.load import load_scenario
from planner.paths import PathPlanner, cost_matrix
from planner.tracks import bspline
from planner.tracks.arcs import Turn, tangent
from planner.tracks.smooth import smooth_route
from planner.tracks.track import Track, check_track
from tests.smooth_scenes import assert_measured_flyable

# The paper scenario's assignment (stable input for the smoothing tests; the assignment
# layer is tested elsewhere).
PAPER_ROUTES = {
    "1": ["5"],
    "2": ["2", "11", "9"],
    "3": ["6", "3", "7", "10"],
    "4": ["1", "8", "12", "4"],
}


def _paper_tracks(scenario):
    matrix = cost_matrix(scenario)
    n = len(scenario.vehicles)
    task_index = {t.id: n + j for j, t in enumerate(scenario.tasks)}
    out = []
    for i, vehicle in enumerate(scenario.vehicles):
        stops = [i] + [task_index[t] for t in PAPER_ROUTES[vehicle.id]]
        legs = [matrix.route(a, b) for a, b in itertools.pairwise(stops)]
        track = smooth_route(
            legs,
            vehicle_id=vehicle.id,
            r_min=vehicle.r_min,
            safety_distance=scenario.safety_distance,
            zones=scenario.zones,
            start_heading=vehicle.heading_vector,
        )
        tasks = [scenario.task(t).position for t in PAPER_ROUTES[vehicle.id]]
        predicted = sum(leg.length for leg in legs)
        out.append((vehicle, track, tasks, predicted))
    return out


def _assert_flyable(track: Track, r_min, safety, zones, tasks, heading=None) -> None:
    # re-measured here, not by check_track (which smooth_route has already passed)
    assert_measured_flyable(track.points, r_min, safety, zones, tasks, heading)
    assert track.max_curvature <= 1.0 / r_min
    assert track.min_clearance >= safety - 1e-6
    # Exactly through every task, and the legs add up to the whole track.
    for idx, task in zip(track.task_indices, tasks, strict=True):
        assert np.hypot(*(track.points[idx] - np.asarray(task))) < 1e-6
    assert sum(track.leg_lengths) == pytest.approx(track.length, rel=1e-9)


@pytest.fixture(scope="module")
def paper():
    return load_scenario("missions/paper-4x12.yaml")


def test_paper_tracks_meet_every_guarantee_and_stay_short(paper):
    for vehicle, track, tasks, predicted in _paper_tracks(paper):
        _assert_flyable(
            track, vehicle.r_min, paper.safety_distance, paper.zones, tasks, vehicle.heading_vector
        )
        assert np.allclose(track.points[0], vehicle.position)
        assert np.allclose(track.points[-1], tasks[-1])
        assert 1.0 <= track.length / predicted < 1.03, (vehicle.id, track.length / predicted)
        assert len(track.leg_lengths) == len(tasks)


def test_paper_tracks_with_r_min_above_the_safety_distance(paper):
    slow_turn = dataclasses.replace(
        paper, vehicles=tuple(dataclasses.replace(v, max_turn_rate=2.0) for v in paper.vehicles)
    )
    for vehicle, track, tasks, predicted in _paper_tracks(slow_turn):
        assert vehicle.r_min > 1.9 * paper.safety_distance
        _assert_flyable(
            track, vehicle.r_min, paper.safety_distance, paper.zones, tasks, vehicle.heading_vector
        )
        assert track.length / predicted < 1.1


def test_return_home_is_inferred_and_ends_at_the_start():
    tiny = load_scenario("missions/tiny-2x4.yaml")
    v = tiny.vehicles[0]
    planner = PathPlanner([z.polygon for z in tiny.zones], clearance=tiny.safety_distance)
    stops = [v.position, tiny.task("a").position, tiny.task("b").position, v.position]
    legs = [planner.route(a, b) for a, b in itertools.pairwise(stops)]
    track = smooth_route(
        legs,
        vehicle_id=v.id,
        r_min=v.r_min,
        safety_distance=tiny.safety_distance,
        zones=tiny.zones,
        start_heading=v.heading_vector,
    )
    _assert_flyable(track, v.r_min, tiny.safety_distance, tiny.zones, stops[1:3], v.heading_vector)
    assert len(track.task_indices) == 2 and len(track.leg_lengths) == 3
    assert np.allclose(track.points[-1], v.position)


def _straight_legs(stops):
    return [np.array([a, b], dtype=float) for a, b in itertools.pairwise(stops)]


def test_reversal_at_a_task_turns_around_it():
    stops = [(0.0, 0.0), (5000.0, 0.0), (0.0, 100.0)]
    track = smooth_route(
        _straight_legs(stops),
        vehicle_id="r",
        r_min=1000,
        safety_distance=300,
        zones=[],
        start_heading=(1.0, 0.0),
    )
    _assert_flyable(track, 1000, 300, [], stops[1:], (1.0, 0.0))
    # A 180 deg turn of radius >= r_min swings at least r_min to one side of the task.
    assert np.abs(track.points[:, 1]).max() >= 1000


def test_tasks_closer_than_two_r_min():
    stops = [(0.0, 0.0), (3000.0, 0.0), (3500.0, 400.0), (3000.0, 800.0), (3600.0, 1000.0)]
    track = smooth_route(
        _straight_legs(stops),
        vehicle_id="c",
        r_min=1000,
        safety_distance=300,
        zones=[],
        start_heading=(1.0, 0.0),
    )
    _assert_flyable(track, 1000, 300, [], stops[1:], (1.0, 0.0))


@pytest.mark.parametrize("heading", [(-1.0, 0.0), (0.0, 1.0), (0.6, -0.8)])
def test_leaves_the_start_along_its_heading(heading):
    stops = [(0.0, 0.0), (5000.0, 0.0), (5000.0, 5000.0)]
    track = smooth_route(
        _straight_legs(stops),
        vehicle_id="h",
        r_min=800,
        safety_distance=300,
        zones=[],
        start_heading=heading,
    )
    _assert_flyable(track, 800, 300, [], stops[1:], heading)
    first = track.points[1] - track.points[0]
    assert float(first @ np.array(heading)) / np.linalg.norm(first) > math.cos(1e-3)


@pytest.mark.parametrize("r_min", [200.0, 500.0, 1000.0, 2000.0])
def test_turn_next_to_a_zone_for_r_min_below_and_above_the_safety_distance(r_min):
    zone = shapely.Polygon([(4000, -1000), (6000, -1000), (5000, 1000)])
    safety = 500.0
    stops = [(0.0, 0.0), (10000.0, 0.0), (9000.0, 6000.0)]
    planner = PathPlanner([list(zone.exterior.coords)[:-1]], clearance=safety)
    legs = [planner.route(a, b) for a, b in itertools.pairwise(stops)]
    track = smooth_route(
        legs,
        vehicle_id="z",
        r_min=r_min,
        safety_distance=safety,
        zones=[zone],
        start_heading=(1.0, 0.0),
    )
    _assert_flyable(track, r_min, safety, [zone], stops[1:], (1.0, 0.0))


def test_impossible_turn_raises_a_planning_error_naming_vehicle_and_place():
    # Heading straight at a long wall 600 m ahead with a 3 km turn radius: no way to turn.
    wall = shapely.Polygon([(600, -20000), (1000, -20000), (1000, 20000), (600, 20000)])
    with pytest.raises(PlanningError, match=r"vehicle w7: .*its start \(0, 0\)"):
        smooth_route(
            _straight_legs([(0.0, 0.0), (-5000.0, 0.0)]),
            vehicle_id="w7",
            r_min=3000,
            safety_distance=500,
            zones=[wall],
            start_heading=(1.0, 0.0),
        )


def test_check_track_reports_each_violation():
    pts = np.array([[0.0, 0.0], [100.0, 0.0], [200.0, 0.0], [200.0, 100.0], [200.0, 200.0]])
    track = Track("k", pts, (2, 4), 400.0, (200.0, 200.0), 0.0, math.inf)
    zone = shapely.Polygon([(150, 150), (180, 150), (180, 180), (150, 180)])
    problems = check_track(
        track,
        r_min=100.0,
        safety_distance=30.0,
        zones=[zone],
        task_points=[(200.0, 0.0), (200.0, 210.0)],
        start_heading=(0.0, 1.0),
    )
    text = " | ".join(problems)
    assert len(problems) == 4, text
    assert "turn radius" in text and "no-fly zone" in text and "task #2" in text
    assert "heading" in text
    assert (
        check_track(
            track,
            r_min=1.0,
            safety_distance=10.0,
            zones=[zone],
            task_points=[(200.0, 0.0), (200.0, 200.0)],
            start_heading=(1.0, 0.0),
        )
        == []
    )


def test_extension_points_put_the_spline_exactly_on_the_stop():
    x, h = np.array([3.0, 4.0]), np.array([0.6, 0.8])
    control = np.array([[0.0, 10.0], x - 2 * h, x, x + 2 * h, [20.0, -5.0]])
    p = bspline.evaluate(control, np.array([2.0]))[0]
    d = bspline.evaluate(control, np.array([2.0]), 1)[0]
    assert np.allclose(p, x)
    assert np.allclose(d / np.linalg.norm(d), h)
    assert bspline.curvature(control, np.array([2.0]))[0] == pytest.approx(0.0, abs=1e-12)


def test_spline_over_points_on_a_circle_stays_just_inside_it():
    a = np.radians(np.arange(0, 360, 5.0))
    control = 1000.0 * np.column_stack([np.cos(a), np.sin(a)])
    u = np.linspace(1, len(control) - 2, 500)
    r = np.hypot(*bspline.evaluate(control, u).T)
    inset = 1000.0 * (1 - math.cos(math.radians(5))) / 3
    assert r.min() >= 1000.0 - 1.001 * inset and r.max() <= 1000.0
    assert bspline.curvature(control, u).max() * (1000.0 - inset) == pytest.approx(1.0, abs=2e-3)


def test_a_task_at_the_previous_stop_shares_its_sample():
    stops = [(0.0, 0.0), (0.0, 0.0), (5000.0, 0.0), (5000.0, 0.0), (0.0, 3000.0)]
    pairs = itertools.pairwise(stops)
    legs = [np.array([a, b]) if a != b else np.array([a]) for a, b in pairs]
    track = smooth_route(
        legs, vehicle_id="d", r_min=500, safety_distance=100, zones=[], start_heading=(1.0, 0.0)
    )
    _assert_flyable(track, 500, 100, [], stops[1:], (1.0, 0.0))
    assert track.task_indices[0] == 0 and track.task_indices[1] == track.task_indices[2]
    assert track.leg_lengths[0] == 0.0 and track.leg_lengths[2] == 0.0
    nothing = smooth_route(
        [np.array([(1.0, 2.0)])],
        vehicle_id="n",
        r_min=500,
        safety_distance=100,
        zones=[],
        return_home=False,
    )
    assert nothing.length == 0.0 and nothing.task_indices == (0,)


@settings(max_examples=200, deadline=None)
@given(
    st.tuples(*[st.floats(-1000, 1000)] * 2),
    st.floats(0, 300),
    st.sampled_from([1, -1]),
    st.tuples(*[st.floats(-1000, 1000)] * 2),
    st.floats(0, 300),
    st.sampled_from([1, -1]),
)
def test_tangent_touches_both_circles_in_their_turning_directions(ca, ra, sa, cb, rb, sb):
    a, b = Turn(*ca, ra, sa), Turn(*cb, rb, sb)
    line = tangent(a, b)
    d = math.dist(ca, cb)
    if line is None:
        assert d <= 1e-12 or abs(ra * sa - rb * sb) > d
        return
    p, q = np.array(line[:2]), np.array(line[2:])
    u = q - p
    for turn, x in ((a, p), (b, q)):
        radial = x - np.array([turn.cx, turn.cy])
        assert np.hypot(*radial) == pytest.approx(turn.radius, abs=1e-6)
        assert abs(float(radial @ u)) <= 1e-6 * max(1.0, float(np.hypot(*u)) * turn.radius)
        if turn.radius > 1e-3 and np.hypot(*u) > 1e-3:
            # Flying along u on a CCW circle keeps the centre on the left.
            assert np.sign(radial[0] * u[1] - radial[1] * u[0]) == turn.side


def test_the_independent_measure_catches_a_tight_turn_and_a_cut_zone():
    # The measure the tests above rely on fails a track that breaks a guarantee.
    t = np.linspace(0.0, 2.0, 400)
    arc = np.c_[900.0 * np.cos(t), 900.0 * np.sin(t)]
    assert_measured_flyable(arc, 900.0, 0.0, [], [])
    with pytest.raises(AssertionError, match="turn radius"):
        assert_measured_flyable(arc, 1000.0, 0.0, [], [])
    zone = shapely.Polygon([(-100, 950), (100, 950), (100, 1100), (-100, 1100)])
    assert_measured_flyable(arc, 900.0, 49.0, [zone], [])
    with pytest.raises(AssertionError, match="from a zone"):
        assert_measured_flyable(arc, 900.0, 51.0, [zone], [])
