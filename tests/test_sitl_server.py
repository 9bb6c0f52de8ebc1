"""The vehicle-side mission protocol state machine, driven with a fake clock."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.protocol.engine import item_to_message
from mavproto.items import Command, MissionItem, MissionType
from sitl_mock.mission_server import (
    ACCEPTED,
    DENIED,
    ERROR,
    INVALID_SEQUENCE,
    NO_SPACE,
    OPERATION_CANCELLED,
    UNSUPPORTED,
    MissionServer,
    ServerConfig,
)

GCS = (255, 190)
OTHER = (254, 190)
MISSION, FENCE, RALLY = MissionType.MISSION, MissionType.FENCE, MissionType.RALLY


def item(seq: int, mission_type: int = MISSION, command: int = Command.NAV_WAYPOINT):
    return MissionItem(
        seq=seq,
        command=command,
        frame=3,
        param1=3.0 if command == Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION else 0.0,
        param2=10.0,
        x=47.0 + seq * 1e-4,
        y=8.5 + seq * 1e-4,
        z=100.0,
        mission_type=mission_type,
    )


def item_msg(it: MissionItem):
    return item_to_message(it, 1, 1)


def count_msg(n: int, mission_type: int = MISSION):
    return mavlink.MAVLink_mission_count_message(1, 1, n, mission_type)


def only(out, kind: str):
    assert [m.get_type() for m in out] == [kind], out
    return out[0]


def upload(server: MissionServer, items: list[MissionItem], sender=GCS, t: float = 0.0):
    """A perfect ground station: answer every request; return the final ACK."""
    mission_type = items[0].mission_type if items else MISSION
    out = server.handle(count_msg(len(items), mission_type), sender, t)
    while out and out[-1].get_type() == "MISSION_REQUEST_INT":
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
        got.append(only(server.handle(req, sender, 0.0), "MISSION_ITEM_INT"))
    return got


def test_upload_then_download_round_trip():
    server = MissionServer()
    items = [item(i) for i in range(5)]
    ack = upload(server, items)
    assert (ack.type, ack.mission_type, ack.target_system) == (ACCEPTED, MISSION, GCS[0])
    assert all(a.same_on_wire(b) for a, b in zip(server.items(), items, strict=True))
    got = download(server)
    assert [m.seq for m in got] == list(range(5))
    assert [m.x for m in got] == [it.wire_x for it in items]
    assert [e.kind for e in server.drain_events()] == ["received"]


def test_download_of_empty_list_gives_count_zero():
    out = MissionServer().handle(mavlink.MAVLink_mission_request_list_message(1, 1, 0), GCS, 0)
    assert only(out, "MISSION_COUNT").count == 0


def test_old_mission_dropped_as_soon_as_count_arrives():
    server = MissionServer()
    upload(server, [item(i) for i in range(3)])
    server.handle(count_msg(4), GCS, 1.0)
    assert server.items() == []  # ArduPilot: not atomic
    assert server.upload_progress() == (0, 4)


def test_re_request_after_a_second_then_give_up_after_eight():
    server = MissionServer()
    assert only(server.handle(count_msg(3), GCS, 0.0), "MISSION_REQUEST_INT").seq == 0
    server.handle(item_msg(item(0)), GCS, 0.1)
    assert server.tick(0.6) == []
    assert only(server.tick(1.1), "MISSION_REQUEST_INT").seq == 1
    assert server.tick(1.5) == []
    assert only(server.tick(2.2), "MISSION_REQUEST_INT").seq == 1
    # Re-requests go on until 8 s pass without a new item, then the upload is given up.
    seen = [m for t in range(3, 9) for m in server.tick(float(t))]
    assert {m.get_type() for m in seen} == {"MISSION_REQUEST_INT"}
    ack = only(server.tick(8.2), "MISSION_ACK")
    assert ack.type == OPERATION_CANCELLED
    assert not server.uploading()
    assert server.tick(20.0) == []
    assert server.drain_events()[-1].kind == "timeout"


def test_second_uploader_denied_while_first_continues():
    server = MissionServer()
    server.handle(count_msg(2), GCS, 0.0)
    assert only(server.handle(count_msg(5), OTHER, 0.1), "MISSION_ACK").type == DENIED
    assert only(server.handle(item_msg(item(0)), OTHER, 0.1), "MISSION_ACK").type == DENIED
    server.handle(item_msg(item(0)), GCS, 0.2)
    assert only(server.handle(item_msg(item(1)), GCS, 0.3), "MISSION_ACK").type == ACCEPTED
    assert len(server.items()) == 2


def test_same_uploader_may_restart():
    server = MissionServer()
    server.handle(count_msg(5), GCS, 0.0)
    server.handle(item_msg(item(0)), GCS, 0.0)
    assert upload(server, [item(0), item(1)], t=0.5).type == ACCEPTED
    assert len(server.items()) == 2


def test_no_space_over_capacity():
    server = MissionServer(ServerConfig(capacity=10))
    assert only(server.handle(count_msg(11), GCS, 0.0), "MISSION_ACK").type == NO_SPACE
    assert not server.uploading()
    assert upload(server, [item(i) for i in range(10)]).type == ACCEPTED


def test_out_of_sequence_item_dropped_and_expected_re_requested():
    server = MissionServer()
    server.handle(count_msg(4), GCS, 0.0)
    server.handle(item_msg(item(0)), GCS, 0.0)
    assert only(server.handle(item_msg(item(2)), GCS, 0.1), "MISSION_REQUEST_INT").seq == 1
    # A duplicate of an item already stored is ignored: the request stands.
    assert server.handle(item_msg(item(0)), GCS, 0.2) == []
    assert server.upload_progress() == (1, 4)


def test_cancel_by_ground_station_ends_upload_without_late_timeout():
    server = MissionServer()
    server.handle(count_msg(4), GCS, 0.0)
    cancel = mavlink.MAVLink_mission_ack_message(1, 1, OPERATION_CANCELLED, MISSION)
    assert server.handle(cancel, GCS, 0.5) == []
    assert not server.uploading()
    assert server.tick(1.5) == [] and server.tick(30.0) == []
    assert server.drain_events()[-1].kind == "cancelled"


def test_clear_one_type_and_all():
    server = MissionServer()
    upload(server, [item(i) for i in range(3)])
    upload(server, [item(i, FENCE, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION) for i in range(3)])
    upload(server, [item(i, RALLY, Command.NAV_RALLY_POINT) for i in range(2)])
    ack = only(
        server.handle(mavlink.MAVLink_mission_clear_all_message(1, 1, 0), GCS, 0), "MISSION_ACK"
    )
    assert (ack.type, server.items(), len(server.items(FENCE))) == (ACCEPTED, [], 3)
    clear_all = mavlink.MAVLink_mission_clear_all_message(1, 1, MissionType.ALL)
    assert only(server.handle(clear_all, GCS, 0), "MISSION_ACK").mission_type == MissionType.ALL
    assert server.items(FENCE) == [] and server.items(RALLY) == []


def test_clear_from_another_system_during_upload_is_denied():
    server = MissionServer()
    server.handle(count_msg(3), GCS, 0.0)
    clear = mavlink.MAVLink_mission_clear_all_message(1, 1, 0)
    assert only(server.handle(clear, OTHER, 0.1), "MISSION_ACK").type == DENIED
    assert server.uploading()


def test_types_are_stored_and_uploaded_independently():
    server = MissionServer()
    fence = [item(i, FENCE, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION) for i in range(3)]
    mission = [item(i) for i in range(2)]
    server.handle(count_msg(2, MISSION), GCS, 0.0)
    assert upload(server, fence).mission_type == FENCE  # while the mission upload is open
    server.handle(item_msg(mission[0]), GCS, 0.1)
    assert only(server.handle(item_msg(mission[1]), GCS, 0.1), "MISSION_ACK").type == ACCEPTED
    assert len(server.items(MISSION)) == 2 and len(server.items(FENCE)) == 3


def test_item_of_wrong_type_is_an_error():
    server = MissionServer()
    server.handle(count_msg(3, MISSION), GCS, 0.0)
    wrong = item(0, FENCE, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
    ack = only(server.handle(item_msg(wrong), GCS, 0.1), "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (ERROR, MISSION)
    assert not server.uploading()


def test_fence_command_in_mission_is_unsupported():
    server = MissionServer()
    server.handle(count_msg(1, MISSION), GCS, 0.0)
    bad = item(0, MISSION, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
    assert only(server.handle(item_msg(bad), GCS, 0.1), "MISSION_ACK").type == UNSUPPORTED


def test_download_denied_while_uploading_same_type():
    server = MissionServer()
    server.handle(count_msg(3), GCS, 0.0)
    req = mavlink.MAVLink_mission_request_list_message(1, 1, 0)
    assert only(server.handle(req, OTHER, 0.1), "MISSION_ACK").type == DENIED


def test_request_beyond_count_gives_count_and_invalid_sequence():
    server = MissionServer()
    upload(server, [item(i) for i in range(2)])
    out = server.handle(mavlink.MAVLink_mission_request_int_message(1, 1, 5, 0), GCS, 0.0)
    assert [m.get_type() for m in out] == ["MISSION_COUNT", "MISSION_ACK"]
    assert (out[0].count, out[1].type) == (2, INVALID_SEQUENCE)


def test_legacy_request_answered_with_float_item_and_legacy_requests_on_upload():
    server = MissionServer(ServerConfig(legacy_requests=True))
    assert only(server.handle(count_msg(1), GCS, 0.0), "MISSION_REQUEST").seq == 0
    server.handle(item_msg(item(0)), GCS, 0.0)
    got = only(
        server.handle(mavlink.MAVLink_mission_request_message(1, 1, 0, 0), GCS, 0.0), "MISSION_ITEM"
    )
    assert abs(got.x - item(0).x) < 1e-6


def test_lost_final_ack_is_repeated_for_the_last_item():
    server = MissionServer()
    items = [item(i) for i in range(3)]
    upload(server, items)
    assert only(server.handle(item_msg(items[2]), GCS, 1.0), "MISSION_ACK").type == ACCEPTED
    assert server.handle(item_msg(items[2]), OTHER, 1.0) == []


def test_injected_nack_at_item_k():
    server = MissionServer(ServerConfig(nack=(NO_SPACE, 2)))
    ack = upload(server, [item(i) for i in range(5)])
    assert ack.type == NO_SPACE
    assert server.items() == [] and not server.uploading()
    assert "item 2" in server.drain_events()[-1].text


def test_ten_thousand_items_and_a_cancel_midway():
    server = MissionServer()
    items = [item(i) for i in range(10_000)]
    assert upload(server, items).type == ACCEPTED
    assert len(server.items()) == 10_000
    server.handle(count_msg(10_000), GCS, 10.0)
    for it in items[:5000]:
        server.handle(item_msg(it), GCS, 10.0)
    assert server.upload_progress() == (5000, 10_000)
    cancel = mavlink.MAVLink_mission_ack_message(1, 1, OPERATION_CANCELLED, MISSION)
    server.handle(cancel, GCS, 10.1)
    assert server.items() == [] and server.tick(100.0) == []


def test_unrelated_messages_ignored_and_unknown_type_unsupported():
    server = MissionServer()
    assert server.handle(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), GCS, 0.0) == []
    out = server.handle(count_msg(2, 7), GCS, 0.0)
    assert only(out, "MISSION_ACK").type == UNSUPPORTED


def test_reset_forgets_everything():
    server = MissionServer()
    upload(server, [item(i) for i in range(3)])
    server.handle(count_msg(3, FENCE), GCS, 0.0)
    server.reset()
    assert server.items() == [] and not server.uploading(FENCE)
    assert server.tick(100.0) == []
