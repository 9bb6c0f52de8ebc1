"""ArduPlane's L1 guidance on the paper's kinematic model (planner.tracks.flight)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.tracks.flight import (
    Guidance,
    L1Follower,
    fly,
    next_turn_angle,
    past_finish_line,
)

V, RATE = 200.0, 6.0
R_MIN = V / math.radians(RATE)


def _arc(radius: float, step_deg: float, total_deg: float) -> np.ndarray:
    """Points on a right-hand arc from the origin heading north (centre (radius, 0))."""
    angles = np.radians(np.arange(step_deg, total_deg + 1e-9, step_deg))
    if not math.isclose(math.degrees(angles[-1]), total_deg):
        angles = np.append(angles, math.radians(total_deg))
    return np.column_stack([radius - radius * np.cos(angles), radius * np.sin(angles)])


def test_l1_distance_and_turn_distance_follow_arduplane() -> None:
    g = Guidance()
    assert g.l1_distance(V) == pytest.approx(0.75 * 20 * V / math.pi)
    # AP_L1_Control::turn_distance: min(WP_RADIUS, L1) at >= 90 degrees, linear below.
    assert g.turn_distance(90.0, V, 120.0) == pytest.approx(90.0)
    assert g.turn_distance(90.0, V, -45.0) == pytest.approx(45.0)
    assert g.turn_distance(5000.0, V, 90.0) == pytest.approx(g.l1_distance(V))
    assert g.acceptance(100.0, 90.0, V, 10.0) == 100.0
    assert g.acceptance(0.0, 90.0, V, 0.0) == 0.0


def test_turn_angle_and_finish_line() -> None:
    assert next_turn_angle((0, 0), (0, 100), (100, 100)) == pytest.approx(90.0)
    assert next_turn_angle((0, 0), (0, 100), (-100, 100)) == pytest.approx(-90.0)
    assert next_turn_angle((0, 0), (0, 100), None) == 90.0  # Plane::setup_turn_angle
    assert not past_finish_line(50.0, 99.0, (0, 0), (0, 100))
    assert past_finish_line(-500.0, 100.0, (0, 0), (0, 100))
    assert past_finish_line(3.0, 3.0, (0, 0), (0, 0.01))  # zero-length leg counts as passed


def test_straight_line_capture() -> None:
    # The first leg runs from the start, north; the vehicle starts heading east.
    path = fly(np.array([[0.0, 60000.0]]), (0.0, 0.0), 90.0, V, RATE, acceptance=100.0)
    assert path.completed_by == ("radius",)
    pos = path.positions
    late = path.times > 120.0
    assert np.abs(pos[late, 0]).max() < 5.0
    assert pos[:, 0].max() < 3.0 * R_MIN  # overshoot of the capture is bounded
    assert path.miss_m[0] < 5.0
    # It turned towards the line (left, negative rate), never beyond the limit.
    assert path.turn_rates[:50].min() < -0.9 * RATE
    assert np.abs(path.turn_rates).max() <= RATE + 1e-9


def test_turn_rate_follows_the_roll_lag() -> None:
    # A hard demand is reached through the roll time constant, not at once.
    f = L1Follower(Guidance(), V, RATE, 0.0, 0.0, 0.0)
    f.advance(1.0, 0.1)
    first = math.degrees(f.rate)
    for _ in range(50):
        f.advance(1.0, 0.1)
    assert 0.0 < first < 0.5 * RATE
    assert math.degrees(f.rate) == pytest.approx(RATE, rel=1e-3)
    assert f.heading_deg > 0.0


def _max_arc_deviation(radius: float) -> float:
    pts = np.vstack([_arc(radius, 25.0, 180.0), [[2 * radius, -30000.0]]])
    path = fly(pts, (0.0, 0.0), 0.0, V, RATE, acceptance=100.0)
    on_arc = path.positions[:, 1] > 0.0
    off = np.abs(np.hypot(path.positions[:, 0] - radius, path.positions[:, 1]) - radius)
    return float(off[on_arc].max())


def test_arc_at_r_min_is_flown_far_off() -> None:
    # The issue: 180 degrees in 25-degree chords, ~350 m off at r_min, less with margin.
    at_r_min, at_11, at_15 = (_max_arc_deviation(f * R_MIN) for f in (1.0, 1.1, 1.5))
    assert 250.0 < at_r_min < 500.0
    assert at_r_min > at_11 > at_15
    assert at_15 < 200.0


def _run_in_miss(straight: float) -> float:
    turn = _arc(R_MIN, 25.0, 90.0)
    end = turn[-1]
    task = end + np.array([straight, 0.0])
    route = turn[:-1] if straight == 0 else turn
    pts = np.vstack([route, [task], [task + np.array([30000.0, 0.0])]])
    path = fly(pts, (0.0, 0.0), 0.0, V, RATE, acceptance=100.0)
    assert path.completed
    return float(path.miss_m[len(route)])


def test_straight_run_in_lets_the_error_die_out() -> None:
    # The issue: 90 degrees at r_min then 0/1/2/3 km straight: ~328/167/23/7 m.
    misses = [_run_in_miss(s) for s in (0.0, 1000.0, 2000.0, 3000.0)]
    assert misses[0] > 250.0
    assert 100.0 < misses[1] < misses[0]
    assert misses[2] < 60.0 and misses[3] < 60.0


def test_legs_are_flown_one_by_one_not_looked_ahead() -> None:
    # A dog-leg: the vehicle goes to the corner and past its finish line before turning.
    pts = np.array([[0.0, 10000.0], [10000.0, 10000.0]])
    path = fly(pts, (0.0, 0.0), 0.0, V, RATE, acceptance=50.0)
    assert path.completed
    # While the first item is current the vehicle keeps (about) x = 0.
    before = path.times <= path.closest_time_s[0] - 10.0
    assert np.abs(path.positions[before, 0]).max() < 1.0
    assert path.miss_m[0] < 50.0


def test_max_time_bounds_the_flight() -> None:
    # A waypoint inside the turning circle, right beside the start, with a tiny radius.
    path = fly(np.array([[300.0, 0.0]]), (0.0, 0.0), 0.0, V, RATE, acceptance=1.0, max_time=50)
    assert path.duration <= 50.0 + 1e-6


def _step_response(guidance: Guidance) -> tuple[float, float]:
    """Half damped period (s) and overshoot ratio of the cross-track error after starting
    5 m beside a long northbound leg, heading along it (slow vehicle: linear regime)."""
    f = L1Follower(guidance, 25.0, 30.0, 5.0, 0.0, 0.0)
    a, b = (0.0, -1000.0), (0.0, 1e6)
    t, e = [], []
    for k in range(1500):
        f.waypoint_step(a, b, 0.1)
        t.append((k + 1) * 0.1)
        e.append(f.x)
    t_arr, e_arr = np.asarray(t), np.asarray(e)
    crossings = t_arr[1:][np.sign(e_arr[1:]) != np.sign(e_arr[:-1])]
    between = (t_arr > crossings[0]) & (t_arr < crossings[1])
    return float(crossings[1] - crossings[0]), float(-e_arr[between].min() / 5.0)


@pytest.mark.parametrize(("period", "damping"), [(20.0, 0.75), (30.0, 0.75), (20.0, 0.5)])
def test_l1_loop_has_the_period_and_damping_its_parameters_name(period, damping):
    # Linearised, update_waypoint's law is a second-order loop of natural period
    # NAVL1_PERIOD and damping NAVL1_DAMPING; without the roll lag it must be exactly that.
    half, overshoot = _step_response(
        Guidance(period=period, damping=damping, xtrack_i=0.0, roll_tau=0.0)
    )
    root = math.sqrt(1.0 - damping**2)
    assert half == pytest.approx(period / root / 2.0, rel=0.03)
    assert overshoot == pytest.approx(math.exp(-math.pi * damping / root), rel=0.1)
