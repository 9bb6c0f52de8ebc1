"""The vehicle-side mission protocol state machines, driven with a fake clock.

One test per behaviour of ArduPilot's MissionItemProtocol (and the
GCS_MAVLINK::handle_mission_* dispatchers) and of PX4's MavlinkMissionManager.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.protocol.engine import item_to_message
from mavproto.items import Command, MissionItem, MissionType
from mavproto.profiles import ARDUPILOT_COPTER, ARDUPILOT_PLANE, PX4
from mavproto.results import MissionResult
from sitl_mock.mission_server import MissionServer, ServerConfig

GCS = (255, 190)
OTHER = (254, 190)
MISSION, FENCE, RALLY = MissionType.MISSION, MissionType.FENCE, MissionType.RALLY
HOME = (-35.363261, 149.165230, 584.0)


def item(seq: int, mission_type: int = MISSION, command: int = Command.NAV_WAYPOINT, **kw):
    fence_vertex = command == Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    fields = {
        "seq": seq,
        "command": command,
        "frame": 3,
        "param1": 3.0 if fence_vertex else 0.0,
        "param2": 0.0 if fence_vertex else 10.0,
        "x": 47.0 + seq * 1e-4,
        "y": 8.5 + seq * 1e-4,
        "z": 0.0 if fence_vertex else 100.0,
        "mission_type": mission_type,
    } | kw
    return MissionItem(**fields)


def fence_items(n: int = 3) -> list[MissionItem]:
    return [item(i, FENCE, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION, param1=n) for i in range(n)]


def item_msg(it: MissionItem):
    return item_to_message(it, 1, 1)


def count_msg(n: int, mission_type: int = MISSION):
    return mavlink.MAVLink_mission_count_message(1, 1, n, mission_type)


def ack_msg(result: int, mission_type: int = MISSION):
    return mavlink.MAVLink_mission_ack_message(1, 1, result, mission_type)


def only(out, kind: str):
    assert [m.get_type() for m in out] == [kind], out
    return out[0]


def ardupilot(**config) -> MissionServer:
    return MissionServer(ARDUPILOT_PLANE, ServerConfig(**config), home=lambda: HOME)


def upload(server: MissionServer, items: list[MissionItem], sender=GCS, t: float = 0.0):
    """A perfect ground station: answer every request; return the final ACK."""
    mission_type = items[0].mission_type if items else MISSION
    out = server.handle(count_msg(len(items), mission_type), sender, t)
    while out and out[-1].get_type().startswith("MISSION_REQUEST"):
        out = server.handle(item_msg(items[out[-1].seq]), sender, t)
    return only(out, "MISSION_ACK")


def download(server: MissionServer, mission_type: int = MISSION, sender=GCS):
    out = server.handle(
        mavlink.MAVLink_mission_request_list_message(1, 1, mission_type), sender, 0.0
    )
    n = only(out, "MISSION_COUNT").count
    got = []
    for seq in range(n):
        req = mavlink.MAVLink_mission_request_int_message(1, 1, seq, mission_type)
        got.append(
            MissionItem.from_message(only(server.handle(req, sender, 0.0), "MISSION_ITEM_INT"))
        )
    return got


# -- ArduPilot ----------------------------------------------------------------------------


def test_upload_then_download_gives_what_the_profile_keeps():
    server = ardupilot()
    items = [item(0)] + [item(i, param1=5.0, param2=300.0) for i in range(1, 4)]
    items.append(item(4, command=Command.NAV_RETURN_TO_LAUNCH))
    ack = upload(server, items)
    assert (ack.type, ack.mission_type, ack.target_system) == (
        MissionResult.ACCEPTED,
        MISSION,
        GCS[0],
    )
    got = download(server)
    expected = [ARDUPILOT_PLANE.stored(it, MISSION) for it in items]
    assert all(a.same_on_wire(b) for a, b in zip(got[1:], expected[1:], strict=True))
    # AP_Mission::read_cmd_from_storage(0): seq 0 reads back as the AHRS home, not what was sent
    assert (got[0].x, got[0].y, got[0].frame) == (HOME[0], HOME[1], 0)
    assert got[1].param2 == 255.0 and got[1].param1 == 0.0  # clamped, dropped (ArduPlane)
    assert (got[4].frame, got[4].x, got[4].z) == (0, 0.0, 0.0)  # RTL: no location
    assert [e.kind for e in server.drain_events()] == ["received"]


def test_items_are_requested_with_mission_request():
    out = ardupilot().handle(count_msg(3), GCS, 0.0)
    assert only(out, "MISSION_REQUEST").seq == 0  # queued_request_send, not _INT


def test_re_request_after_a_second_then_cancel_after_eight():
    server = ardupilot()
    server.handle(count_msg(3), GCS, 0.0)
    server.handle(item_msg(item(0)), GCS, 0.1)
    assert server.tick(1.1) == []  # exactly 1 s: update() wants more than 1000 ms
    assert only(server.tick(1.15), "MISSION_REQUEST").seq == 1
    assert server.tick(2.0) == []
    assert only(server.tick(2.2), "MISSION_REQUEST").seq == 1
    seen = [m for t in range(3, 9) for m in server.tick(t + 0.05)]
    assert {m.get_type() for m in seen} == {"MISSION_REQUEST"}
    ack = only(server.tick(8.15), "MISSION_ACK")
    assert (ack.type, ack.target_system) == (MissionResult.OPERATION_CANCELLED, GCS[0])
    assert not server.uploading() and server.tick(20.0) == []
    assert server.drain_events()[-1].kind == "timeout"


def test_item_out_of_sequence_gets_invalid_sequence_and_the_upload_goes_on():
    server = ardupilot()
    items = [item(i) for i in range(4)]
    server.handle(count_msg(4), GCS, 0.0)
    server.handle(item_msg(items[0]), GCS, 0.0)
    assert (
        only(server.handle(item_msg(items[0]), GCS, 0.1), "MISSION_ACK").type
        == MissionResult.INVALID_SEQUENCE
    )
    assert (
        only(server.handle(item_msg(items[2]), GCS, 0.1), "MISSION_ACK").type
        == MissionResult.INVALID_SEQUENCE
    )
    assert server.upload_progress() == (1, 4)
    for it in items[1:3]:
        assert only(server.handle(item_msg(it), GCS, 0.2), "MISSION_REQUEST").seq == it.seq + 1
    assert (
        only(server.handle(item_msg(items[3]), GCS, 0.3), "MISSION_ACK").type
        == MissionResult.ACCEPTED
    )
    assert len(server.items()) == 4


def test_item_from_another_sender_is_denied_and_the_upload_goes_on():
    server = ardupilot()
    server.handle(count_msg(2), GCS, 0.0)
    assert (
        only(server.handle(item_msg(item(0)), OTHER, 0.1), "MISSION_ACK").type
        == MissionResult.DENIED
    )
    server.handle(item_msg(item(0)), GCS, 0.2)
    assert (
        only(server.handle(item_msg(item(1)), GCS, 0.3), "MISSION_ACK").type
        == MissionResult.ACCEPTED
    )


def test_item_with_no_upload_is_an_error_even_the_last_one_resent():
    server = ardupilot()
    items = [item(i) for i in range(3)]
    assert (
        only(server.handle(item_msg(items[0]), GCS, 0.0), "MISSION_ACK").type == MissionResult.ERROR
    )
    upload(server, items)
    # the final ACK was lost and the ground station sends the last item again
    ack = only(server.handle(item_msg(items[2]), GCS, 1.0), "MISSION_ACK")
    assert ack.type == MissionResult.ERROR
    assert len(server.items()) == 3  # the mission is stored all the same


def test_count_from_another_sender_denied_same_sender_restarts():
    server = ardupilot()
    server.handle(count_msg(5), GCS, 0.0)
    server.handle(item_msg(item(0)), GCS, 0.0)
    assert only(server.handle(count_msg(5), OTHER, 0.1), "MISSION_ACK").type == MissionResult.DENIED
    assert upload(server, [item(0), item(1)], t=0.5).type == MissionResult.ACCEPTED
    assert len(server.items()) == 2


def test_download_of_the_type_being_uploaded_is_denied_other_types_are_not():
    server = ardupilot()
    server.handle(count_msg(3), GCS, 0.0)
    req = mavlink.MAVLink_mission_request_list_message(1, 1, MISSION)
    assert only(server.handle(req, GCS, 0.1), "MISSION_ACK").type == MissionResult.DENIED
    req_item = mavlink.MAVLink_mission_request_int_message(1, 1, 0, MISSION)
    assert only(server.handle(req_item, OTHER, 0.1), "MISSION_ACK").type == MissionResult.DENIED
    fence_list = mavlink.MAVLink_mission_request_list_message(1, 1, FENCE)
    assert only(server.handle(fence_list, OTHER, 0.1), "MISSION_COUNT").count == 0


def test_clear_all_during_an_upload_is_an_error_and_type_all_unsupported():
    server = ardupilot()
    upload(server, [item(i) for i in range(3)])
    server.handle(count_msg(3, FENCE), GCS, 0.0)
    clear_fence = mavlink.MAVLink_mission_clear_all_message(1, 1, FENCE)
    assert only(server.handle(clear_fence, GCS, 0.1), "MISSION_ACK").type == MissionResult.ERROR
    assert server.uploading(FENCE)
    clear_all = mavlink.MAVLink_mission_clear_all_message(1, 1, MissionType.ALL)
    assert only(server.handle(clear_all, GCS, 0.1), "MISSION_ACK").type == MissionResult.UNSUPPORTED
    clear = mavlink.MAVLink_mission_clear_all_message(1, 1, MISSION)
    assert only(server.handle(clear, GCS, 0.1), "MISSION_ACK").type == MissionResult.ACCEPTED
    assert server.items() == []


def test_clear_refused_while_the_mission_runs():
    running = [True]
    server = MissionServer(ARDUPILOT_PLANE, mission_running=lambda: running[0])
    upload(server, [item(i) for i in range(3)])
    clear = mavlink.MAVLink_mission_clear_all_message(1, 1, MISSION)
    assert only(server.handle(clear, GCS, 0.0), "MISSION_ACK").type == MissionResult.ERROR
    running[0] = False
    assert only(server.handle(clear, GCS, 0.0), "MISSION_ACK").type == MissionResult.ACCEPTED


def test_no_space_over_the_profile_capacity():
    server = ardupilot()
    limit = ARDUPILOT_PLANE.capacity[MISSION]
    assert (
        only(server.handle(count_msg(limit + 1), GCS, 0.0), "MISSION_ACK").type
        == MissionResult.NO_SPACE
    )
    assert not server.uploading()
    assert upload(server, [item(i) for i in range(limit)]).type == MissionResult.ACCEPTED


def test_mission_count_truncates_and_items_replace_in_place():
    server = ardupilot()
    upload(server, [item(i) for i in range(5)])
    server.handle(count_msg(3), GCS, 1.0)
    assert len(server.items()) == 3  # truncate() at MISSION_COUNT, not atomic
    server.handle(item_msg(item(0, z=250.0)), GCS, 1.1)
    assert server.tick(9.2)[0].type == MissionResult.OPERATION_CANCELLED
    # the new item 0 with the old items 1 and 2: what a cancelled ArduPilot upload leaves
    assert [it.z for it in server.items()] == [250.0, 100.0, 100.0]


def test_fence_is_written_only_when_complete():
    server = ardupilot()
    old = fence_items(3)
    upload(server, old)
    new = fence_items(4)
    server.handle(count_msg(4, FENCE), GCS, 1.0)
    server.handle(item_msg(new[0]), GCS, 1.1)
    assert len(server.items(FENCE)) == 3  # still the old fence
    assert only(server.tick(9.2), "MISSION_ACK").type == MissionResult.OPERATION_CANCELLED
    assert len(server.items(FENCE)) == 3
    assert upload(server, new, t=10.0).type == MissionResult.ACCEPTED
    assert len(server.items(FENCE)) == 4


def test_incomplete_fence_polygon_is_an_error_and_the_old_fence_stays():
    server = ardupilot()
    upload(server, fence_items(3))
    broken = fence_items(4)[:3]  # says 4 vertices, has 3
    assert upload(server, broken).type == MissionResult.ERROR
    assert len(server.items(FENCE)) == 3 and all(it.param1 == 3 for it in server.items(FENCE))


def test_ground_station_ack_does_not_end_an_upload():
    server = ardupilot()
    server.handle(count_msg(4), GCS, 0.0)
    # GCS_MAVLINK::handle_common_mission_message: MISSION_ACK "not used"
    assert server.handle(ack_msg(MissionResult.OPERATION_CANCELLED), GCS, 0.5) == []
    assert server.uploading()
    assert only(server.tick(8.1), "MISSION_ACK").type == MissionResult.OPERATION_CANCELLED


def test_download_past_the_end_and_home_of_an_empty_mission():
    server = ardupilot()
    req0 = mavlink.MAVLink_mission_request_int_message(1, 1, 0, MISSION)
    home = MissionItem.from_message(only(server.handle(req0, GCS, 0.0), "MISSION_ITEM_INT"))
    assert (home.frame, home.x, home.y, home.z) == (0, HOME[0], HOME[1], HOME[2])
    upload(server, [item(i) for i in range(2)])
    out = server.handle(mavlink.MAVLink_mission_request_int_message(1, 1, 5, MISSION), GCS, 0.0)
    assert [m.get_type() for m in out] == ["MISSION_COUNT", "MISSION_ACK"]
    assert (out[0].count, out[1].type) == (2, MissionResult.ERROR)
    fence_req = mavlink.MAVLink_mission_request_int_message(1, 1, 0, FENCE)
    assert (
        only(server.handle(fence_req, GCS, 0.0), "MISSION_ACK").type
        == MissionResult.INVALID_SEQUENCE
    )


def test_item_the_autopilot_cannot_store_ends_the_upload_with_its_code():
    server = ardupilot()
    server.handle(count_msg(2), GCS, 0.0)
    server.handle(item_msg(item(0)), GCS, 0.0)
    fence_in_mission = item(1, MISSION, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
    ack = only(server.handle(item_msg(fence_in_mission), GCS, 0.1), "MISSION_ACK")
    assert ack.type == MissionResult.UNSUPPORTED and not server.uploading()


def test_types_upload_independently_and_a_stray_item_type_is_an_error():
    server = ardupilot()
    mission = [item(i) for i in range(2)]
    server.handle(count_msg(2, MISSION), GCS, 0.0)
    assert upload(server, fence_items(3)).mission_type == FENCE  # while the mission is open
    stray = item(0, RALLY, Command.NAV_RALLY_POINT)
    ack = only(server.handle(item_msg(stray), GCS, 0.1), "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (MissionResult.ERROR, RALLY)
    server.handle(item_msg(mission[0]), GCS, 0.1)
    assert (
        only(server.handle(item_msg(mission[1]), GCS, 0.1), "MISSION_ACK").type
        == MissionResult.ACCEPTED
    )
    assert len(server.items(MISSION)) == 2 and len(server.items(FENCE)) == 3


def test_unknown_type_unsupported_and_unrelated_messages_ignored():
    server = ardupilot()
    assert server.handle(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), GCS, 0.0) == []
    assert (
        only(server.handle(count_msg(2, 7), GCS, 0.0), "MISSION_ACK").type
        == MissionResult.UNSUPPORTED
    )
    req = mavlink.MAVLink_mission_request_int_message(1, 1, 0, 7)
    assert server.handle(req, GCS, 0.0) == []  # no protocol for the type: no answer


def test_legacy_request_answered_with_a_float_item():
    server = ardupilot()
    upload(server, [item(0), item(1)])
    got = only(
        server.handle(mavlink.MAVLink_mission_request_message(1, 1, 1, 0), GCS, 0.0), "MISSION_ITEM"
    )
    assert abs(got.x - item(1).x) < 1e-6


def test_injected_nack_at_item_k():
    server = ardupilot(nack=(MissionResult.NO_SPACE, 2))
    ack = upload(server, [item(i) for i in range(5)])
    assert ack.type == MissionResult.NO_SPACE and not server.uploading()
    assert "item 2" in server.drain_events()[-1].text


def test_ten_thousand_items_with_a_larger_capacity():
    server = ardupilot(capacity=10_000)
    items = [item(i) for i in range(10_000)]
    assert upload(server, items).type == MissionResult.ACCEPTED
    assert len(server.items()) == 10_000


def test_reset_forgets_everything():
    server = ardupilot()
    upload(server, [item(i) for i in range(3)])
    server.handle(count_msg(3, FENCE), GCS, 0.0)
    server.reset()
    assert server.items() == [] and not server.uploading(FENCE)
    assert server.tick(100.0) == []


# -- PX4 ---------------------------------------------------------------------------------


def px4() -> MissionServer:
    return MissionServer(PX4)


def px4_item(seq: int, **kw) -> MissionItem:
    return item(seq, param2=0.0, **kw)


def test_px4_requests_int_re_requests_every_quarter_second_and_times_out_silently():
    server = px4()
    assert only(server.handle(count_msg(3), GCS, 0.0), "MISSION_REQUEST_INT").seq == 0
    assert server.tick(0.2) == []
    assert only(server.tick(0.3), "MISSION_REQUEST_INT").seq == 0
    for t in (0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4, 2.7, 3.0, 3.3, 3.6, 3.9, 4.2, 4.5, 4.8):
        server.tick(t)
    server.tick(5.05)  # a retry is due; the timeout is checked when none is
    assert server.tick(5.06) == []  # "Operation timeout": no MISSION_ACK
    assert not server.uploading()


def test_px4_keeps_the_old_mission_until_the_new_one_is_complete():
    server = px4()
    upload(server, [px4_item(i) for i in range(3)])
    server.handle(count_msg(2), GCS, 1.0)
    server.handle(item_msg(px4_item(0, z=50.0)), GCS, 1.1)
    assert len(server.items()) == 3  # inactive storage used for the transfer
    assert (
        only(server.handle(item_msg(px4_item(1)), GCS, 1.2), "MISSION_ACK").type
        == MissionResult.ACCEPTED
    )
    assert [it.z for it in server.items()] == [50.0, 100.0]


def test_px4_ignores_an_item_out_of_sequence_and_re_acks_a_resent_last_item():
    server = px4()
    items = [px4_item(i) for i in range(2)]
    server.handle(count_msg(2), GCS, 0.0)
    assert server.handle(item_msg(items[1]), GCS, 0.1) == []  # "ignore item"
    server.handle(item_msg(items[0]), GCS, 0.2)
    assert (
        only(server.handle(item_msg(items[1]), GCS, 0.3), "MISSION_ACK").type
        == MissionResult.ACCEPTED
    )
    assert (
        only(server.handle(item_msg(items[1]), GCS, 0.4), "MISSION_ACK").type
        == MissionResult.ACCEPTED
    )
    assert (
        only(server.handle(item_msg(items[0]), GCS, 0.5), "MISSION_ACK").type == MissionResult.ERROR
    )


def test_px4_ground_station_cancel_ends_the_upload():
    server = px4()
    server.handle(count_msg(4), GCS, 0.0)
    assert server.handle(ack_msg(MissionResult.OPERATION_CANCELLED), GCS, 0.1) == []
    assert not server.uploading()


def test_px4_one_transfer_at_a_time():
    server = px4()
    upload(server, [px4_item(i) for i in range(2)])
    server.handle(count_msg(3), GCS, 0.0)
    assert only(server.handle(count_msg(3), OTHER, 0.1), "MISSION_ACK").type == MissionResult.ERROR
    assert (
        only(server.handle(count_msg(3, FENCE), OTHER, 0.1), "MISSION_ACK").type
        == MissionResult.ERROR
    )
    req = mavlink.MAVLink_mission_request_list_message(1, 1, FENCE)
    assert server.handle(req, OTHER, 0.1) == []  # "download request ignored, already active"
    clear = mavlink.MAVLink_mission_clear_all_message(1, 1, MISSION)
    assert server.handle(clear, GCS, 0.1) == []  # "IGN CLEAR CMD: Busy"
    assert server.uploading()


def test_px4_download_needs_request_list_first():
    server = px4()
    upload(server, [px4_item(i) for i in range(2)])
    req = mavlink.MAVLink_mission_request_int_message(1, 1, 0, MISSION)
    assert server.handle(req, OTHER, 0.0) == []  # not the partner, no transfer: ignored
    assert len(download(server)) == 2


def test_copter_keeps_what_copter_keeps():
    server = MissionServer(ARDUPILOT_COPTER)
    items = [item(0), item(1, param1=5.0, param2=30.0)]
    assert upload(server, items).type == MissionResult.ACCEPTED
    got = download(server)[1]
    expected = ARDUPILOT_COPTER.stored(items[1], MISSION)
    assert got.same_on_wire(expected) and got.param1 == 5.0  # the delay is kept
    assert expected != ARDUPILOT_PLANE.stored(items[1], MISSION)


def test_do_jump_beyond_the_upload_or_to_home_is_an_error():
    server = ardupilot()
    jump = MissionItem(seq=2, command=177, frame=2, param1=9, param2=1)
    server.handle(count_msg(3), GCS, 0.0)
    server.handle(item_msg(item(0)), GCS, 0.0)
    server.handle(item_msg(item(1)), GCS, 0.0)
    assert only(server.handle(item_msg(jump), GCS, 0.0), "MISSION_ACK").type == MissionResult.ERROR
    ok = MissionItem(seq=2, command=177, frame=2, param1=1, param2=1)
    assert upload(server, [item(0), item(1), ok]).type == MissionResult.ACCEPTED
