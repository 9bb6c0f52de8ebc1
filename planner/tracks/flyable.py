"""The closed loop: smooth a vehicle's route, sample it, fly it, and build again where needed.

ArduPlane's L1 guidance (:mod:`planner.tracks.flight`) cuts and overshoots turns taken leg by
leg, so a track that meets every bound may still be flown too far from a task or too close
to a zone. :func:`flyable_track` flies each attempt's waypoints (at ``LOOP_DT``) and lets
:class:`planner.tracks.retry.RetryPolicy` decide whether and how to build again (longer
run-ins, more clearance; at most ``MAX_RETRIES`` times, the best attempt kept). What is still
wrong is said in the track's notes; the plan's flight check then refuses it.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import shapely

from planner.scenario import Scenario, Vehicle
from planner.tracks.flight import WP_RADIUS, FlownPath, Guidance, fly
from planner.tracks.flight_check import clearance_floor, zone_clearance
from planner.tracks.retry import (
    LOOP_CLEARANCE_MARGIN,
    RetryPolicy,
    Round,
    fallbacks,
)
from planner.tracks.sample import sample_waypoints
from planner.tracks.smooth import Failure, TrackError, smooth_builds
from planner.tracks.track import Track
from planner.tracks.turns import planned_radius, run_in_length

#: Time step of the closed loop's flights, s: twice the flight check's 0.1 s, measured within
#: 8 m of it on the paper and 20x200 scenarios (hence the retry margins), at a third the cost.
LOOP_DT = 0.2
#: The way home is flown by the loop where its waypoint line comes within this many L1
#: distances of a zone's clearance floor (measured: the flown path keeps within 0.25 L1 of
#: the waypoint line on the paper and random scenarios).
HOME_FLY_L1 = 1.0


@dataclasses.dataclass(frozen=True)
class _Attempt:
    """One round of the closed loop: the track, its waypoints and how they were flown."""

    track: Track
    waypoints: np.ndarray
    on_task: tuple[int, ...]
    miss: np.ndarray  # closest approach per task, m
    clearance: dict[str, float]  # zone id -> flown clearance, m (zones near the waypoints)
    cuts: dict[str, tuple[float, float]]  # zone flown inside the floor -> (flown, track) m
    score: tuple  # RetryPolicy.score


@dataclasses.dataclass(frozen=True, eq=False)
class _Zones:
    """The scenario's zones as the loop measures them."""

    polys: list[shapely.Polygon]
    union: shapely.Geometry | None


def flyable_track(
    scenario: Scenario,
    vehicle: Vehicle,
    legs: list,
    flies_home: bool,
    route: tuple[int, ...],
) -> tuple[Track, np.ndarray, tuple[int, ...], np.ndarray]:
    """The vehicle's track, its waypoints, the waypoint index on each task, and each task's
    closest approach when the vehicle's guidance flies them (:func:`planner.tracks.flight.fly`
    at ``LOOP_DT``, up to the item after the last task, and the way home too where it passes
    near a zone (:func:`_flight_end`); task items with param2 = ``mission.acceptance_radius``).

    Rounds as :class:`planner.tracks.retry.RetryPolicy` decides; the best is kept. A task
    still passed outside its radius, or a zone still flown inside the floor, is named in the
    track's notes with the flown numbers. Raises :class:`planner.tracks.smooth.TrackError`
    when not even the first round gives a track.
    """
    polys = [shapely.Polygon(z.polygon) for z in scenario.zones]
    zones = _Zones(polys, shapely.union_all(polys) if polys else None)
    policy = _policy(scenario, vehicle, route, zones.union)
    rnd: Round | None = policy.first(len(route))
    best: _Attempt | None = None
    for _round in range(policy.max_retries + 1):
        track = _smooth(scenario, vehicle, legs, flies_home, route, policy, rnd)
        if isinstance(track, Failure):
            if best is None:
                raise TrackError(track.message)
            break  # a retry asked for more than the geometry allows: keep the best so far
        attempt = _fly_attempt(scenario, vehicle, track, policy, zones)
        if best is None or attempt.score < best.score:
            best = attempt
        rnd = policy.next_round(rnd, attempt.miss, attempt.cuts)
        if rnd is None:
            break
    return _with_notes(scenario, route, best)


def _policy(
    scenario: Scenario, vehicle: Vehicle, route: tuple[int, ...], union: shapely.Geometry | None
) -> RetryPolicy:
    closest = math.inf
    if union is not None:
        stops = [vehicle.position, *(scenario.tasks[j].position for j in route)]
        closest = float(min(shapely.distance(union, shapely.points(stops))))
    return RetryPolicy(
        acceptance_radius=scenario.mission.acceptance_radius,
        safety=scenario.safety_distance,
        margin=scenario.mission.max_deviation,
        floor=clearance_floor(scenario) + LOOP_CLEARANCE_MARGIN,
        room=_clearance_room(scenario, closest),
        closest=closest,
    )


def _clearance_room(scenario: Scenario, closest: float) -> float:
    """How much clearance (m) the track may keep beyond ``safety_distance + max_deviation``:
    the track passes exactly through the start and the tasks, so no more than the stop
    nearest a zone (``closest`` m from it) leaves (inf without zones)."""
    if math.isinf(closest):
        return math.inf
    return max(0.0, closest - scenario.safety_distance - scenario.mission.max_deviation)


def _smooth(
    scenario: Scenario,
    vehicle: Vehicle,
    legs: list,
    flies_home: bool,
    route: tuple[int, ...],
    policy: RetryPolicy,
    rnd: Round,
) -> Track | Failure:
    """One round's track: the builds of :func:`planner.tracks.retry.fallbacks` for the
    round's clearance levels (:meth:`RetryPolicy.levels`)."""
    levels = policy.levels(rnd, bool(scenario.zones))
    if not levels:
        wide = scenario.safety_distance + scenario.mission.max_deviation + rnd.extra
        return Failure(f"vehicle {vehicle.id}: no room for {wide:g} m clearance")
    builds = fallbacks(
        levels, vehicle.r_min, planned_radius(vehicle), functools.partial(run_in_length, vehicle)
    )
    return smooth_builds(
        legs,
        builds,
        vehicle_id=vehicle.id,
        r_min=vehicle.r_min,
        zones=scenario.zones,
        start_heading=vehicle.heading_vector,
        return_home=flies_home,
        task_ids=[scenario.tasks[j].id for j in route],
        run_in_scale=list(rnd.run_in_scale),
    )


def _fly_attempt(
    scenario: Scenario, vehicle: Vehicle, track: Track, policy: RetryPolicy, zones: _Zones
) -> _Attempt:
    """Sample ``track``, fly its waypoints, and measure each task's miss and the clearance of
    the zones near the waypoint line."""
    mission = scenario.mission
    guidance = getattr(vehicle, "guidance", None) or Guidance()
    reach = HOME_FLY_L1 * guidance.l1_distance(vehicle.speed)  # how far the flight may stray
    waypoints, on_task = sample_waypoints(track, mission.max_deviation)
    upto = _flight_end(waypoints, on_task, zones.union, policy.floor + reach)
    miss, flown = _loop_flight(vehicle, waypoints[:upto], on_task, mission.acceptance_radius)
    # Only zones near the waypoint line can be flown inside the floor (cheaper than all).
    line = shapely.LineString(np.asarray(waypoints, dtype=float)[:upto])
    near = shapely.distance(line, zones.polys) < policy.floor + reach if zones.polys else []
    clearance = zone_clearance(
        [z for z, close in zip(scenario.zones, near, strict=True) if close], flown.positions
    )
    cuts = {
        z: (c, _track_clearance_at(scenario, z, flown.positions, track.points))
        for z, c in clearance.items()
        if c < policy.floor
    }
    score = policy.score(miss, cuts)
    return _Attempt(track, waypoints, on_task, miss, clearance, cuts, score)


def _with_notes(
    scenario: Scenario, route: tuple[int, ...], best: _Attempt
) -> tuple[Track, np.ndarray, tuple[int, ...], np.ndarray]:
    """The best attempt, its track noting each task flown outside its radius and each zone
    flown inside the floor."""
    mission = scenario.mission
    track, miss = best.track, best.miss
    off = [
        f"task {scenario.tasks[j].id} is flown {m:.0f} m off (acceptance radius "
        f"{mission.acceptance_radius:g} m): no room for a run-in the guidance settles on"
        for j, m in zip(route, miss, strict=True)
        if m > mission.acceptance_radius
    ]
    off += [
        f"zone {z} is flown {c:.0f} m from (floor {clearance_floor(scenario):g} m): the "
        "autopilot cuts the waypoints' corners and no wider track fits"
        for z, c in best.clearance.items()
        if c < clearance_floor(scenario)
    ]
    if off:
        track = dataclasses.replace(track, notes=(*track.notes, *off))
    return track, np.asarray(best.waypoints, dtype=float), tuple(int(k) for k in best.on_task), miss


def _flight_end(
    waypoints: np.ndarray,
    on_task: tuple[int, ...],
    union: shapely.Geometry | None,
    near: float,
) -> int:
    """How many waypoint rows the loop flies: up to the item after the last task (what comes
    later cannot change how the tasks are passed), or all of them (the way home) where the
    rest of the waypoint line comes within ``near`` m of the zones ``union`` (the floor plus
    ``HOME_FLY_L1`` L1 distances: the flown path keeps within about 0.25 L1 of its waypoint
    line)."""
    end = min(len(waypoints), on_task[-1] + 2) if on_task else len(waypoints)
    if end >= len(waypoints) or union is None:
        return end
    rest = shapely.LineString(np.asarray(waypoints, dtype=float)[end - 1 :])
    return len(waypoints) if float(shapely.distance(rest, union)) < near else end


def _track_clearance_at(
    scenario: Scenario, zone_id: str, flown: np.ndarray, track_points: np.ndarray
) -> float:
    """The track's distance (m) to zone ``zone_id`` where the flown path comes closest to it:
    at the track sample nearest that flown point."""
    zone = shapely.Polygon(next(z.polygon for z in scenario.zones if z.id == zone_id))
    x = flown[int(np.argmin(shapely.distance(shapely.points(flown), zone)))]
    q = track_points[int(np.argmin(np.hypot(*(track_points - x).T)))]
    return float(shapely.distance(shapely.Point(q), zone))


def _loop_flight(
    vehicle: Vehicle, waypoints: np.ndarray, on_task: tuple[int, ...], acceptance: float
) -> tuple[np.ndarray, FlownPath]:
    """Closest approach (m, inf if never reached) to each task when the vehicle's guidance
    flies the mission items ``waypoints[1:]`` from its start, and the flown path."""
    wp = np.asarray(waypoints, dtype=float)
    acc = np.zeros(len(wp))
    acc[list(on_task)] = acceptance
    if vehicle.heading is not None:
        heading = float(vehicle.heading)
    else:  # no heading given: it sets off towards the first item
        heading = math.degrees(math.atan2(wp[1, 0] - wp[0, 0], wp[1, 1] - wp[0, 1]))
    guidance = getattr(vehicle, "guidance", None) or Guidance()
    flown = fly(
        wp[1:],
        (float(wp[0, 0]), float(wp[0, 1])),
        heading,
        vehicle.speed,
        vehicle.max_turn_rate,
        guidance,
        acceptance=acc[1:],
        wp_radius=getattr(guidance, "wp_radius", WP_RADIUS),
        dt=LOOP_DT,
    )
    miss = np.array([flown.miss_m[k - 1] for k in on_task], dtype=float)
    return np.where(np.isfinite(miss), miss, np.inf), flown
