"""A plan as GeoJSON (RFC 7946) for GIS tools: zones, margins, routes, tracks, waypoints, tasks.

Coordinates are ``[lon, lat]`` with 8 decimals (tracks thinned to 0.5 m); polygon exteriors run
counter-clockwise (the right-hand rule of RFC 7946 section 3.1.6). Every feature
has a ``kind`` property: ``no_fly_zone``, ``safety_margin``, ``predicted_route``,
``track``, ``waypoint``, ``task``, ``vehicle_start``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
from shapely.geometry import LineString, Polygon
from shapely.geometry.polygon import orient

from planner.scenario import Scenario

if TYPE_CHECKING:
    from planner.plan_result import PlanResult, VehiclePlan

DECIMALS = 8
# The smoothed track is sampled every few metres; GIS needs far fewer points than that.
TRACK_TOLERANCE_M = 0.5


def plan_geojson(scenario: Scenario, result: PlanResult) -> dict[str, Any]:
    """A FeatureCollection of the scenario's zones and the plan's routes, tracks and points.

    In this order: the zones, their safety margins, each vehicle's predicted route,
    track and waypoints, the tasks (with the vehicle and order that visit them), and
    the vehicles' starts.
    """
    features = _zone_features(scenario)
    for plan in result.vehicles:
        if plan.task_indices:
            features += _vehicle_features(scenario, plan)
    features += _task_features(scenario, result)
    for vehicle in scenario.vehicles:
        lat, lon = scenario.frame.to_geodetic(*vehicle.position)
        features.append(_feature(_point(lat, lon), kind="vehicle_start", id=vehicle.id))
    return {
        "type": "FeatureCollection",
        "name": scenario.name,
        "features": features,
    }


def _zone_features(scenario: Scenario) -> list[dict[str, Any]]:
    """Every no-fly zone, then every zone's safety margin."""
    zones = [
        _feature(_polygon(scenario, Polygon(zone.polygon)), kind="no_fly_zone", id=zone.id)
        for zone in scenario.zones
    ]
    margins = [
        _feature(
            _polygon(
                scenario, Polygon(zone.polygon).buffer(scenario.safety_distance, quad_segs=16)
            ),
            kind="safety_margin",
            id=zone.id,
            distance_m=float(scenario.safety_distance),
        )
        for zone in scenario.zones
    ]
    return zones + margins


def _vehicle_features(scenario: Scenario, plan: VehiclePlan) -> list[dict[str, Any]]:
    """One vehicle's predicted route, smoothed track and waypoints (those on a task say so)."""
    vid = plan.vehicle.id
    features = [
        _feature(
            _line(scenario, plan.route_points),
            kind="predicted_route",
            vehicle=vid,
            length_m=round(plan.predicted_length, 3),
        )
    ]
    if plan.track is not None:
        features.append(
            _feature(
                _line(scenario, _simplified(plan.track.points)),
                kind="track",
                vehicle=vid,
                length_m=round(float(plan.track.length), 3),
            )
        )
    on_task = dict(zip(plan.task_waypoint_indices, plan.task_indices, strict=True))
    lats, lons = scenario.frame.to_geodetic(plan.waypoints[:, 0], plan.waypoints[:, 1])
    for row, (lat, lon) in enumerate(zip(np.atleast_1d(lats), np.atleast_1d(lons), strict=True)):
        props: dict[str, Any] = {"kind": "waypoint", "vehicle": vid, "index": row}
        if row in on_task:
            props["task"] = scenario.tasks[on_task[row]].id
        features.append(_feature(_point(lat, lon), **props))
    return features


def _task_features(scenario: Scenario, result: PlanResult) -> list[dict[str, Any]]:
    """Every task, with the vehicle that visits it and in which place (null: unassigned)."""
    assigned = {
        task_index: (plan.vehicle.id, order)
        for plan in result.vehicles
        for order, task_index in enumerate(plan.task_indices, start=1)
    }
    features = []
    for index, task in enumerate(scenario.tasks):
        lat, lon = scenario.frame.to_geodetic(*task.position)
        vid, order = assigned.get(index, (None, None))
        features.append(
            _feature(
                _point(lat, lon),
                kind="task",
                id=task.id,
                vehicle=vid,
                order=order,
                score=task.score,
            )
        )
    return features


def _feature(geometry: dict[str, Any], **properties: Any) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _point(lat: float, lon: float) -> dict[str, Any]:
    return {
        "type": "Point",
        "coordinates": [round(float(lon), DECIMALS), round(float(lat), DECIMALS)],
    }


def _line(scenario: Scenario, xy: np.ndarray) -> dict[str, Any]:
    return {"type": "LineString", "coordinates": _lonlat(scenario, np.asarray(xy, dtype=float))}


def _polygon(scenario: Scenario, local: Polygon) -> dict[str, Any]:
    """A local-frame polygon as a GeoJSON Polygon, exterior counter-clockwise in lon/lat."""
    ring = np.asarray(local.exterior.coords, dtype=float)
    coords = _lonlat(scenario, ring)
    geodetic = orient(Polygon(coords), sign=1.0)
    rings = [geodetic.exterior.coords, *(r.coords for r in geodetic.interiors)]
    return {"type": "Polygon", "coordinates": [_rounded(r) for r in rings]}


def _lonlat(scenario: Scenario, xy: np.ndarray) -> list[list[float]]:
    lats, lons = scenario.frame.to_geodetic(xy[:, 0], xy[:, 1])
    return _rounded(np.column_stack([lons, lats]))


def _rounded(coords: Iterable[Any]) -> list[list[float]]:
    return np.round(np.asarray(coords, dtype=float), DECIMALS).tolist()


def _simplified(points: np.ndarray) -> np.ndarray:
    """The track's dense samples thinned to those that matter at TRACK_TOLERANCE_M."""
    line = LineString(np.asarray(points, dtype=float))
    return np.asarray(line.simplify(TRACK_TOLERANCE_M, preserve_topology=False).coords)
