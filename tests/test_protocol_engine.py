"""The ground-station mission protocol engine over every fault docs/protocol.md lists.

No sockets: the vehicle's messages are built by hand, time is a number.
"""

from __future__ import annotations

import random

import pytest

from groundstation.protocol.engine import (
    Clear,
    Download,
    Upload,
    VehicleSession,
    item_to_message,
    mavlink,
)
from groundstation.protocol.results import (
    MissionTypeMismatch,
    ProtocolViolation,
    TransferBusy,
    TransferCancelled,
    TransferRejected,
    TransferTimeout,
)
from groundstation.protocol.timing import Timeouts
from mavproto.items import Command, Frame, MissionItem, MissionType
from mavproto.results import MissionResult

SYS, COMP = 2, 1
T = Timeouts()


def items(n: int, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
    return [
        MissionItem(
            seq=i,
            command=Command.NAV_WAYPOINT,
            frame=Frame.GLOBAL_RELATIVE_ALT,
            param2=100.0,
            x=45.75 + i * 1e-4,
            y=126.63 - i * 1e-4,
            z=1000.0 + i / 3,
            mission_type=mission_type,
        )
        for i in range(n)
    ]


def from_vehicle(msg, sysid: int = SYS, compid: int = COMP):
    """Stamp ``msg`` as if it arrived from (sysid, compid)."""
    msg._header = mavlink.MAVLink_header(msg.id, srcSystem=sysid, srcComponent=compid)
    return msg


def request(seq: int, mission_type: int = 0, legacy: bool = False, **src):
    cls = (
        mavlink.MAVLink_mission_request_message
        if legacy
        else (mavlink.MAVLink_mission_request_int_message)
    )
    return from_vehicle(cls(255, 190, seq, mission_type), **src)


def ack(result: int, mission_type: int = 0, **src):
    return from_vehicle(mavlink.MAVLink_mission_ack_message(255, 190, result, mission_type), **src)


def count(n: int, mission_type: int = 0):
    return from_vehicle(mavlink.MAVLink_mission_count_message(255, 190, n, mission_type))


def item_msg(item: MissionItem):
    msg = item_to_message(item, 255, 190)
    return from_vehicle(msg)


def heartbeat():
    return from_vehicle(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 0, 3))


def upload(n: int = 3, **kw) -> Upload:
    return Upload(items(n), target_system=SYS, target_component=COMP, **kw)


def types(msgs) -> list[tuple]:
    return [
        (m.get_type(), getattr(m, "seq", getattr(m, "count", getattr(m, "type", None))))
        for m in msgs
    ]


def run_clean_upload(up: Upload, t0: float = 0.0) -> None:
    n = len(up.items)
    for s in range(n):
        assert types(up.receive(request(s), t0)) == [("MISSION_ITEM_INT", s)]
    assert up.receive(ack(0), t0) == []


# -- the happy paths ------------------------------------------------------


def test_upload_sends_count_then_each_requested_item_then_succeeds():
    up = upload(3)
    out = up.start(0.0)
    assert types(out) == [("MISSION_COUNT", 3)]
    assert out[0].target_system == SYS and out[0].mission_type == 0
    sent = up.receive(request(0), 0.01)
    assert sent[0].x == round(45.75 * 1e7) and sent[0].command == 16
    assert up.progress == (0, 3)
    up.receive(request(1), 0.02)
    up.receive(request(2), 0.03)
    assert up.progress == (2, 3)
    up.receive(ack(0), 0.04)
    assert up.done and up.outcome() == 3 and up.progress == (3, 3)
    assert up.poll(100.0) == []


def test_upcoming_names_the_next_item_which_is_then_the_one_sent():
    up = upload(3)
    assert up.upcoming() == []  # not started: nothing is due
    up.start(0.0)
    (first,) = up.upcoming()
    assert (first.get_type(), first.seq) == ("MISSION_ITEM_INT", 0)
    assert up.receive(request(0), 0.01)[0] is first  # the very message prepared
    assert [m.seq for m in up.upcoming()] == [1]
    assert up.progress == (0, 3) and up.stats.sent == 2  # asking changed nothing
    up.receive(request(1), 0.02)
    up.receive(request(2), 0.03)
    assert up.upcoming() == []  # nothing after the last item
    up.receive(ack(0), 0.04)
    assert up.done and up.upcoming() == []
    down = Download(target_system=SYS)
    down.start(0.0)
    assert down.upcoming() == []  # the default: no hint


@pytest.mark.parametrize(
    "mission_type", [MissionType.MISSION, MissionType.FENCE, MissionType.RALLY]
)
def test_every_mission_type_is_carried_on_every_message(mission_type):
    up = Upload(items(2), target_system=SYS, mission_type=mission_type)
    assert up.start(0)[0].mission_type == mission_type
    assert up.receive(request(0, mission_type), 0)[0].mission_type == mission_type
    up.receive(request(1, mission_type), 0)
    up.receive(ack(0, mission_type), 0)
    assert up.outcome() == 2
    down = Download(target_system=SYS, mission_type=mission_type)
    assert down.start(0)[0].mission_type == mission_type
    assert down.receive(count(0, mission_type), 0)[0].mission_type == mission_type
    clear = Clear(target_system=SYS, mission_type=mission_type)
    assert types(clear.start(0)) == [("MISSION_CLEAR_ALL", None)]
    clear.receive(ack(0, mission_type), 0)
    assert clear.done and clear.error is None


def test_upload_of_an_empty_list_ends_on_the_ack_to_count():
    up = upload(0)
    assert types(up.start(0)) == [("MISSION_COUNT", 0)]
    up.receive(ack(0), 0.1)
    assert up.outcome() == 0


def test_legacy_mission_request_is_answered_with_mission_item_int():
    up = upload(2)
    up.start(0)
    assert types(up.receive(request(0, legacy=True), 0)) == [("MISSION_ITEM_INT", 0)]
    assert types(up.receive(request(1, legacy=True), 0)) == [("MISSION_ITEM_INT", 1)]
    up.receive(ack(0), 0)
    assert up.outcome() == 2


# -- no answer, lost requests, timeouts ----------------------------------


def test_no_answer_to_count_on_first_try_resends_count_and_recovers():
    up = upload(2)
    up.start(0.0)
    assert up.poll(T.ack - 0.01) == []
    assert types(up.poll(T.ack)) == [("MISSION_COUNT", 2)]
    run_clean_upload(up, T.ack + 0.1)
    assert up.outcome() == 2 and up.stats.timeouts == 1


def test_no_answer_to_count_on_any_try_times_out_after_all_retries():
    up = upload(2)
    up.start(0.0)
    now, resent = 0.0, 0
    while not up.done:
        now = up.deadline
        resent += len(up.poll(now))
    assert resent == T.retries
    assert now == pytest.approx(T.give_up_after())
    with pytest.raises(
        TransferTimeout,
        match=r"vehicle 2 \(sysid 2\): mission upload timed out "
        r"waiting for a request for item 0 \(no answer in 9 s, 6 tries\)",
    ):
        up.outcome()
    assert up.error.item == 0


@pytest.mark.parametrize("lost_after", [0, 1])
def test_no_request_for_item_1_or_2_resends_the_last_item_then_times_out(lost_after):
    up = upload(4)
    up.start(0.0)
    for s in range(lost_after + 1):
        up.receive(request(s), 0.1)
    # no request for the next item: the last item and the next go out again after `item` s
    # (whichever was lost, the vehicle takes the one it expects)
    out = up.poll(0.1 + T.item)
    assert types(out) == [("MISSION_ITEM_INT", lost_after), ("MISSION_ITEM_INT", lost_after + 1)]
    resends = 1
    while not up.done:
        now = up.deadline
        resends += bool(up.poll(now))
    # resent every `item` s, given up once nothing moved for ack * (retries + 1)
    assert now == pytest.approx(0.1 + T.give_up_after())
    # (the interval shrinks toward 40% of item on a link measured to be fast)
    assert T.give_up_after() / T.item - 1 <= resends <= 2.5 * T.give_up_after() / T.item
    with pytest.raises(TransferTimeout, match=f"after item {lost_after}") as err:
        up.outcome()
    assert err.value.item == lost_after + 1


def test_a_lost_request_then_a_re_request_recovers():
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    up.poll(T.item)  # request 1 lost, item 0 resent
    assert types(up.receive(request(1), 0.5)) == [("MISSION_ITEM_INT", 1)]
    up.receive(request(2), 0.5)
    up.receive(ack(0), 0.5)
    assert up.outcome() == 3


def test_item_timeout_follows_the_measured_round_trip():
    up = upload(10)
    up.start(0.0)
    t = 0.0
    for s in range(5):
        up.receive(request(s), t)
        t += 0.03  # the vehicle answers 30 ms after each item
    up.receive(request(5), t)
    assert up.deadline - t == pytest.approx(4 * 0.03)  # 4 round trips, not 250 ms
    fast = upload(10)
    fast.start(0.0)
    for s in range(5):
        fast.receive(request(s), s * 1e-4)  # loopback: never below 40% of Timeouts.item
    assert fast.deadline - 4e-4 == pytest.approx(0.4 * T.item)
    slow = upload(10)
    slow.start(0.0)
    for s in range(5):
        slow.receive(request(s), s * 1.0)  # a slow link: never more than Timeouts.item
    assert slow.deadline - 4.0 == pytest.approx(T.item)


def test_items_sent_ahead_on_a_timeout_count_as_sent():
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    assert types(up.poll(T.item)) == [("MISSION_ITEM_INT", 0), ("MISSION_ITEM_INT", 1)]
    # its request for item 1 had been lost: it took the item sent ahead
    up.receive(request(2), 0.3)
    up.receive(ack(0), 0.3)
    assert up.outcome() == 3


def test_no_final_ack_times_out_naming_the_final_ack():
    up = upload(2)
    up.start(0)
    up.receive(request(0), 0)
    up.receive(request(1), 0)
    assert types(up.poll(T.item)) == [("MISSION_ITEM_INT", 1)]  # in case the last item was lost
    while not up.done:
        up.poll(up.deadline)
    with pytest.raises(TransferTimeout, match="waiting for the final MISSION_ACK"):
        up.outcome()


# -- wrong requests, duplicates, unrelated traffic --------------------------


def test_request_out_of_range_is_a_protocol_violation_naming_the_item():
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    assert up.receive(request(7), 0) == []
    with pytest.raises(ProtocolViolation, match=r"requested item 7 of a 3-item list") as err:
        up.outcome()
    assert err.value.item == 7


def test_request_with_the_wrong_sequence_is_answered_with_that_item():
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    up.receive(request(1), 0)
    # the vehicle goes back (it lost item 1): we send what it asks for
    assert types(up.receive(request(1), 0)) == [("MISSION_ITEM_INT", 1)]
    assert types(up.receive(request(0), 0)) == [("MISSION_ITEM_INT", 0)]
    up.receive(request(2), 0)
    up.receive(ack(0), 0)
    assert up.outcome() == 3 and up.stats.resent == 2


def test_duplicate_requests_each_get_the_item_again():
    up = upload(3)
    up.start(0)
    for s in (0, 0, 1, 1, 1, 2, 2):
        assert types(up.receive(request(s), 0)) == [("MISSION_ITEM_INT", s)]
    up.receive(ack(0), 0)
    assert up.outcome() == 3 and up.stats.resent == 4


def test_unrelated_messages_and_other_vehicles_are_ignored():
    up = upload(2)
    up.start(0)
    noise = [
        heartbeat(),
        request(0, sysid=3),  # another vehicle
        request(0, compid=42),  # another component of the vehicle
        ack(4, sysid=7),  # another vehicle's NACK
        from_vehicle(mavlink.MAVLink_mission_request_int_message(254, 0, 0, 0)),  # other GCS
        from_vehicle(mavlink.MAVLink_mission_current_message(0)),
    ]
    for m in noise:
        assert up.receive(m, 0) == []
    assert not up.done
    up.receive(request(0), 0)
    for m in noise:
        assert up.receive(m, 0) == []
    up.receive(request(1), 0)
    up.receive(ack(0), 0)
    assert up.outcome() == 2


# -- ACKs ------------------------------------------------------------------


@pytest.mark.parametrize("at", [0, 1])
def test_error_ack_at_item_0_or_1_ends_with_the_code_by_name(at):
    up = upload(5)
    up.start(0)
    for s in range(at + 1):
        up.receive(request(s), 0)
    up.receive(ack(MissionResult.NO_SPACE), 0)
    with pytest.raises(TransferRejected) as err:
        up.outcome()
    assert str(err.value) == (
        f"vehicle 2 (sysid 2): mission upload rejected at item {at}: "
        "MAV_MISSION_NO_SPACE (vehicle has no space for the mission)"
    )
    assert err.value.result == MissionResult.NO_SPACE and err.value.item == at


def test_error_ack_to_the_count_names_no_item():
    up = upload(5)
    up.start(0)
    up.receive(ack(MissionResult.DENIED), 0)
    with pytest.raises(TransferRejected, match=r"mission upload rejected: MAV_MISSION_DENIED"):
        up.outcome()


def test_final_error_ack_ends_rejected():
    up = Upload(items(2), target_system=SYS, mission_type=MissionType.FENCE)
    up.start(0)
    up.receive(request(0, 1), 0)
    up.receive(request(1, 1), 0)
    up.receive(ack(MissionResult.INVALID_PARAM1, 1), 0)
    with pytest.raises(
        TransferRejected,
        match=r"fence upload rejected at item 1: "
        r"MAV_MISSION_INVALID_PARAM1 \(param1 is invalid\)",
    ):
        up.outcome()


@pytest.mark.parametrize(
    "code",
    # INVALID_SEQUENCE is not an error in an upload (MissionItemProtocol::handle_mission_item
    # answers every duplicate with it and carries on): see the tests below.
    [r for r in MissionResult if r not in (MissionResult.ACCEPTED, MissionResult.INVALID_SEQUENCE)],
)
def test_every_nack_code_maps_to_its_name_and_a_specific_error(code):
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    up.receive(request(1), 0)
    up.receive(request(2), 0)
    up.receive(ack(code), 0)
    if code == MissionResult.OPERATION_CANCELLED:
        with pytest.raises(TransferCancelled, match="cancelled by the vehicle at item 2"):
            up.outcome()
    else:
        with pytest.raises(TransferRejected, match=f"MAV_MISSION_{code.name} ") as err:
            up.outcome()
        assert err.value.result == code
        assert code.description in str(err.value)


def test_invalid_sequence_is_never_fatal_and_is_counted():
    # Was: fatal unless we had just sent an item again. ArduPilot's
    # MissionItemProtocol::handle_mission_item answers every duplicate or early item
    # with INVALID_SEQUENCE and carries on, so the old rule failed good uploads.
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    up.poll(T.item)  # item 0 again and item 1 ahead
    up.receive(ack(MissionResult.INVALID_SEQUENCE), 0.3)  # it dropped one of them
    assert not up.done
    run_clean_upload(up, 0.3)
    assert up.outcome() == 3
    plain = upload(3)
    plain.start(0)
    plain.receive(request(0), 0)
    plain.receive(ack(MissionResult.INVALID_SEQUENCE), 0)
    assert not plain.done and plain.stats.invalid_sequence == 1


def test_an_invalid_sequence_storm_on_a_slow_link_still_completes():
    """Every item arrives twice (our resend crossing the vehicle's re-request): each
    duplicate is answered INVALID_SEQUENCE, interleaved with the next requests."""
    n = 20
    up = upload(n)
    up.start(0.0)
    t = 0.0
    for s in range(n):
        t += 0.2
        assert types(up.receive(request(s), t))[0] == ("MISSION_ITEM_INT", s)
        for _ in range(3):
            assert up.receive(ack(MissionResult.INVALID_SEQUENCE), t) == []
        up.receive(request(s), t)  # a re-request of the same item: sent again
    up.receive(ack(0), t)
    assert up.outcome() == n and up.unconfirmed is None
    assert up.stats.invalid_sequence == 3 * n


def test_a_silent_vehicle_answering_only_invalid_sequence_still_times_out():
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    while not up.done:
        up.receive(ack(MissionResult.INVALID_SEQUENCE), up.deadline)
        up.poll(up.deadline)
    with pytest.raises(TransferTimeout):
        up.outcome()


def test_lost_final_ack_then_error_for_the_resent_last_item_ends_unconfirmed():
    up = upload(3)
    up.start(0)
    for s in range(3):
        up.receive(request(s), 0)
    # the ACCEPTED is lost; our timeout sends the last item again
    assert types(up.poll(up.deadline)) == [("MISSION_ITEM_INT", 2)]
    # GCS_MAVLINK::handle_mission_item: no upload in progress -> MAV_MISSION_ERROR
    up.receive(ack(MissionResult.ERROR), up.deadline - T.item + 0.1)
    assert up.outcome() == 3
    assert up.unconfirmed is not None and "final MISSION_ACK was lost" in up.unconfirmed


def test_lost_request_for_the_last_item_then_lost_ack_is_settled_too():
    """The request for the last item is lost; our timeout sends it ahead with the one
    before, the vehicle completes, its ACCEPTED is lost; the next resend gets ERROR."""
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    up.receive(request(1), 0)
    assert types(up.poll(up.deadline)) == [("MISSION_ITEM_INT", 1), ("MISSION_ITEM_INT", 2)]
    up.poll(up.deadline)  # nothing heard: items sent again after the last one went out
    up.receive(ack(MissionResult.ERROR), up.deadline)
    assert up.outcome() == 3 and up.unconfirmed is not None


def test_error_for_the_last_item_sent_once_is_a_rejection():
    up = upload(3)
    up.start(0)
    for s in range(3):
        up.receive(request(s), 0)
    up.receive(ack(MissionResult.ERROR), 0)
    with pytest.raises(TransferRejected, match="rejected at item 2: MAV_MISSION_ERROR"):
        up.outcome()


def test_error_before_every_item_was_sent_is_a_rejection_even_after_a_resend():
    up = upload(3)
    up.start(0)
    up.receive(request(0), 0)
    up.poll(up.deadline)
    up.receive(ack(MissionResult.ERROR), 0.5)
    assert isinstance(up.error, TransferRejected)


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        ({"param2": float("inf")}, ["item 1", "param2", "finite"]),
        ({"x": 95.0}, ["item 1", "latitude", "-90..90"]),
        ({"command": 70000}, ["item 1", "command 70000", "0..65535"]),
        ({"frame": 256}, ["item 1", "frame 256", "0..255"]),
    ],
)
def test_an_unencodable_item_is_refused_before_anything_is_sent(bad, words):
    from dataclasses import replace

    from groundstation.protocol.results import ItemRefused

    its = items(3)
    its[1] = replace(its[1], **bad)
    with pytest.raises(ItemRefused) as err:
        Upload(its, target_system=SYS, target_component=COMP)
    text = str(err.value)
    assert text.startswith("vehicle 2 (sysid 2): mission upload refused") and "nothing sent" in text
    assert err.value.item == 1 and "\n" not in text
    for w in words:
        assert w in text


def test_what_the_profile_cannot_store_is_refused_before_the_count():
    from dataclasses import replace

    from groundstation.protocol.results import ItemRefused
    from mavproto.profiles import ARDUPILOT_PLANE, PX4

    its = items(4)
    its[2] = replace(its[2], param2=300.0)
    with pytest.raises(
        ItemRefused, match=r"item 2: param2 \(acceptance radius, m\) 300 is outside 0..255"
    ):
        Upload(its, target_system=SYS, profile=ARDUPILOT_PLANE)
    up = Upload(its, target_system=SYS, profile=PX4)  # PX4 keeps a float radius
    assert types(up.start(0)) == [("MISSION_COUNT", 4)]


def test_without_send_ahead_a_timeout_resends_only_the_last_item():
    up = upload(3, send_ahead=False)
    up.start(0)
    up.receive(request(0), 0)
    assert types(up.poll(T.item)) == [("MISSION_ITEM_INT", 0)]


def test_unknown_result_code_still_has_a_message():
    assert MissionResult.describe(99) == "unknown MAV_MISSION_RESULT 99"


@pytest.mark.parametrize("after", [0, 2])
def test_early_or_final_ack_with_items_missing_is_a_protocol_violation(after):
    up = upload(5)
    up.start(0)
    for s in range(after):
        up.receive(request(s), 0)
    up.receive(ack(0), 0)
    with pytest.raises(
        ProtocolViolation,
        match=rf"ACCEPTED after {after} of 5 items "
        rf"\(item {after} was never requested or sent\)",
    ):
        up.outcome()


def test_final_ack_with_a_skipped_item_is_a_protocol_violation():
    up = upload(4)
    up.start(0)
    for s in (0, 1, 3):  # the vehicle never asked for item 2
        up.receive(request(s), 0)
    up.receive(ack(0), 0)
    with pytest.raises(ProtocolViolation, match="item 2 was never requested"):
        up.outcome()


# -- mission type mismatch ----------------------------------------------------


def test_request_for_another_mission_type_is_a_mismatch():
    up = Upload(items(2), target_system=SYS, mission_type=MissionType.FENCE)
    up.start(0)
    up.receive(request(0, mission_type=0), 0)  # a vehicle that dropped the extension
    with pytest.raises(
        MissionTypeMismatch,
        match=r"fence upload failed: the vehicle answered "
        r"with a MISSION_REQUEST_INT for mission type 0, not 1",
    ):
        up.outcome()


def test_download_count_for_another_type_is_a_mismatch():
    down = Download(target_system=SYS, mission_type=MissionType.RALLY)
    down.start(0)
    down.receive(count(3, mission_type=0), 0)
    assert isinstance(down.error, MissionTypeMismatch)


def test_clear_all_accepts_an_ack_of_any_type():
    clear = Clear(target_system=SYS, mission_type=MissionType.ALL)
    clear.start(0)
    clear.receive(ack(0, mission_type=0), 0)
    assert clear.done and clear.error is None


# -- cancel ---------------------------------------------------------------


def test_cancel_mid_transfer_sends_operation_cancelled_and_no_late_timeout_fires():
    up = upload(5)
    up.start(0)
    up.receive(request(0), 0)
    up.receive(request(1), 0)
    out = up.cancel(0.1)
    assert types(out) == [("MISSION_ACK", MissionResult.OPERATION_CANCELLED)]
    assert out[0].target_system == SYS and out[0].mission_type == 0
    for t in (0.2, 1.0, 10.0, 100.0):
        assert up.poll(t) == []
    assert up.receive(request(2), 0.2) == []
    assert up.cancel(0.3) == []
    with pytest.raises(
        TransferCancelled, match=r"mission upload cancelled by the operator at item 2"
    ):
        up.outcome()


def test_10000_item_upload_cancelled_midway():
    up = upload(10_000)
    up.start(0)
    for s in range(5_000):
        up.receive(request(s), s * 1e-4)
    assert up.progress == (4_999, 10_000)
    assert types(up.cancel(0.5)) == [("MISSION_ACK", 15)]
    assert up.poll(1e6) == [] and isinstance(up.error, TransferCancelled)
    assert up.error.item == 5_000


def test_cancel_a_download():
    down = Download(target_system=SYS)
    down.start(0)
    down.receive(count(4), 0)
    out = down.cancel(0.1, "by Ctrl-C")
    assert types(out) == [("MISSION_ACK", 15)]
    assert "mission download cancelled by Ctrl-C at item 0" in str(down.error)


# -- download ---------------------------------------------------------------


def test_download_requests_every_item_and_acks():
    sent = items(3)
    down = Download(target_system=SYS)
    assert types(down.start(0)) == [("MISSION_REQUEST_LIST", None)]
    assert types(down.receive(count(3), 0)) == [("MISSION_REQUEST_INT", 0)]
    assert types(down.receive(item_msg(sent[0]), 0)) == [("MISSION_REQUEST_INT", 1)]
    assert down.progress == (1, 3)
    down.receive(item_msg(sent[1]), 0)
    assert types(down.receive(item_msg(sent[2]), 0)) == [("MISSION_ACK", 0)]
    got = down.outcome()
    assert len(got) == 3 and all(a.same_on_wire(b) for a, b in zip(sent, got, strict=True))


def test_download_with_a_lost_count_resends_the_request_list():
    down = Download(target_system=SYS)
    down.start(0)
    assert types(down.poll(T.ack)) == [("MISSION_REQUEST_LIST", None)]
    down.receive(count(0), 2.0)
    assert down.outcome() == []


def test_download_of_an_empty_list_acks_at_once():
    down = Download(target_system=SYS, mission_type=MissionType.FENCE)
    down.start(0)
    assert types(down.receive(count(0, 1), 0)) == [("MISSION_ACK", 0)]
    assert down.outcome() == []


def test_download_with_lost_items_re_requests_them():
    sent = items(3)
    down = Download(target_system=SYS)
    down.start(0)
    down.receive(count(3), 0)
    down.receive(item_msg(sent[0]), 0)
    assert types(down.poll(T.item)) == [("MISSION_REQUEST_INT", 1)]  # item 1 lost
    # an out-of-sequence item is dropped and the expected one asked for again
    assert types(down.receive(item_msg(sent[2]), 0.3)) == [("MISSION_REQUEST_INT", 1)]
    assert down.receive(item_msg(sent[0]), 0.3) == []  # a duplicate: ignored
    down.receive(item_msg(sent[1]), 0.3)
    down.receive(item_msg(sent[2]), 0.3)
    assert len(down.outcome()) == 3


def test_download_silent_after_count_times_out_naming_the_item():
    down = Download(target_system=SYS)
    down.start(0)
    down.receive(count(5), 0)
    down.receive(item_msg(items(1)[0]), 0)
    while not down.done:
        down.poll(down.deadline)
    with pytest.raises(TransferTimeout, match="mission download timed out waiting for item 1") as e:
        down.outcome()
    assert e.value.item == 1


def test_download_error_ack_is_rejected():
    down = Download(target_system=SYS)
    down.start(0)
    down.receive(ack(MissionResult.DENIED), 0)
    with pytest.raises(TransferRejected, match="mission download rejected: MAV_MISSION_DENIED"):
        down.outcome()


def test_download_right_after_an_upload_ignores_the_uploads_straggling_acks():
    """ArduPilot answers our late items of the finished upload with ERROR (no upload in
    progress) or INVALID_SEQUENCE; they arrive during the verifying download."""
    down = Download(target_system=SYS)
    down.start(0)
    down.receive(ack(MissionResult.ERROR), 0)
    down.receive(count(2), 0)
    down.receive(ack(MissionResult.INVALID_SEQUENCE), 0)
    down.receive(item_msg(items(2)[0]), 0)
    down.receive(ack(MissionResult.ERROR), 0)
    down.receive(item_msg(items(2)[1]), 0)
    assert len(down.outcome()) == 2 and down.stats.invalid_sequence == 3


def test_clear_retries_then_times_out_and_reports_a_nack():
    clear = Clear(target_system=SYS, mission_type=MissionType.FENCE)
    clear.start(0)
    assert types(clear.poll(T.ack)) == [("MISSION_CLEAR_ALL", None)]
    clear.receive(ack(MissionResult.DENIED, 1), 2.0)
    with pytest.raises(TransferRejected, match="fence clear rejected: MAV_MISSION_DENIED"):
        clear.outcome()
    silent = Clear(target_system=SYS)
    silent.start(0)
    while not silent.done:
        silent.poll(silent.deadline)
    assert isinstance(silent.error, TransferTimeout)


# -- two at once -----------------------------------------------------------


def test_two_operations_at_once_on_one_vehicle_are_refused():
    session = VehicleSession(target_system=SYS, vehicle="2")
    first = upload(3)
    session.begin(first)
    with pytest.raises(TransferBusy, match=r"mission download refused: a mission upload is still"):
        session.begin(Download(target_system=SYS))
    first.start(0)
    first.cancel(0)
    session.begin(Download(target_system=SYS))  # free again once the first is done


# -- loss both ways against a vehicle-side mirror -------------------------------


class LossyVehicle:
    """A minimal vehicle mission server (ArduPilot-like re-requests) behind a lossy link."""

    def __init__(self, rng: random.Random, loss: float, rerequest: float = 0.4):
        self.rng, self.loss, self.rerequest = rng, loss, rerequest
        self.stored: list = []
        self.expect = None
        self.count = 0
        self.deadline = None
        self.outbox: list = []

    def _send(self, msg):
        if self.rng.random() >= self.loss:
            self.outbox.append(from_vehicle(msg))
            if self.rng.random() < 0.05:  # duplicated on the way
                self.outbox.append(from_vehicle(msg))

    def _request(self, now):
        self._send(mavlink.MAVLink_mission_request_int_message(255, 190, self.expect, 0))
        self.deadline = now + self.rerequest

    def receive(self, msg, now):
        if self.rng.random() < self.loss:
            return
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            self.count, self.stored, self.expect = msg.count, [], 0
            self._request(now)
        elif kind == "MISSION_ITEM_INT" and self.expect is not None:
            if msg.seq != self.expect:
                return  # dropped; the re-request asks again
            self.stored.append(msg)
            self.expect += 1
            if self.expect == self.count:
                self.expect, self.deadline = None, None
                self._send(mavlink.MAVLink_mission_ack_message(255, 190, 0, 0))
            else:
                self._request(now)
        elif kind == "MISSION_ACK" and self.expect is not None and msg.type == 0:
            self.expect = None

    def poll(self, now):
        if self.expect is not None and self.deadline is not None and now >= self.deadline:
            self._request(now)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_5_percent_loss_both_ways_gives_a_byte_exact_round_trip(seed):
    rng = random.Random(seed)
    vehicle = LossyVehicle(rng, loss=0.05)
    up = Upload(items(200), target_system=SYS, target_component=COMP)
    now, latency = 0.0, 0.005
    for m in up.start(now):
        vehicle.receive(m, now)
    while not up.done:
        now += latency
        inbox, vehicle.outbox = vehicle.outbox, []
        for m in inbox:
            for out in up.receive(m, now):
                vehicle.receive(out, now)
        for out in up.poll(now):
            vehicle.receive(out, now)
        vehicle.poll(now)
        assert now < 120, "transfer did not finish"
    assert up.outcome() == 200
    sent = [item_to_message(it, SYS, COMP).pack(mavlink.MAVLink(None)) for it in up.items]
    stored = [m.pack(mavlink.MAVLink(None)) for m in vehicle.stored]
    assert stored == sent


def test_a_late_accepted_ack_from_an_earlier_transfer_is_ignored():
    down = Download(target_system=SYS, mission_type=MissionType.FENCE)
    down.start(0)
    down.receive(ack(0, 1), 0)  # the fence upload's ACK, repeated
    down.receive(ack(0, 0), 0)  # the mission upload's ACK, repeated
    assert not down.done
    down.receive(count(0, 1), 0)
    assert down.outcome() == []
    up = Upload(items(2), target_system=SYS, mission_type=MissionType.FENCE)
    up.start(0)
    up.receive(ack(0, 0), 0)  # a MISSION upload's ACK: not ours
    assert not up.done


def test_late_items_of_another_type_are_stragglers_not_a_mismatch():
    up = Upload(items(2), target_system=SYS, mission_type=MissionType.FENCE)
    up.start(0)
    assert up.receive(item_msg(items(1)[0]), 0) == []  # the mission download's last item, late
    assert not up.done
    up.receive(ack(MissionResult.UNSUPPORTED, 0), 0)  # but an error about type 0 is an answer
    assert isinstance(up.error, MissionTypeMismatch)
