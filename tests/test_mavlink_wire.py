"""mavproto.wire: the same bytes and messages as pymavlink, faster."""

from __future__ import annotations

import random

import pytest

from groundstation.protocol.engine import mavlink
from mavproto import wire as mavlink_wire


def _mav(system: int = 255, component: int = 190, seq: int = 0):
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    mav.seq = seq
    return mav


def _messages():
    """A spread of messages: mission traffic, zero fields, extensions, arrays, strings."""
    rng = random.Random(6)
    out = [
        mavlink.MAVLink_mission_request_int_message(255, 190, 0, 0),
        mavlink.MAVLink_mission_request_int_message(255, 190, 517, 2),
        mavlink.MAVLink_mission_request_message(255, 190, 65535, 1),
        mavlink.MAVLink_mission_count_message(1, 1, 1000, 0),
        mavlink.MAVLink_mission_ack_message(255, 190, 15, 1),
        mavlink.MAVLink_mission_ack_message(0, 0, 0, 0),  # an all-zero payload keeps one byte
        mavlink.MAVLink_mission_request_list_message(1, 1, 2),
        mavlink.MAVLink_mission_clear_all_message(1, 1, 255),
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3),
        mavlink.MAVLink_command_long_message(1, 1, 300, 0, 1, 999, 0, 0, 0, 0, 0),
        mavlink.MAVLink_command_ack_message(300, 0, 0, 0, 255, 190),
        mavlink.MAVLink_mission_current_message(3, 10, 2, 0),
        mavlink.MAVLink_statustext_message(6, b"Mission complete"),  # a string: pymavlink's
        mavlink.MAVLink_autopilot_version_message(
            0xFFFF, 1, 2, 3, 4, [1] * 8, [2] * 8, [3] * 8, 5, 6, 7, [8] * 18
        ),  # arrays: pymavlink's
    ]
    for seq in (0, 1, 999, 65535):
        out.append(
            mavlink.MAVLink_mission_item_int_message(
                1,
                1,
                seq,
                rng.choice([0, 3, 6]),
                rng.choice([16, 17, 5002]),
                seq % 2,
                1,
                rng.uniform(-1e3, 1e3),
                100.0,
                0.0,
                float("nan"),
                rng.randint(-900000000, 900000000),
                rng.randint(-1800000000, 1800000000),
                rng.uniform(-100, 5000),
                rng.choice([0, 1, 2]),
            )
        )
    return out


def _fields(msg) -> list:
    return [repr(getattr(msg, name)) for name in msg.get_fieldnames()]


@pytest.mark.parametrize("msg", _messages(), ids=lambda m: m.get_type())
@pytest.mark.parametrize("seq", [0, 7, 255])
def test_pack_writes_the_bytes_pymavlink_writes(msg, seq):
    assert mavlink_wire.pack(_mav(seq=seq), msg) == msg.pack(_mav(seq=seq))


@pytest.mark.parametrize("msg", _messages(), ids=lambda m: m.get_type())
def test_a_prepared_message_packs_to_the_same_bytes(msg):
    want = msg.pack(_mav(seq=3))
    mavlink_wire.prepare(msg)
    assert mavlink_wire.pack(_mav(seq=3), msg) == want
    assert mavlink_wire.pack(_mav(seq=4), msg) == msg.pack(_mav(seq=4))


def test_pack_leaves_the_sequence_number_to_the_caller():
    mav = _mav(seq=41)
    mavlink_wire.pack(mav, mavlink.MAVLink_mission_count_message(1, 1, 3, 0))
    assert mav.seq == 41


@pytest.mark.parametrize("msg", _messages(), ids=lambda m: m.get_type())
def test_decode_gives_the_message_pymavlink_gives(msg):
    data = msg.pack(_mav(system=1, component=1, seq=200))
    (ours,) = mavlink_wire.decode_datagram(_mav(), data)
    theirs = _mav().decode(bytearray(data))
    assert type(ours) is type(theirs)
    assert ours.get_type() == theirs.get_type()
    assert _fields(ours) == _fields(theirs)
    assert (ours.get_srcSystem(), ours.get_srcComponent(), ours.get_seq()) == (1, 1, 200)
    assert ours.get_msgbuf() == bytearray(data)
    assert ours.get_crc() == theirs.get_crc()


def test_a_corrupt_packet_is_dropped():
    data = bytearray(mavlink.MAVLink_mission_request_int_message(255, 190, 5, 0).pack(_mav()))
    data[10] ^= 0x01  # a payload bit: the CRC no longer matches
    assert mavlink_wire.decode_datagram(_mav(), bytes(data)) == []


def test_unknown_flags_and_garbage_are_dropped():
    data = bytearray(mavlink.MAVLink_mission_request_int_message(255, 190, 5, 0).pack(_mav()))
    data[2] = 0x02  # an incompat flag nobody defined
    assert mavlink_wire.decode_datagram(_mav(), bytes(data)) == []
    assert mavlink_wire.decode_datagram(_mav(), b"\x00\x01\x02 not mavlink") == []
    assert mavlink_wire.decode_datagram(_mav(), b"") == []


def test_several_packets_in_one_datagram_are_all_decoded():
    sender = _mav(system=1, component=1)
    a = mavlink.MAVLink_mission_count_message(255, 190, 3, 0)
    b = mavlink.MAVLink_mission_ack_message(255, 190, 4, 0)
    data = a.pack(sender) + b.pack(sender)
    got = mavlink_wire.decode_datagram(_mav(), data)
    assert [m.get_type() for m in got] == ["MISSION_COUNT", "MISSION_ACK"]
    assert got[0].count == 3 and got[1].type == 4


def test_signing_goes_through_pymavlink_both_ways():
    key = bytes(range(32))
    sender = _mav(system=1, component=1)
    sender.signing.secret_key, sender.signing.sign_outgoing = key, True
    sender.signing.timestamp = 10**12
    msg = mavlink.MAVLink_mission_request_int_message(255, 190, 9, 0)
    signed = mavlink_wire.pack(sender, msg)
    assert len(signed) == len(msg.pack(_mav())) + 13 and signed[2] & 0x01

    receiver = _mav()
    receiver.signing.secret_key = key
    receiver.signing.allow_unsigned_callback = lambda mav, msg_id: False
    (got,) = mavlink_wire.decode_datagram(receiver, signed)
    assert got.seq == 9 and got._signed
    unsigned = msg.pack(_mav(system=1, component=1))
    assert mavlink_wire.decode_datagram(receiver, unsigned) == []  # no signature: rejected
    wrong = _mav()
    wrong.signing.secret_key = bytes(32)
    wrong.signing.allow_unsigned_callback = lambda mav, msg_id: False
    assert mavlink_wire.decode_datagram(wrong, signed) == []  # wrong key: rejected
