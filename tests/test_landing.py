"""mission.end: land: the approach waypoint (clear of zones), the items built, each profile's
rules, PX4's landing feasibility rules, the plan's flight over the approach, and the
simulator landing."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely

from groundstation.mission_build import build_mission
from mavproto.items import Command, Frame, MissionItem, MissionType
from mavproto.profiles import ARDUPILOT_COPTER, ARDUPILOT_PLANE, PX4
from planner.errors import PlanningError
from planner.landing import GLIDE_SLOPE_DEG, approach_length, approach_point
from planner.load import load_scenario
from planner.pipeline import plan_scenario
from planner.scenario import NoFlyZone, Scenario
from planner.tracks.flight_check import clearance_floor
from sitl_mock.flight import Flight, Target
from sitl_mock.vehicle import SimVehicle, VehicleConfig

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
M = MissionType.MISSION
PX4_FW_LND_ANG_DEFAULT = 5.0  # PX4 fw_pos_control params: FW_LND_ANG


def _land(scenario: Scenario, **mission) -> Scenario:
    return replace(scenario, mission=replace(scenario.mission, end="land", **mission))


@pytest.fixture(scope="module")
def cmac() -> Scenario:
    """cmac-2x6-firmware with vehicle 1 and its three northern tasks, ending in a landing."""
    s = load_scenario(MISSIONS / "cmac-2x6-firmware.yaml")
    tasks = tuple(t for t in s.tasks if t.id in ("t1", "t2", "t3"))
    return _land(replace(s, vehicles=s.vehicles[:1], tasks=tasks))


# -- the approach -----------------------------------------------------------------------


def test_the_approach_is_a_glide_px4_and_arduplane_take():
    d = approach_length(100.0)
    assert d == pytest.approx(100.0 / math.tan(math.radians(GLIDE_SLOPE_DEG)))
    assert 100.0 / d <= math.tan(math.radians(PX4_FW_LND_ANG_DEFAULT + 0.1))
    assert 8 * 100.0 < d < 20 * 100.0


def test_without_zones_the_approach_lies_towards_the_last_task(cmac: Scenario):
    open_field = replace(cmac, zones=())
    vehicle = open_field.vehicles[0]
    a = approach_point(open_field, vehicle, (3000.0, 4000.0))
    assert math.hypot(*a) == pytest.approx(approach_length(open_field.mission.altitude))
    assert math.atan2(a[0], a[1]) == pytest.approx(math.atan2(3000.0, 4000.0))


def test_a_zone_across_the_straight_in_turns_the_approach_clear_of_it(cmac: Scenario):
    vehicle = cmac.vehicles[0]
    # the last task t3 is due north; the ridge lies across that line 1400 m out
    straight = shapely.LineString([(0, 0), (0, approach_length(cmac.mission.altitude))])
    ridge = shapely.Polygon(next(z.polygon for z in cmac.zones if z.id == "ridge"))
    assert straight.distance(ridge) < cmac.safety_distance
    a = approach_point(cmac, vehicle, cmac.task("t3").position)
    leg = shapely.LineString([vehicle.position, a])
    zones = shapely.union_all([shapely.Polygon(z.polygon) for z in cmac.zones])
    assert leg.distance(zones) >= cmac.safety_distance
    assert shapely.Point(a).distance(zones) >= cmac.safety_distance + 2 * vehicle.r_min
    # the nearest clear direction: within 45 degrees of the straight-in one
    assert abs(math.degrees(math.atan2(a[0], a[1]))) <= 45.0


def test_no_clear_approach_is_an_error_naming_the_vehicle(cmac: Scenario):
    # an annulus 500..700 m round home, in four quarters: every straight way in crosses it
    def quarter(k: int) -> NoFlyZone:
        t = np.linspace(k * math.pi / 2, (k + 1) * math.pi / 2, 10)
        outer = [(700 * math.cos(a), 700 * math.sin(a)) for a in t]
        inner = [(500 * math.cos(a), 500 * math.sin(a)) for a in t[::-1]]
        return NoFlyZone(f"q{k}", tuple(outer + inner))

    walled = replace(cmac, zones=tuple(quarter(k) for k in range(4)), safety_distance=50.0)
    with pytest.raises(PlanningError, match="vehicle 1: no straight landing approach"):
        approach_point(walled, walled.vehicles[0], (0.0, 3000.0))


# -- the items --------------------------------------------------------------------------


def _items(scenario: Scenario, **mission) -> list[MissionItem]:
    scenario = replace(scenario, mission=replace(scenario.mission, **mission))
    wps = np.array([(0.0, 0.0), (0.0, 1500.0), (0.0, 3000.0), (800.0, 1200.0), (0.0, 0.0)])
    return build_mission(scenario, scenario.vehicles[0], wps, [2])


def test_the_mission_ends_with_the_approach_waypoint_and_nav_land_at_home(cmac: Scenario):
    items = _items(cmac)
    home, *_, approach, land = items
    assert [i.seq for i in items] == list(range(len(items)))
    assert Command.DO_LAND_START not in [i.command for i in items]
    assert approach.command == Command.NAV_WAYPOINT and approach.z == cmac.mission.altitude
    assert land.command == Command.NAV_LAND and land.frame == Frame.GLOBAL_RELATIVE_ALT
    assert (land.x, land.y, land.z) == (home.x, home.y, 0.0)
    assert land.param1 == 0.0  # ArduPlane: abort to the takeoff altitude (Plane::do_land)
    lat, lon = cmac.frame.to_geodetic(800.0, 1200.0)
    assert (approach.x, approach.y) == pytest.approx((lat, lon), abs=1e-7)
    assert [i.command for i in items[1:-1]] == [Command.NAV_TAKEOFF] + [16] * 3


def test_land_start_puts_do_land_start_at_the_approach_waypoint(cmac: Scenario):
    items = _items(cmac, land_start=True)
    start, approach, land = items[-3:]
    assert start.command == Command.DO_LAND_START
    assert (start.x, start.y, start.z) == (approach.x, approach.y, approach.z)
    assert land.command == Command.NAV_LAND


@pytest.mark.parametrize("land_start", [False, True])
@pytest.mark.parametrize("profile", [ARDUPILOT_PLANE, ARDUPILOT_COPTER, PX4], ids=lambda p: p.name)
def test_every_profile_stores_the_landing_as_sent(cmac: Scenario, profile, land_start):
    items = _items(cmac, land_start=land_start)
    sent = [profile.to_send(i) for i in (items if profile.home_at_seq0 else items[1:])]
    assert [profile.refusal(i, M) for i in sent] == [None] * len(sent)
    for item in sent[-3:]:
        back = profile.stored(item, M)
        assert (back.command, back.wire_x, back.wire_y) == (
            item.command,
            item.wire_x,
            item.wire_y,
        )
    if land_start and profile is PX4:
        # parse_mavlink_mission_item takes DO_LAND_START only in MAV_FRAME_MISSION
        start = sent[-3]
        assert (start.frame, start.x, start.y, start.z) == (Frame.MISSION, 0.0, 0.0, 0.0)
        assert PX4.refusal(replace(start, frame=Frame.GLOBAL_RELATIVE_ALT), M) is not None
    if land_start and profile is ARDUPILOT_PLANE:
        # AP_Mission::stored_in_location: the location comes back, in frame 3
        back = profile.stored(sent[-3], M)
        assert back.frame == Frame.GLOBAL_RELATIVE_ALT and back.z == pytest.approx(sent[-3].z)


def _px4_fixed_wing_landing_problem(items: list[MissionItem], fw_lnd_ang: float) -> str | None:
    """PX4's FeasibilityChecker on a fixed wing, the landing rules only (checkFixedWingLanding,
    checkFixedWindLandApproach, checkTakeoffLandAvailable with MIS_TKO_LAND_REQ 2)."""
    land_start, approach_index, valid = -1, -1, False
    for k, it in enumerate(items):
        if it.command == Command.DO_LAND_START:
            if land_start >= 0:
                return "more than one land start"
            land_start = k
        if it.command == Command.NAV_LAND and k > 0:
            approach_index = k - 1
            prev = items[k - 1]
            if prev.command not in (Command.NAV_WAYPOINT, 31):
                return "unsupported landing approach entrance waypoint type"
            rise = prev.z - it.z
            if rise <= 0:
                return "the approach waypoint must be above the landing point"
            lat0 = math.radians(prev.x)
            dist = 6371000.0 * math.hypot(
                math.radians(it.x - prev.x), math.radians(it.y - prev.y) * math.cos(lat0)
            )
            if rise / dist > math.tan(math.radians(fw_lnd_ang + 0.1)):
                return "the landing glide slope is steeper than the vehicle setting"
            valid = True
    if land_start >= 0 and land_start > approach_index:
        return "invalid land start"
    return None if valid else "Landing waypoint/pattern required"


@pytest.mark.parametrize("land_start", [False, True])
def test_px4_finds_the_planned_landing_valid(cmac: Scenario, land_start: bool):
    scenario = _land(cmac, land_start=land_start)
    p = plan_scenario(scenario).vehicles[0]
    items = build_mission(scenario, p.vehicle, p.waypoints, p.task_waypoint_indices)
    assert (items[-3].command == Command.DO_LAND_START) == land_start
    sent = [PX4.to_send(i) for i in items[1:]]
    assert _px4_fixed_wing_landing_problem(sent, PX4_FW_LND_ANG_DEFAULT) is None
    # ... and the check can fail: an approach at half the distance is too steep
    steep = list(sent)
    a, land = steep[-2], steep[-1]
    steep[-2] = replace(a, x=(a.x + land.x) / 2, y=(a.y + land.y) / 2)
    assert "steeper" in _px4_fixed_wing_landing_problem(steep, PX4_FW_LND_ANG_DEFAULT)
    rtl = replace(cmac, mission=replace(cmac.mission, end="rtl"))
    q = plan_scenario(rtl).vehicles[0]
    rtl_items = build_mission(rtl, q.vehicle, q.waypoints, q.task_waypoint_indices)
    assert _px4_fixed_wing_landing_problem(
        [PX4.to_send(i) for i in rtl_items[1:]], PX4_FW_LND_ANG_DEFAULT
    ) == ("Landing waypoint/pattern required")


# -- the plan ---------------------------------------------------------------------------


def test_the_plan_flies_home_through_the_approach_clear_of_the_zones(cmac: Scenario):
    plan = plan_scenario(cmac)
    p = plan.vehicles[0]
    home = np.asarray(p.vehicle.position)
    assert np.allclose(p.waypoints[-1], home)
    length = approach_length(cmac.mission.altitude)
    assert np.hypot(*(p.waypoints[-2] - home)) == pytest.approx(length, abs=0.5)
    assert np.allclose(p.route_points[-1], home)
    assert plan.misses == ()
    flight = p.flight
    assert flight is not None and flight.completed
    # the flight check flew the final leg: it ends at home, the approach passed near
    end = flight.path.positions[-1]
    assert np.hypot(*(end - home)) < 2 * p.vehicle.guidance.wp_radius
    near = np.min(np.hypot(*(flight.path.positions - p.waypoints[-2]).T))
    assert near < p.vehicle.guidance.wp_radius
    assert flight.clearance_m >= clearance_floor(cmac)
    # the final leg is flown and counted
    chords = float(np.hypot(*np.diff(p.waypoints, axis=0).T).sum())
    assert p.waypoint_length == pytest.approx(chords)
    assert flight.length_m > 0.95 * p.waypoint_length


def test_the_range_counts_the_final_leg(cmac: Scenario):
    p = plan_scenario(cmac).vehicles[0]
    final = approach_length(cmac.mission.altitude)
    assert p.predicted_length == pytest.approx(
        float(np.hypot(*np.diff(p.route_points, axis=0).T).sum())
    )
    assert np.hypot(*(p.route_points[-1] - p.route_points[-2])) == pytest.approx(final, abs=0.5)
    # a range that would do without the final leg does not do: a task is dropped, or refused
    short = replace(cmac, vehicles=(replace(cmac.vehicles[0], range=p.waypoint_length - 100),))
    try:
        fewer = plan_scenario(short).vehicles[0]
    except PlanningError as exc:
        assert "range" in str(exc)
    else:
        assert len(fewer.task_ids) < len(p.task_ids)


# -- the simulator ----------------------------------------------------------------------


def test_the_simulator_lands_at_nav_land_and_flies_nothing_after():
    targets = [
        Target(1, Command.NAV_WAYPOINT, 0.0, 3000.0, 50.0),
        # DO_LAND_START with the approach's position: passed at once, never a leg start
        Target(2, Command.DO_LAND_START, 1400.0, 1400.0, 0.0),
        Target(3, Command.NAV_WAYPOINT, 1400.0, 1400.0, 50.0),
        Target(4, Command.NAV_LAND, 0.0, 0.0, 0.0),
        Target(5, Command.NAV_WAYPOINT, 5000.0, 5000.0, 50.0),
    ]
    flight = Flight(targets, start=(0, 0), heading=0, speed=20.0, max_turn_rate=12.0)
    while not flight.finished and flight.t < 2000:
        flight.step(0.1)
    assert flight.finished and flight.landed
    assert [r.seq for r in flight.reached] == [1, 3, 4]
    assert math.hypot(flight.x, flight.y) < 100.0
    x, y = flight.x, flight.y
    for _ in range(100):
        flight.step(0.1)
    assert (flight.x, flight.y) == (x, y)  # down: it stays there


def test_a_simulated_vehicle_disarms_once_landed(cmac: Scenario):
    plan = plan_scenario(cmac)
    p = plan.vehicles[0]
    items = build_mission(cmac, p.vehicle, p.waypoints, p.task_waypoint_indices)
    home = (cmac.origin.lat, cmac.origin.lon, cmac.origin.alt)
    for autopilot in ("ardupilot-plane", "px4"):
        config = VehicleConfig(
            autopilot=autopilot,
            speed=p.vehicle.speed,
            max_turn_rate=p.vehicle.max_turn_rate,
            home=home,
            heading=0.0,
            speedup=1000.0,
        )
        v = SimVehicle(1, config, now=0.0)
        v.store(items if v.is_ardupilot else items[1:])
        assert v.start_mission(0.0)
        now = 0.0
        while not v.finished and now < 30.0:
            now += 0.05
            v.poll(now)
        assert v.finished and v.flight.landed, autopilot
        assert not v.armed and v.mode == "auto"
        land_seq = items[-1].seq - (0 if v.is_ardupilot else 1)
        assert v.reached[-1].seq == land_seq
        assert math.hypot(v.flight.x, v.flight.y) < 2 * p.vehicle.guidance.wp_radius


def test_land_start_without_a_landing_is_warned_about(cmac: Scenario):
    from planner.load import scenario_warnings

    assert scenario_warnings(replace(cmac, mission=replace(cmac.mission, land_start=True))) == []
    rtl = replace(cmac, mission=replace(cmac.mission, end="rtl", land_start=True))
    assert [w for w in scenario_warnings(rtl) if w.startswith("mission.land_start")] != []


def test_a_vehicle_without_tasks_gets_no_landing(cmac: Scenario):
    start = np.array([cmac.vehicles[0].position])
    items = build_mission(cmac, cmac.vehicles[0], start, [])
    assert [i.command for i in items] == [Command.NAV_WAYPOINT, Command.NAV_TAKEOFF]
