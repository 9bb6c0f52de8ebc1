"""plan.geojson: valid RFC 7946 (lon/lat order, closed CCW exteriors), every kind of feature."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from shapely.geometry import Point, shape

from groundstation.formats.geojson import plan_geojson
from planner.assignment.solve import Assignment
from planner.plan_result import PlanResult, VehiclePlan
from planner.scenario import Scenario


def hand_made_plan(scenario: Scenario) -> PlanResult:
    """Vehicle 1 visits tasks a then b; vehicle 2 has nothing; c and d are unassigned."""
    v1, v2 = scenario.vehicles
    a, b = scenario.tasks[0].position, scenario.tasks[1].position
    route = np.array([v1.position, (600.0, 2700.0), a, b])
    track = SimpleNamespace(
        points=np.array([v1.position, (100, 1000), (300, 2000), a, b]), length=6000.0
    )
    waypoints = np.array([v1.position, (300.0, 2000.0), a, b])
    plans = (
        VehiclePlan(
            vehicle=v1,
            task_indices=(0, 1),
            task_ids=("a", "b"),
            route_points=route,
            predicted_length=5800.0,
            predicted_objective=90.0,
            track=track,
            waypoints=waypoints,
            task_waypoint_indices=(2, 3),
        ),
        VehiclePlan(
            v2, (), (), np.array([v2.position]), 0.0, 0.0, waypoints=np.array([v2.position])
        ),
    )
    return PlanResult(
        scenario_name=scenario.name,
        assignment=Assignment(routes=((0, 1), ()), objective=90.0, solver="greedy", seed=0),
        vehicles=plans,
        predicted_objective=90.0,
        flown_objective=89.0,
        unassigned=("c", "d"),
        unassigned_reasons={"c": "not profitable", "d": "not profitable"},
        timings_s={"paths": 0.0, "assign": 0.0, "smooth": 0.0, "total": 0.0},
    )


def signed_area(ring: list[list[float]]) -> float:
    xy = np.asarray(ring)
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def test_geojson_is_valid_and_complete(tiny_scenario: Scenario) -> None:
    result = hand_made_plan(tiny_scenario)
    doc = json.loads(json.dumps(plan_geojson(tiny_scenario, result), allow_nan=False))
    assert doc["type"] == "FeatureCollection"
    kinds: dict[str, list[dict]] = {}
    for feature in doc["features"]:
        assert feature["type"] == "Feature"
        geom = shape(feature["geometry"])  # shapely accepts every geometry
        assert geom.is_valid and not geom.is_empty
        kinds.setdefault(feature["properties"]["kind"], []).append(feature)
        if feature["geometry"]["type"] == "Polygon":
            for k, ring in enumerate(feature["geometry"]["coordinates"]):
                assert ring[0] == ring[-1]
                # RFC 7946 right-hand rule: exterior counter-clockwise, holes clockwise.
                assert (signed_area(ring) > 0) == (k == 0)
    assert {k: len(v) for k, v in kinds.items()} == {
        "no_fly_zone": 1,
        "safety_margin": 1,
        "predicted_route": 1,
        "track": 1,
        "waypoint": 4,
        "task": 4,
        "vehicle_start": 2,
    }
    zone = kinds["no_fly_zone"][0]
    assert zone["properties"]["id"] == "lake"
    margin = shape(kinds["safety_margin"][0]["geometry"])
    assert margin.contains(shape(zone["geometry"]))
    waypoints = {f["properties"]["index"]: f["properties"] for f in kinds["waypoint"]}
    assert (
        waypoints[2]["task"] == "a" and waypoints[3]["task"] == "b" and "task" not in waypoints[1]
    )
    tasks = {f["properties"]["id"]: f["properties"] for f in kinds["task"]}
    assert (tasks["a"]["vehicle"], tasks["a"]["order"]) == ("1", 1)
    assert (tasks["b"]["vehicle"], tasks["b"]["order"]) == ("1", 2)
    assert tasks["c"]["vehicle"] is None and tasks["c"]["order"] is None


def test_coordinates_are_lon_lat_with_enough_decimals(tiny_scenario: Scenario) -> None:
    doc = plan_geojson(tiny_scenario, hand_made_plan(tiny_scenario))
    task_a = next(f for f in doc["features"] if f["properties"].get("id") == "a")
    lon, lat = task_a["geometry"]["coordinates"]
    want_lat, want_lon = tiny_scenario.frame.to_geodetic(*tiny_scenario.tasks[0].position)
    assert (lat, lon) == pytest.approx((want_lat, want_lon), abs=1e-8)
    assert 47 < lat < 48 and 8 < lon < 9  # Zurich: latitude second
    x, y = tiny_scenario.frame.to_local(lat, lon)
    assert Point(x, y).distance(Point(tiny_scenario.tasks[0].position)) < 0.01
