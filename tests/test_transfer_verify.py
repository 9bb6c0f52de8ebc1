"""Verification by comparison on the wire, and the home rule (no sockets)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from groundstation.link import ARDUPILOT, VehicleInfo
from groundstation.protocol.results import VerificationMismatch
from groundstation.transfer import as_file_items, compare_items, items_for_autopilot
from mavproto.items import Frame, MissionType
from tests.transfer_helpers import file_items

ARDU = VehicleInfo(3, 1, ARDUPILOT, 1)
PX4 = VehicleInfo(3, 1, 12, 1)
WHERE = {"vehicle": "3", "system_id": 3, "mission_type": MissionType.MISSION}


def test_ardupilot_keeps_home_as_seq_0_others_drop_it():
    lines = file_items(4)
    ardu, rule = items_for_autopilot(lines, ARDU)
    assert (
        len(ardu) == 5
        and ardu[0].frame == Frame.GLOBAL
        and rule == "home kept as seq 0 (ardupilot-plane)"
    )
    px4, rule = items_for_autopilot(lines, PX4)
    assert len(px4) == 4 and rule == "home line dropped (px4)"
    assert [it.seq for it in px4] == [0, 1, 2, 3] and px4[0].same_on_wire(lines[1])
    assert px4[0].current == 1 and all(it.current == 0 for it in px4[1:])
    fence, rule = items_for_autopilot(lines[1:], PX4, MissionType.FENCE)
    assert len(fence) == 4 and all(it.mission_type == MissionType.FENCE for it in fence)
    assert rule.startswith("no home")


def test_identical_lists_verify_and_rounding_within_the_wire_format_is_equal():
    sent = file_items(5)
    got = [replace(it, x=it.wire_x / 1e7, y=it.wire_y / 1e7, z=float(f"{it.z:.5f}")) for it in sent]
    compare_items(sent, got, skip_home=False, **WHERE)


@pytest.mark.parametrize(
    ("field", "value", "shown"),
    [("x", 1e-6, "x"), ("param2", 1.0, "param2"), ("command", 5, "command"), ("z", 0.01, "z")],
)
def test_first_differing_item_and_field_are_named(field, value, shown):
    sent = file_items(5)
    got = list(sent)
    got[3] = replace(got[3], **{field: getattr(got[3], field) + value})
    with pytest.raises(
        VerificationMismatch,
        match=rf"vehicle 3 \(sysid 3\): mission upload not "
        rf"verified: item 3 differs in {shown} \(sent ",
    ) as err:
        compare_items(sent, got, skip_home=False, **WHERE)
    assert err.value.item == 3


def test_a_short_list_is_a_mismatch_and_home_may_be_skipped():
    sent = file_items(5)
    with pytest.raises(VerificationMismatch, match="sent 6 items but the vehicle holds 5"):
        compare_items(sent, sent[:5], skip_home=False, **WHERE)
    moved_home = [replace(sent[0], x=sent[0].x + 0.1), *sent[1:]]
    compare_items(sent, moved_home, skip_home=True, **WHERE)  # ArduPilot rewrote home
    with pytest.raises(VerificationMismatch, match="item 0 differs in x"):
        compare_items(sent, moved_home, skip_home=False, **WHERE)


def test_downloaded_items_become_a_file_with_home_at_line_0():
    lines = file_items(3)
    ardu, _ = items_for_autopilot(lines, ARDU)
    assert [a.same_on_wire(b) for a, b in zip(as_file_items(ardu, ARDU), lines, strict=True)] == [
        True
    ] * 4
    px4, _ = items_for_autopilot(lines, PX4)
    back = as_file_items(px4, PX4)
    assert len(back) == 4 and back[0].frame == Frame.GLOBAL and back[0].current == 1
    assert (back[0].x, back[0].y) == (px4[0].x, px4[0].y)
    assert all(a.same_on_wire(b) for a, b in zip(back[1:], lines[1:], strict=True))


# -- verification against what the autopilot keeps (mavproto.profiles) ----------------


def _ardupilot_download(sent, profile):
    """What a faithful ArduPilot hands back: each item as its profile stores it."""
    return [profile.stored(it, MissionType.MISSION) for it in sent]


def test_an_rtl_ended_mission_verifies_against_ardupilot_as_it_stores_it():
    from mavproto.items import Command, MissionItem
    from mavproto.profiles import ARDUPILOT_PLANE

    lines = file_items(4)
    lines.append(MissionItem(seq=5, command=Command.NAV_RETURN_TO_LAUNCH))  # frame 3 as planned
    sent, _ = items_for_autopilot(lines, ARDU)
    got = _ardupilot_download(sent, ARDUPILOT_PLANE)
    assert got[-1].frame == Frame.GLOBAL  # AP_Mission::mission_cmd_to_mavlink_int
    # the old, profile-less comparison failed it (z in whole cm, RTL's frame 0)
    with pytest.raises(VerificationMismatch, match=r"item 2 differs in z"):
        compare_items(sent, got, skip_home=True, **WHERE)
    with pytest.raises(
        VerificationMismatch, match=r"item 1 differs in frame \(sent 3, vehicle holds 0\)"
    ):
        compare_items(sent[:1] + sent[5:], got[:1] + got[5:], skip_home=True, **WHERE)
    assert compare_items(sent, got, skip_home=True, profile=ARDUPILOT_PLANE, **WHERE) is None


def test_a_real_difference_is_caught_and_says_what_the_autopilot_keeps():
    from mavproto.profiles import ARDUPILOT_PLANE

    sent, _ = items_for_autopilot(file_items(4), ARDU)
    sent[2] = replace(sent[2], param2=30.6)
    got = _ardupilot_download(sent, ARDUPILOT_PLANE)
    compare_items(sent, got, skip_home=True, profile=ARDUPILOT_PLANE, **WHERE)
    got[2] = replace(got[2], param2=31.0)
    with pytest.raises(
        VerificationMismatch,
        match=r"item 2 differs in param2 \(sent 30.6, ArduPlane keeps 30.0, vehicle holds 31.0\)",
    ):
        compare_items(sent, got, skip_home=True, profile=ARDUPILOT_PLANE, **WHERE)


def test_ardupilot_home_elsewhere_is_reported_not_failed_but_its_frame_is_checked():
    from mavproto.profiles import ARDUPILOT_PLANE

    sent, _ = items_for_autopilot(file_items(3), ARDU)
    got = _ardupilot_download(sent, ARDUPILOT_PLANE)
    got[0] = replace(got[0], x=got[0].x + 0.01, z=333.0)  # the vehicle's own home
    note = compare_items(sent, got, skip_home=True, profile=ARDUPILOT_PLANE, **WHERE)
    assert note is not None and note.startswith("home: the vehicle's seq 0 is its own home")
    got[0] = replace(got[0], frame=Frame.GLOBAL_RELATIVE_ALT)
    with pytest.raises(VerificationMismatch, match="item 0 differs in frame"):
        compare_items(sent, got, skip_home=True, profile=ARDUPILOT_PLANE, **WHERE)


def test_px4_gets_rtl_in_frame_mission_and_verifies_its_int_frames():
    from mavproto.items import Command, MissionItem
    from mavproto.profiles import PX4 as PX4_PROFILE

    lines = [*file_items(3), MissionItem(seq=4, command=Command.NAV_RETURN_TO_LAUNCH)]
    sent, rule = items_for_autopilot(lines, PX4)
    assert rule == "home line dropped (px4)" and sent[-1].frame == Frame.MISSION
    got = [PX4_PROFILE.stored(it, MissionType.MISSION) for it in sent]
    assert got[0].frame == Frame.GLOBAL_RELATIVE_ALT_INT
    compare_items(sent, got, skip_home=False, profile=PX4_PROFILE, **WHERE)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"command": 17}, "command"),
        ({"frame": Frame.GLOBAL}, "frame"),
        ({"x": 45.75 + 1e-7}, "x"),  # one degE7 step: a different int32
        ({"param2": 100.001}, "param2"),
        ({"z": float("nan")}, "z"),
    ],
)
def test_the_first_wire_difference_is_named_and_agrees_with_same_on_wire(change, field):
    item = replace(file_items(1)[1], x=45.75, param2=100.0)
    other = replace(item, **change)
    assert not item.same_on_wire(other)
    assert item.wire_difference(other)[0] == field
    # below the wire's resolution (float32 params, degE7 positions) nothing differs
    close = replace(item, x=item.x + 1e-9, param2=item.param2 + 1e-7, seq=9, current=1)
    assert item.same_on_wire(close) and item.wire_difference(close) is None
    nan = replace(item, param4=float("nan"))
    assert nan.same_on_wire(replace(nan)) and nan.wire_difference(replace(nan)) is None
