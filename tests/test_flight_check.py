"""The plan-time flight check: scenario guidance, misses found, plan.json/plan.png, the CLI."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import planner.pipeline
from groundstation.cli import main
from planner.assignment.problem import Problem
from planner.errors import ScenarioError
from planner.load import parse_scenario
from planner.paths import cost_matrix
from planner.plan_result import PlanResult, VehiclePlan
from planner.tracks.flight import Guidance
from planner.tracks.flight_check import (
    check_flight,
    clearance_cuts,
    clearance_floor,
    cuts_message,
    flight_check_error,
    misses_message,
)

V, RATE = 200.0, 6.0
R_MIN = V / math.radians(RATE)


def _scenario(task_xy, **guidance):
    vehicle = {"id": 1, "position": [0, 0], "heading": 0, "speed": V, "max_turn_rate": RATE}
    if guidance:
        vehicle["guidance"] = guidance
    return parse_scenario(
        {
            "name": "check",
            "origin": {"lat": 45.0, "lon": 10.0},
            "mission": {"acceptance_radius": 100, "max_deviation": 50},
            "vehicles": [vehicle],
            "tasks": [{"id": "t", "position": list(task_xy), "score": 10}],
            "no_fly_zones": [{"id": "Z", "polygon": [[-9000, 2000], [-6000, 2000], [-6000, 5000]]}],
        }
    )


def _plan(scenario, waypoints: np.ndarray, task_row: int) -> VehiclePlan:
    return VehiclePlan(
        vehicle=scenario.vehicles[0],
        task_indices=(0,),
        task_ids=("t",),
        route_points=waypoints,
        predicted_length=0.0,
        predicted_objective=0.0,
        waypoints=waypoints,
        task_waypoint_indices=(task_row,),
    )


def _check(scenario, waypoints: np.ndarray, task_row: int):
    problem = Problem.from_scenario(scenario, cost_matrix(scenario).lengths)
    return check_flight(scenario, problem, 0, _plan(scenario, waypoints, task_row))


def _arc(radius: float, step_deg: float, total_deg: float) -> np.ndarray:
    angles = np.radians(np.arange(step_deg, total_deg + 1e-9, step_deg))
    return np.column_stack([radius - radius * np.cos(angles), radius * np.sin(angles)])


def test_a_turn_at_r_min_through_the_task_is_a_miss():
    # Start north, turn right at r_min in 15-degree chords; the task sits mid-turn (90 deg).
    turn = _arc(R_MIN, 15.0, 180.0)
    task_row = 6  # 90 degrees: row 0 is the start
    waypoints = np.vstack([[0.0, 0.0], turn, turn[-1] + [0.0, -20000.0]])
    scenario = _scenario(tuple(waypoints[task_row]))
    flight = _check(scenario, waypoints, task_row)
    (task,) = flight.tasks
    assert task.miss_m > task.radius_m == 100.0
    assert flight.misses == (task,)
    assert flight.objective == 0.0  # a task not done earns nothing
    assert flight.completed
    message = misses_message([("1", task)])
    assert message.startswith(f"vehicle 1: task t passed {task.miss_m:.0f} m from it")
    assert "\n" not in message and "--allow-misses" in message


def test_a_straight_run_in_passes_the_task():
    # The same turn, then 4 km straight to the task.
    turn = _arc(R_MIN, 15.0, 90.0)
    task = turn[-1] + [4000.0, 0.0]
    waypoints = np.vstack([[0.0, 0.0], turn, [task], [task + np.array([20000.0, 0.0])]])
    task_row = len(turn) + 1
    scenario = _scenario(tuple(task))
    flight = _check(scenario, waypoints, task_row)
    (visit,) = flight.tasks
    assert visit.within and not flight.misses
    assert visit.miss_m < 50.0
    assert flight.objective > 0.0
    # Arrives about when flying the path at speed says.
    assert visit.time_s == pytest.approx((R_MIN * math.pi / 2 + 4000.0) / V, rel=0.1)
    # The flown path is as long as the time flown, and its clearance is measured.
    assert flight.length_m == pytest.approx(V * flight.duration_s, rel=1e-3)
    assert 0.0 < flight.clearance_m == flight.zone_clearance_m["Z"]


def test_slower_guidance_misses_more():
    turn = _arc(R_MIN, 15.0, 90.0)
    task = turn[-1] + [1500.0, 0.0]
    waypoints = np.vstack([[0.0, 0.0], turn, [task], [task + np.array([20000.0, 0.0])]])
    row = len(turn) + 1
    quick = _check(_scenario(tuple(task), period=12, damping=0.75), waypoints, row)
    slow = _check(_scenario(tuple(task), period=30, damping=0.75), waypoints, row)
    assert slow.tasks[0].miss_m > quick.tasks[0].miss_m


def test_scenario_guidance_defaults_and_validation():
    assert _scenario((5000, 5000)).vehicles[0].guidance == Guidance()
    g = _scenario((5000, 5000), period=15, damping=0.8, wp_radius=60).vehicles[0].guidance
    assert (g.law, g.period, g.damping, g.wp_radius) == ("l1", 15.0, 0.8, 60.0)
    with pytest.raises(ScenarioError) as err:
        _scenario((5000, 5000), law="pure-pursuit", period=0, damping=1.2)
    text = str(err.value)
    assert "vehicles[0].guidance.law" in text
    assert "vehicles[0].guidance.period" in text
    assert "vehicles[0].guidance.damping" in text


def test_plan_json_and_png_carry_the_flight(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["plan", "missions/paper-4x12.yaml", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "flight check" in result.output
    doc = json.loads((out / "plan.json").read_text())
    n_within = 0
    for v in doc["vehicles"]:
        flight = v["flight"]
        assert [t["id"] for t in flight["tasks"]] == v["tasks"]
        assert flight["guidance"] == {"law": "l1", "period": 20.0, "damping": 0.75, "wp_radius": 90}
        assert flight["length_m"] >= 0.95 * v["waypoint_length_m"]
        assert flight["clearance_m"] == min(flight["zone_clearance_m"].values())
        times = [t["time_s"] for t in flight["tasks"]]
        assert times == sorted(times)
        for t in flight["tasks"]:
            assert t["within"] == (t["miss_m"] <= t["radius_m"])
            n_within += t["within"]
        assert flight["misses"] == sum(not t["within"] for t in flight["tasks"])
    assert doc["flight_check"]["within"] == n_within
    assert doc["flight_check"]["tasks"] == sum(len(v["tasks"]) for v in doc["vehicles"])
    assert (out / "plan.png").stat().st_size > 0


def test_a_missed_task_fails_the_plan_unless_allowed(tmp_path, monkeypatch):
    # Whatever the tracks, inject one miss into the check and see the CLI refuse to write.
    real = planner.pipeline.check_flight

    def one_miss(scenario, problem, i, plan):
        flight = real(scenario, problem, i, plan)
        if i != 1:
            return flight
        first = dataclasses.replace(flight.tasks[0], miss_m=1234.0)
        return dataclasses.replace(flight, tasks=(first, *flight.tasks[1:]))

    monkeypatch.setattr(planner.pipeline, "check_flight", one_miss)
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["plan", "missions/tiny-2x4.yaml", "--out", str(out)])
    assert result.exit_code == 1
    line = result.output.strip().splitlines()[-1]
    assert line.startswith("Error: vehicle 2: task ")
    assert "1234 m" in line and "--allow-misses" in line
    assert "Traceback" not in result.output
    assert not out.exists()  # nothing written
    result = CliRunner().invoke(
        main, ["plan", "missions/tiny-2x4.yaml", "--out", str(out), "--allow-misses"]
    )
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "plan.json").read_text())
    v2 = next(v for v in doc["vehicles"] if v["id"] == "2")
    assert v2["flight"]["tasks"][0]["miss_m"] == 1234.0
    assert v2["flight"]["tasks"][0]["within"] is False


def _corner_scenario(zone_gap: float):
    """North 10 km, then a right-angle turn east to the task; a zone north of the corner,
    ``zone_gap`` m beyond it (safety distance 3000 m, max_deviation 50 m: floor 2950 m)."""
    return parse_scenario(
        {
            "name": "corner",
            "origin": {"lat": 45.0, "lon": 10.0},
            "safety_distance": 3000,
            "mission": {"acceptance_radius": 100, "max_deviation": 50},
            "vehicles": [
                {"id": 1, "position": [0, 0], "heading": 0, "speed": V, "max_turn_rate": RATE}
            ],
            "tasks": [{"id": "t", "position": [20000, 10000], "score": 10}],
            "no_fly_zones": [
                {
                    "id": "N",
                    "polygon": [
                        [-3000, 10000 + zone_gap],
                        [3000, 10000 + zone_gap],
                        [0, 16000 + zone_gap],
                    ],
                }
            ],
        }
    )


def test_a_flown_path_inside_the_clearance_floor_is_refused():
    # The waypoint line keeps 3150 m from the zone (more than the safety distance), but the
    # guidance overshoots the corner towards it: the flown path comes far inside the 2950 m
    # floor.
    scenario = _corner_scenario(3150.0)
    waypoints = np.array([[0.0, 0.0], [0.0, 10000.0], [20000.0, 10000.0]])
    flight = _check(scenario, waypoints, 2)
    assert clearance_floor(scenario) == 2950.0
    assert flight.tasks[0].within  # the task is done: only the clearance fails
    assert flight.zone_clearance_m["N"] < 2950.0
    result = PlanResult(
        scenario_name="corner",
        assignment=None,
        vehicles=(dataclasses.replace(_plan(scenario, waypoints, 2), flight=flight),),
        predicted_objective=0.0,
        flown_objective=0.0,
        unassigned=(),
        unassigned_reasons={},
        timings_s={},
    )
    (cut,) = clearance_cuts(result, scenario)
    assert (cut.vehicle_id, cut.zone_id, cut.floor_m) == ("1", "N", 2950.0)
    message = flight_check_error(result, scenario)
    assert message == cuts_message([cut])
    assert message.startswith(f"vehicle 1: flown {cut.clearance_m:.0f} m from zone N, inside ")
    assert "2950 m" in message and "--allow-misses" in message and "\n" not in message
    # A missed task as well: the task is named first, the cut counted.
    missed = dataclasses.replace(flight.tasks[0], miss_m=500.0)
    both = dataclasses.replace(
        result,
        vehicles=(
            dataclasses.replace(
                result.vehicles[0], flight=dataclasses.replace(flight, tasks=(missed,))
            ),
        ),
    )
    text = flight_check_error(both, scenario)
    assert text.startswith("vehicle 1: task t passed 500 m from it")
    assert "1 zone flown inside the clearance floor too" in text
    # Far enough from the corner (the overshoot of a right angle at r_min is about 2 km),
    # the same waypoints pass.
    far = _corner_scenario(5500.0)
    clear = dataclasses.replace(
        result,
        vehicles=(dataclasses.replace(result.vehicles[0], flight=_check(far, waypoints, 2)),),
    )
    assert clearance_cuts(clear, far) == () and flight_check_error(clear, far) is None


def test_a_flown_path_cutting_a_zone_fails_the_plan_unless_allowed(tmp_path, monkeypatch):
    # Inject a flown clearance of 123 m from the lake for vehicle 2 (floor 300 - 10 m).
    real = planner.pipeline.check_flight

    def cut(scenario, problem, i, plan):
        flight = real(scenario, problem, i, plan)
        if i != 1:
            return flight
        zones = {**flight.zone_clearance_m, "lake": 123.0}
        return dataclasses.replace(flight, zone_clearance_m=zones, clearance_m=123.0)

    monkeypatch.setattr(planner.pipeline, "check_flight", cut)
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["plan", "missions/tiny-2x4.yaml", "--out", str(out)])
    assert result.exit_code == 1
    line = result.output.strip().splitlines()[-1]
    assert line.startswith("Error: vehicle 2: flown 123 m from zone lake, inside the clearance ")
    assert "290 m" in line and "--allow-misses" in line
    assert "Traceback" not in result.output
    assert not out.exists()  # nothing written
    result = CliRunner().invoke(
        main, ["plan", "missions/tiny-2x4.yaml", "--out", str(out), "--allow-misses"]
    )
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "plan.json").read_text())
    v2 = next(v for v in doc["vehicles"] if v["id"] == "2")
    assert v2["flight"]["zone_clearance_m"]["lake"] == 123.0
    assert v2["flight"]["clearance_m"] == 123.0
