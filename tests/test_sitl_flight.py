"""Flying missions: the kinematic model, guidance, items reached, fences, end actions."""

from __future__ import annotations

import math
import time

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mavproto.items import Command, MissionItem, MissionType
from planner.frame import LocalFrame
from sitl_mock.flight import Flight, Target, Zone
from sitl_mock.vehicle import SimVehicle, VehicleConfig
from tests._sitl_client import Gcs

SPEED, RATE = 200.0, 6.0
R_MIN = SPEED / math.radians(RATE)  # 1910 m


def fly(flight: Flight, limit_s: float = 3000.0, dt: float = 0.1) -> Flight:
    while not flight.finished and flight.t < limit_s:
        flight.step(dt)
    return flight


def arc_targets(radius: float = 4000.0, step_deg: float = 10.0, accept: float = 100.0):
    """Points on a circle (flyable: radius > r_min) starting due east of the centre."""
    angles = np.radians(np.arange(step_deg, 271.0, step_deg))
    # Centre (0, radius): start at (0, 0) heading east, circle counter-clockwise (left).
    xs, ys = radius * np.sin(angles), radius - radius * np.cos(angles)
    return [
        Target(i + 1, Command.NAV_WAYPOINT, x, y, accept)
        for i, (x, y) in enumerate(zip(xs, ys, strict=True))
    ]


def test_flyable_arc_reaches_every_item_in_order_within_radius():
    targets = arc_targets()
    flight = fly(Flight(targets, start=(0, 0), heading=90, speed=SPEED, max_turn_rate=RATE))
    assert flight.finished
    assert [r.seq for r in flight.reached] == [t.seq for t in targets]
    assert all(r.within_radius for r in flight.reached), flight.reached
    assert np.abs(flight.track.turn_rate).max() <= RATE + 1e-9
    steps = np.hypot(np.diff(flight.track.x), np.diff(flight.track.y))
    assert np.allclose(steps, SPEED * 0.1, rtol=1e-3)  # constant speed
    arc_length = 4000.0 * math.radians(270.0)
    assert abs(flight.track.length() - arc_length) < 0.03 * arc_length


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-20000, 20000), st.floats(-20000, 20000)), min_size=1, max_size=5),
    st.floats(0, 359),
)
def test_any_mission_is_flown_in_order_within_the_turn_rate(points, heading):
    targets = [Target(i + 1, 16, x, y, 100.0) for i, (x, y) in enumerate(points)]
    flight = fly(
        Flight(targets, start=(0, 0), heading=heading, speed=SPEED, max_turn_rate=RATE), 5000
    )
    assert flight.finished
    assert [r.seq for r in flight.reached] == [t.seq for t in targets]
    assert np.abs(flight.track.turn_rate).max() <= RATE + 1e-9
    # Heading changes by exactly rate * dt: the model never turns faster than it says.
    dh = (np.diff(flight.track.heading) + 180.0) % 360.0 - 180.0
    assert np.all(np.abs(dh) <= RATE * 0.1 + 1e-6)


def test_sharp_corner_is_passed_by_the_finish_line_and_closest_approach_recorded():
    targets = [Target(1, 16, 3000, 0, 50.0), Target(2, 16, 3000, 3000, 50.0)]
    flight = fly(Flight(targets, start=(0, 0), heading=0, speed=SPEED, max_turn_rate=RATE))
    first = flight.reached[0]
    assert first.seq == 1 and first.distance > first.radius  # could not turn tightly enough
    assert [r.seq for r in flight.reached] == [1, 2]


def test_exclusion_zone_entry_is_a_breach_once():
    zone = Zone.from_vertices(0, [(2000, -500), (3000, -500), (3000, 500), (2000, 500)])
    targets = [Target(1, 16, 6000, 0, 100.0)]
    flight = fly(
        Flight(targets, start=(0, 0), heading=90, speed=SPEED, max_turn_rate=RATE, zones=[zone])
    )
    assert [z for _, z in flight.breaches] == [0]
    t_breach = flight.breaches[0][0]
    assert abs(t_breach - 2000 / SPEED) < 0.2


def test_loiter_unlim_circles_at_no_less_than_r_min():
    targets = [Target(1, Command.NAV_LOITER_UNLIM, 5000, 0, 100.0, loiter_radius=500.0)]
    flight = fly(Flight(targets, start=(0, 0), heading=90, speed=SPEED, max_turn_rate=RATE))
    assert flight.finished and flight.loitering
    for _ in range(3000):
        flight.step(0.1)
    d = math.hypot(flight.x - 5000, flight.y)
    assert abs(d - 1.05 * R_MIN) < 0.05 * R_MIN


def test_rtl_returns_home_then_circles():
    targets = [
        Target(1, 16, 8000, 0, 100.0),
        Target(2, Command.NAV_RETURN_TO_LAUNCH, 0, 0, 0, has_position=False),
    ]
    flight = fly(Flight(targets, start=(0, 0), heading=90, speed=SPEED, max_turn_rate=RATE))
    assert [r.seq for r in flight.reached] == [1, 2]
    # Plane::verify_RTL: reached once update_loiter circles home (or within WP_RADIUS).
    assert flight.loitering
    for _ in range(2000):
        flight.step(0.2)
    d = math.hypot(flight.x, flight.y)
    assert abs(d - 1.05 * R_MIN) < 0.05 * R_MIN


HOME = (47.397742, 8.545594, 488.0)


def geodetic_items(points_xy, first_seq: int = 0, accept: float = 30.0):
    frame = LocalFrame(HOME[0], HOME[1])
    items = []
    for i, (x, y) in enumerate(points_xy):
        lat, lon = frame.to_geodetic(x, y)
        items.append(MissionItem(seq=first_seq + i, command=16, param2=accept, x=lat, y=lon, z=120))
    return items


def run_vehicle(vehicle: SimVehicle, seconds: float, step: float = 0.05) -> None:
    now = 0.0
    while now < seconds and not vehicle.finished:
        now += step
        vehicle.poll(now)


def test_ardupilot_seq0_is_home_and_px4_seq0_is_flown():
    points = [(0, 0), (0, 1500), (1500, 1500)]
    home_item = MissionItem(seq=0, command=16, frame=0, x=HOME[0], y=HOME[1], z=HOME[2])
    slow = dict(speed=25.0, max_turn_rate=15.0, home=HOME, speedup=100.0)
    ardu = SimVehicle(1, VehicleConfig(**slow), now=0.0)
    ardu.store([home_item, *geodetic_items(points[1:])])
    px4 = SimVehicle(2, VehicleConfig(autopilot="px4", **slow), now=0.0)
    px4.params["MIS_TKO_LAND_REQ"].value = 0  # the plane's 2 asks for a landing
    px4.store(geodetic_items(points[1:]))
    for v in (ardu, px4):
        assert v.start_mission(0.0)
        run_vehicle(v, 60.0)
        assert v.finished
    assert [r.seq for r in ardu.reached] == [1, 2]
    assert [r.seq for r in px4.reached] == [0, 1]
    assert all(r.within_radius for r in ardu.reached + px4.reached)


def test_fly_over_udp_reports_items_reached_current_position_and_breach():
    from sitl_mock.fleet import Fleet

    frame = LocalFrame(HOME[0], HOME[1])
    points = [(0, 0)] + [(0, 1000.0 * k) for k in range(1, 5)]
    items = [MissionItem(seq=0, command=16, frame=0, x=HOME[0], y=HOME[1], z=HOME[2])]
    items += geodetic_items(points[1:], first_seq=1)
    zone = [(-100, 1800), (100, 1800), (100, 2200), (-100, 2200)]
    fence = []
    for i, (x, y) in enumerate(zone):
        lat, lon = frame.to_geodetic(x, y)
        fence.append(
            MissionItem(
                seq=i,
                command=Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                param1=4,
                x=lat,
                y=lon,
                mission_type=MissionType.FENCE,
            )
        )
    config = VehicleConfig(speed=25.0, max_turn_rate=15.0, home=HOME, speedup=100.0)
    with Fleet(1, base_port=None, config=config) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        assert gcs.upload(items).type == 0
        assert gcs.upload(fence, mission_type=1).type == 0
        assert gcs.command(400, 1).result == 0  # ArduPlane flies AUTO only when armed
        assert gcs.command(300).result == 0
        kinds = ["MISSION_ITEM_REACHED", "MISSION_CURRENT", "GLOBAL_POSITION_INT", "STATUSTEXT"]
        messages, vehicle = [], fleet.vehicle(1)
        deadline = time.monotonic() + 20
        while not vehicle.finished and time.monotonic() < deadline:
            messages += gcs.collect(kinds, 0.2)
        messages += gcs.collect(kinds, 0.3)
        assert vehicle.finished
    reached = [m.seq for m in messages if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2, 3, 4]
    assert {m.seq for m in messages if m.get_type() == "MISSION_CURRENT"} >= {2, 3, 4}
    lats = [m.lat / 1e7 for m in messages if m.get_type() == "GLOBAL_POSITION_INT"]
    assert max(lats) > HOME[0] + 0.02  # flew about 4 km north
    breach = [m for m in messages if m.get_type() == "STATUSTEXT" and m.severity == 2]
    assert len(breach) == 1 and "zone 0" in breach[0].text
    assert [z for _, z in vehicle.flight.breaches] == [0]
    lat, lon = vehicle.track_geodetic()
    assert len(lat) == len(vehicle.track) > 100


def test_simulator_flies_the_planners_flight_model():
    # One law: the simulator's flight and planner.tracks.flight.fly give the same misses.
    from planner.tracks.flight import NAV_DT
    from planner.tracks.flight import fly as model_fly

    rng = np.random.default_rng(3)
    points = np.cumsum(rng.normal(0.0, 6000.0, (8, 2)), axis=0)
    accept = np.where(np.arange(8) % 2 == 0, 100.0, 0.0)
    targets = [
        Target(i + 1, 16, x, y, a) for i, ((x, y), a) in enumerate(zip(points, accept, strict=True))
    ]
    flight = Flight(targets, start=(0, 0), heading=30, speed=SPEED, max_turn_rate=RATE)
    while len(flight.reached) < len(targets) and flight.t < 5000:
        flight.step(NAV_DT)
    for _ in range(100):  # let the last closest approach be measured
        flight.step(NAV_DT)
    model = model_fly(points, (0, 0), 30, SPEED, RATE, acceptance=accept)
    sim_miss = np.array([r.distance for r in flight.reached])
    assert [r.seq for r in flight.reached] == list(range(1, 9))
    assert np.allclose(sim_miss[:-1], model.miss_m[:-1], atol=1e-6)
    assert np.allclose([r.radius for r in flight.reached], model.acceptance_m)
    assert np.allclose([r.closest_t for r in flight.reached][:-1], model.closest_time_s[:-1])
