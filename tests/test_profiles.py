"""Autopilot profiles: each command round-trips through stored() as the sources say.

The expected values are read off the autopilots' code (named per row), not
computed with the module under test.
"""

from __future__ import annotations

import math

import pytest

from mavproto.items import Command, Frame, MissionItem, MissionType
from mavproto.profiles import (
    ARDUPILOT_COPTER,
    ARDUPILOT_PLANE,
    GENERIC,
    PROFILES,
    PX4,
    encoding_refusal,
    f32,
    get_profile,
    profile_for_heartbeat,
)
from mavproto.results import MissionResult

M, F, R = MissionType.MISSION, MissionType.FENCE, MissionType.RALLY
LAT, LON = -35.3632621, 149.1652374


def wp(command=Command.NAV_WAYPOINT, seq=3, frame=Frame.GLOBAL_RELATIVE_ALT, **kw):
    base = dict(seq=seq, command=command, frame=frame, x=LAT, y=LON, z=120.0)
    base.update(kw)
    return MissionItem(**base)


def params(item):
    return (item.param1, item.param2, item.param3, item.param4)


# (profile, item sent, mission type, expected (frame, params, z, autocontinue), source)
ROUND_TRIPS = [
    # AP_Mission::mavlink_int_to_mission_cmd / mission_cmd_to_mavlink_int, ArduPlane build
    (
        ARDUPILOT_PLANE,
        wp(param1=5, param2=30.7, param3=12, param4=90),
        M,
        (3, (0, 30, 12, 0), 120.0, 1),
    ),
    (
        ARDUPILOT_PLANE,
        wp(frame=Frame.GLOBAL_RELATIVE_ALT_INT, param2=255),
        M,
        (3, (0, 255, 0, 0), 120.0, 1),
    ),
    (ARDUPILOT_PLANE, wp(frame=Frame.GLOBAL_INT, autocontinue=0), M, (0, (0, 0, 0, 0), 120.0, 1)),
    # non-Plane build: delay (param1) only
    (
        ARDUPILOT_COPTER,
        wp(param1=5.9, param2=30, param3=12, param4=90),
        M,
        (3, (5, 0, 0, 0), 120.0, 1),
    ),
    # LOITER_UNLIM: |param3| as uint16, sign kept
    (
        ARDUPILOT_PLANE,
        wp(Command.NAV_LOITER_UNLIM, param1=1, param3=-80.6),
        M,
        (3, (0, 0, -80, 0), 120.0, 1),
    ),
    # LOITER_TURNS: turns low byte, radius high byte, xtrack bool
    (ARDUPILOT_PLANE, wp(18, param1=3, param3=60, param4=0.5), M, (3, (3, 0, 60, 1), 120.0, 1)),
    # LOITER_TIME: time s, param3 back as +-1, xtrack
    (ARDUPILOT_PLANE, wp(19, param1=30, param2=7, param3=0), M, (3, (30, 0, 1, 0), 120.0, 1)),
    (ARDUPILOT_PLANE, wp(19, param1=30, param3=-50), M, (3, (30, 0, -1, 0), 120.0, 1)),
    # LOITER_TO_ALT: radius in param2 with sign, xtrack
    (ARDUPILOT_PLANE, wp(31, param2=-70, param4=1), M, (3, (0, -70, 0, 1), 120.0, 1)),
    # RTL: no location -> frame 0, x y z 0
    (ARDUPILOT_PLANE, wp(Command.NAV_RETURN_TO_LAUNCH), M, (0, (0, 0, 0, 0), 0.0, 1)),
    # LAND: abort alt param1, param4 -> +-1
    (
        ARDUPILOT_PLANE,
        wp(Command.NAV_LAND, param1=20, param2=3, param4=0),
        M,
        (3, (20, 0, 0, 1), 120.0, 1),
    ),
    # TAKEOFF: min pitch param1
    (
        ARDUPILOT_PLANE,
        wp(Command.NAV_TAKEOFF, param1=15, param4=3),
        M,
        (3, (15, 0, 0, 0), 120.0, 1),
    ),
    # DO_CHANGE_SPEED: frame 0, no position
    (
        ARDUPILOT_PLANE,
        wp(178, frame=Frame.MISSION, param1=0, param2=22.5, param3=50),
        M,
        (0, (0, 22.5, 50, 0), 0.0, 1),
    ),
    # altitude in whole centimetres, truncated (packet.z * 100.0f into int32)
    (ARDUPILOT_PLANE, wp(z=100.129), M, (3, (0, 0, 0, 0), f32(10012 / 100), 1)),
    # MissionItemProtocol_Fence::get_item_as_mission_item: frame 0, z 0, autocontinue 0
    (
        ARDUPILOT_PLANE,
        wp(5002, frame=Frame.GLOBAL_RELATIVE_ALT, param1=4, param2=9, z=50, mission_type=F),
        F,
        (0, (4, 0, 0, 0), 0.0, 0),
    ),
    (
        ARDUPILOT_PLANE,
        wp(5004, param1=150.5, z=50, mission_type=F),
        F,
        (0, (150.5, 0, 0, 0), 0.0, 0),
    ),
    (ARDUPILOT_PLANE, wp(5000, param1=3, z=50, mission_type=F), F, (0, (0, 0, 0, 0), 0.0, 0)),
    # MissionItemProtocol_Rally: frame 3, alt int16 metres, params 0
    (
        ARDUPILOT_PLANE,
        wp(5100, frame=Frame.GLOBAL_RELATIVE_ALT_INT, param1=2, z=80.9, mission_type=R),
        R,
        (3, (0, 0, 0, 0), 80.0, 0),
    ),
    # PX4 parse/format_mavlink_mission_item: relative -> frame 6, pass-by dropped
    (PX4, wp(param1=5, param2=30.7, param3=12, param4=90), M, (6, (5, f32(30.7), 0, 90), 120.0, 1)),
    (PX4, wp(frame=Frame.GLOBAL, z=100.129), M, (5, (0, 0, 0, 0), f32(100.129), 1)),
    (PX4, wp(Command.NAV_TAKEOFF, param1=15), M, (6, (0, 0, 0, 0), 120.0, 1)),
    (PX4, wp(Command.NAV_LOITER_UNLIM, param1=2, param3=-80.5), M, (6, (0, 0, -80.5, 0), 120.0, 1)),
    (PX4, wp(Command.NAV_LAND, param1=20, param2=1), M, (6, (0, 1, 0, 0), 120.0, 1)),
    (PX4, wp(19, param1=30, param2=3, param3=50, param4=0.2), M, (6, (30, 1, 50, 1), 120.0, 1)),
    (
        PX4,
        wp(Command.NAV_RETURN_TO_LAUNCH, frame=Frame.MISSION, x=0, y=0, z=0),
        M,
        (2, (0, 0, 0, 0), 0.0, 1),
    ),
    # PX4 fence (MavlinkMissionManager::send_mission_item: a zeroed mission_item_s with the
    # fence point's fields, then format_mavlink_mission_item): frame 5 whatever was sent,
    # autocontinue 0, param1 the vertex count or radius. PX4 SITL v1.17 hands back the same.
    (PX4, wp(5002, frame=Frame.GLOBAL, param1=3.6, mission_type=F), F, (5, (4, 0, 0, 0), 120.0, 0)),
    (PX4, wp(5002, param1=4, param2=9, mission_type=F, z=0.0), F, (5, (4, 0, 0, 0), 0.0, 0)),
    (
        PX4,
        wp(5003, frame=Frame.GLOBAL_INT, param1=5000, param2=7, mission_type=F, z=12.5),
        F,
        (5, (5000, 0, 0, 0), 12.5, 0),
    ),
    (PX4, wp(5000, param1=3, mission_type=F, z=50.0), F, (5, (0, 0, 0, 0), 50.0, 0)),
    # PX4 rally: the whole mission_item_s is kept, autocontinue and frame as sent (SITL too)
    (PX4, wp(5100, mission_type=R, autocontinue=0), R, (6, (0, 0, 0, 0), 120.0, 0)),
    (PX4, wp(5100, param1=1, param2=2, mission_type=R, z=80.0), R, (6, (0, 0, 0, 0), 80.0, 1)),
    (
        PX4,
        wp(5100, frame=Frame.GLOBAL_INT, mission_type=R, autocontinue=0, z=680.0),
        R,
        (5, (0, 0, 0, 0), 680.0, 0),
    ),
    # generic (MAVSDK MissionRawServer): as the wire carried it
    (
        GENERIC,
        wp(param1=5, param2=30.7, param3=12, param4=90),
        M,
        (3, (5, f32(30.7), 12, 90), 120.0, 1),
    ),
]


@pytest.mark.parametrize(("profile", "item", "mtype", "expected"), ROUND_TRIPS)
def test_each_command_comes_back_as_the_autopilot_stores_it(profile, item, mtype, expected):
    assert profile.refusal(item, mtype) is None
    got = profile.stored(item, mtype)
    frame, want_params, z, autocontinue = expected
    assert got.frame == frame
    assert params(got) == tuple(float(p) for p in want_params)
    assert got.z == z and got.autocontinue == autocontinue
    assert got.command == item.command and got.seq == item.seq and got.mission_type == mtype
    # ArduPilot drops the position of commands with no location (RTL, DO_*)
    if not (profile.home_at_seq0 and item.command in (20, 178)):
        assert (got.wire_x, got.wire_y) == (item.wire_x, item.wire_y)


def test_no_location_commands_lose_their_position_on_ardupilot():
    got = ARDUPILOT_PLANE.stored(wp(Command.NAV_RETURN_TO_LAUNCH), M)
    assert (got.x, got.y, got.z, got.frame) == (0.0, 0.0, 0.0, Frame.GLOBAL)
    fence = ARDUPILOT_PLANE.stored(wp(5001, param1=3, mission_type=F), F)
    assert (fence.wire_x, fence.wire_y) == (wp().wire_x, wp().wire_y)


def test_ardupilot_seq0_is_home_px4_seq0_is_an_item():
    home = wp(seq=0, frame=Frame.GLOBAL, current=1, z=584.07, param1=3)
    got = ARDUPILOT_PLANE.stored(home, M)
    assert (got.command, got.frame, params(got), got.z) == (16, 0, (0, 0, 0, 0), f32(584.07))
    assert ARDUPILOT_PLANE.home_at_seq0 and ARDUPILOT_COPTER.home_at_seq0
    assert not PX4.home_at_seq0
    assert PX4.stored(home, M).param1 == 3.0  # PX4: a waypoint like any other


@pytest.mark.parametrize(
    ("profile", "item", "mtype", "words"),
    [
        (ARDUPILOT_PLANE, wp(param2=300), M, ["param2", "acceptance radius", "300", "0..255"]),
        (ARDUPILOT_PLANE, wp(param3=-1), M, ["param3", "pass-by", "0..255"]),
        (ARDUPILOT_COPTER, wp(param1=70000), M, ["param1", "delay", "0..65535"]),
        (ARDUPILOT_PLANE, wp(18, param1=300, param3=50), M, ["param1", "turns", "0..255"]),
        (ARDUPILOT_PLANE, wp(18, param1=2, param3=300), M, ["param3", "radius", "0..255"]),
        (ARDUPILOT_PLANE, wp(frame=Frame.LOCAL_NED), M, ["frame 1", "UNSUPPORTED_FRAME"]),
        (ARDUPILOT_PLANE, wp(z=90000), M, ["z", "83000", "INVALID_PARAM7"]),
        (ARDUPILOT_PLANE, wp(param1=math.nan), M, ["param1", "nan"]),
        (ARDUPILOT_PLANE, wp(param2=math.nan), M, ["param2"]),
        (ARDUPILOT_PLANE, wp(5001, param1=3), M, ["5001", "UNSUPPORTED"]),
        (ARDUPILOT_PLANE, wp(Command.NAV_WAYPOINT, mission_type=F), F, ["16", "FENCE"]),
        (ARDUPILOT_PLANE, wp(5002, frame=Frame.LOCAL_NED, param1=3), F, ["frame 1"]),
        (ARDUPILOT_PLANE, wp(5002, param1=300), F, ["vertex count", "0..255"]),
        (ARDUPILOT_PLANE, wp(5100, frame=Frame.GLOBAL), R, ["frame 0", "rally"]),
        (ARDUPILOT_PLANE, wp(5100, z=40000), R, ["z", "32767"]),
        (ARDUPILOT_PLANE, wp(177, frame=Frame.MISSION, param1=0), M, ["target", "0"]),
        (PX4, wp(18, param1=2), M, ["18", "PX4", "UNSUPPORTED"]),
        (PX4, wp(Command.NAV_RETURN_TO_LAUNCH), M, ["frame 3", "frame 2"]),
        (PX4, wp(frame=Frame.GLOBAL_TERRAIN_ALT), M, ["frame 10", "UNSUPPORTED_FRAME"]),
        (GENERIC, wp(x=91.0), M, ["latitude", "-90..90"]),
        (GENERIC, wp(command=70000), M, ["command 70000", "0..65535"]),
        (GENERIC, wp(param2=math.inf), M, ["param2", "finite"]),
        (GENERIC, wp(frame=300), M, ["frame 300", "0..255"]),
    ],
)
def test_what_an_autopilot_cannot_store_is_refused_naming_field_and_limit(
    profile, item, mtype, words
):
    reason = profile.refusal(item, mtype)
    assert reason is not None and "\n" not in reason
    for word in words:
        assert word in reason, (word, reason)


def test_plane_would_clamp_what_it_is_refused_for():
    # mavlink_int_to_mission_cmd: acp = MIN(0xFF, acp) - what the simulator stores.
    assert ARDUPILOT_PLANE.stored(wp(param2=300), M).param2 == 255.0


def test_fence_lists_need_whole_polygons():
    poly = [wp(5002, seq=i, param1=3, mission_type=F) for i in range(3)]
    assert ARDUPILOT_PLANE.sequence_refusal(poly, F) is None
    assert "3 items in a row" in ARDUPILOT_PLANE.sequence_refusal(poly[:2], F)
    two = [wp(5002, seq=i, param1=2, mission_type=F) for i in range(2)]
    assert "3 or more" in ARDUPILOT_PLANE.sequence_refusal(two, F)
    assert GENERIC.sequence_refusal(two, F) is None


def test_px4_answers_a_polygon_of_fewer_than_3_vertices_with_an_error():
    # MavlinkMissionManager::handle_mission_item_both: "Fence: too few vertices"
    two = wp(5002, param1=2, mission_type=F)
    assert PX4.vehicle_result(two, F) == MissionResult.ERROR
    assert "below 3" in PX4.refusal(two, F)
    assert PX4.vehicle_result(wp(5002, param1=2.6, mission_type=F), F) == MissionResult.ACCEPTED
    assert PX4.vehicle_result(
        wp(5002, frame=Frame.GLOBAL_TERRAIN_ALT, param1=3, mission_type=F), F
    ) == (MissionResult.UNSUPPORTED_FRAME)


def test_px4_sends_frameless_commands_in_frame_mission():
    rtl = wp(Command.NAV_RETURN_TO_LAUNCH, x=0, y=0, z=0)
    assert PX4.to_send(rtl).frame == Frame.MISSION and PX4.refusal(PX4.to_send(rtl), M) is None
    assert ARDUPILOT_PLANE.to_send(rtl) == rtl
    assert PX4.to_send(wp()) == wp()


def test_protocol_facts():
    assert ARDUPILOT_PLANE.request_message == "MISSION_REQUEST"
    assert (ARDUPILOT_PLANE.resend_interval_s, ARDUPILOT_PLANE.upload_timeout_s) == (1.0, 8.0)
    assert PX4.request_message == "MISSION_REQUEST_INT"
    assert all(p.capacity[t] > 0 for p in PROFILES.values() for t in (M, F, R))


def test_profiles_by_name_and_heartbeat():
    assert get_profile("px4") is PX4
    with pytest.raises(ValueError, match="ardupilot-plane, ardupilot-copter, px4"):
        get_profile("inav")
    assert profile_for_heartbeat(3, 1) is ARDUPILOT_PLANE
    assert profile_for_heartbeat(3, 20) is ARDUPILOT_PLANE  # VTOL: QuadPlane
    assert profile_for_heartbeat(3, 2) is ARDUPILOT_COPTER
    assert profile_for_heartbeat(12, 2) is PX4
    assert profile_for_heartbeat(0, 0) is GENERIC


def test_encoding_refusal_accepts_ordinary_items():
    assert encoding_refusal(wp()) is None
    assert encoding_refusal(wp(param4=math.nan)) is None


def test_vehicle_answers_errors_but_accepts_what_it_clamps():
    from mavproto.results import MissionResult

    assert ARDUPILOT_PLANE.vehicle_result(wp(param2=300), M) == MissionResult.ACCEPTED
    assert ARDUPILOT_PLANE.vehicle_result(wp(frame=Frame.LOCAL_NED), M) == (
        MissionResult.UNSUPPORTED_FRAME
    )
    assert ARDUPILOT_PLANE.vehicle_result(wp(5001), M) == MissionResult.UNSUPPORTED
    assert ARDUPILOT_PLANE.vehicle_result(wp(z=90000), M) == MissionResult.INVALID_PARAM7
    assert ARDUPILOT_PLANE.vehicle_result(wp(5002, param1=300), F) == MissionResult.INVALID_PARAM1
    assert PX4.vehicle_result(wp(Command.NAV_RETURN_TO_LAUNCH), M) == MissionResult.UNSUPPORTED
