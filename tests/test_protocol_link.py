"""The link's sans-IO parts: command retries and heartbeat discovery, time a number.

No sockets and no sleeps: messages are built by hand and fed with the time.
"""

from __future__ import annotations

import pytest

from groundstation.protocol.command import CommandLong
from groundstation.protocol.discovery import Discovery, HeartbeatWait, VehicleInfo
from groundstation.protocol.engine import GCS_SYSTEM_ID, mavlink
from groundstation.protocol.results import CommandNotAcked, VehicleNotFound

pytestmark = pytest.mark.timeout(30)

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def stamped(msg, sysid: int, compid: int = 1):
    msg._header = mavlink.MAVLink_header(msg.id, srcSystem=sysid, srcComponent=compid)
    return msg


def ack(command: int, result: int = mavlink.MAV_RESULT_ACCEPTED, sysid: int = 2):
    return stamped(mavlink.MAVLink_command_ack_message(command, result), sysid)


def heartbeat(sysid: int, compid: int = 1, autopilot: int = 3, mav_type: int = 1):
    msg = mavlink.MAVLink_heartbeat_message(mav_type, autopilot, 0, 0, 4, 3)
    return stamped(msg, sysid, compid)


def run_silent(cmd: CommandLong, until: float, step: float = 0.01) -> list[tuple[float, int]]:
    """Poll ``cmd`` with no answer every ``step`` s up to ``until``: (time, confirmation) sent."""
    sent = [(0.0, m.confirmation) for m in cmd.start(0.0)]
    t = 0.0
    while t < until and not cmd.done:
        t = round(t + step, 6)
        sent += [(t, m.confirmation) for m in cmd.poll(t)]
    return sent


# -- COMMAND_LONG ---------------------------------------------------------------------


def test_a_silent_vehicle_gets_retries_plus_one_tries_at_timeout_intervals_then_an_error():
    cmd = CommandLong(2, 1, ARM, (1.0,), timeout=0.5, retries=3)
    sent = run_silent(cmd, until=10.0)
    assert [c for _, c in sent] == [0, 1, 2, 3]  # confirmation counts the resends
    assert [t for t, _ in sent] == pytest.approx([0.0, 0.5, 1.0, 1.5])
    assert cmd.done and cmd.result is None
    with pytest.raises(CommandNotAcked, match=f"no COMMAND_ACK for command {ARM} after 4 tries"):
        cmd.outcome()
    assert cmd.deadline is None and cmd.poll(100.0) == []  # nothing fires after the end


def test_it_gives_up_one_timeout_after_the_last_try_not_before():
    cmd = CommandLong(2, 1, ARM, timeout=1.0, retries=1)
    cmd.start(0.0)
    assert len(cmd.poll(1.0)) == 1  # the one resend
    assert cmd.poll(1.999) == [] and not cmd.done
    assert cmd.poll(2.0) == [] and cmd.done and cmd.error is not None


def test_the_command_carries_its_target_and_params():
    cmd = CommandLong(7, 190, ARM, (1.0, 21196.0), timeout=1.0, retries=0)
    (msg,) = cmd.start(0.0)
    assert (msg.target_system, msg.target_component, msg.command) == (7, 190, ARM)
    assert (msg.param1, msg.param2, msg.param7) == (1.0, 21196.0, 0.0)


def test_an_ack_ends_it_with_the_result_and_stops_the_resends():
    cmd = CommandLong(2, 1, ARM, timeout=0.5, retries=3)
    cmd.start(0.0)
    cmd.poll(0.5)  # one resend
    cmd.receive(ack(ARM, mavlink.MAV_RESULT_TEMPORARILY_REJECTED), 0.6)
    assert cmd.done and cmd.outcome() == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert cmd.poll(5.0) == []


def test_acks_for_another_command_or_from_another_system_are_ignored():
    cmd = CommandLong(2, 1, ARM, timeout=0.5, retries=0)
    cmd.start(0.0)
    cmd.receive(ack(mavlink.MAV_CMD_DO_SET_MODE), 0.1)
    cmd.receive(ack(ARM, sysid=3), 0.2)
    cmd.receive(stamped(mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), 2), 0.3)
    assert not cmd.done
    cmd.receive(ack(ARM), 0.4)
    assert cmd.outcome() == mavlink.MAV_RESULT_ACCEPTED


def test_a_late_ack_after_the_give_up_changes_nothing():
    cmd = CommandLong(2, 1, ARM, timeout=0.5, retries=0)
    run_silent(cmd, until=2.0)
    cmd.receive(ack(ARM), 2.5)
    with pytest.raises(CommandNotAcked):
        cmd.outcome()


@pytest.mark.parametrize(("timeout", "retries"), [(0.0, 1), (1.0, -1)])
def test_nonsense_timing_is_refused(timeout: float, retries: int):
    with pytest.raises(ValueError):
        CommandLong(2, 1, ARM, timeout=timeout, retries=retries)


# -- HEARTBEAT discovery ---------------------------------------------------------------


def test_several_systems_are_discovered_in_the_order_heard_once_each():
    d = Discovery(GCS_SYSTEM_ID)
    assert d.receive(heartbeat(3, autopilot=12)) == VehicleInfo(3, 1, 12, 1)
    assert d.receive(heartbeat(1)) == VehicleInfo(1, 1, 3, 1)
    assert d.receive(heartbeat(3, compid=5)) is None  # already known: its first HEARTBEAT counts
    assert [v.system_id for v in d.vehicles()] == [3, 1]
    assert d.find() == VehicleInfo(3, 1, 12, 1)  # the first heard
    assert d.find(1).is_ardupilot and d.find(3).autopilot_name == "PX4"
    assert d.find(2) is None


def test_a_gcs_a_companion_and_our_own_system_are_not_vehicles():
    d = Discovery(GCS_SYSTEM_ID)
    assert d.receive(heartbeat(9, mav_type=mavlink.MAV_TYPE_GCS)) is None
    assert d.receive(heartbeat(4, mav_type=mavlink.MAV_TYPE_ONBOARD_CONTROLLER)) is None
    assert d.receive(heartbeat(GCS_SYSTEM_ID)) is None
    assert d.vehicles() == []


def test_a_wait_ends_when_its_vehicle_is_heard_and_other_vehicles_do_not_count():
    d = Discovery(GCS_SYSTEM_ID)
    wait = HeartbeatWait(d, 2, timeout=5.0, now=10.0, connection="udpin:x")
    assert wait.poll(10.0) is None
    d.receive(heartbeat(1))
    assert wait.poll(12.0) is None  # system 1 is not the one waited for
    d.receive(heartbeat(2))
    assert wait.poll(14.9) == VehicleInfo(2, 1, 3, 1)


def test_a_wait_for_any_vehicle_takes_the_first_heard():
    d = Discovery(GCS_SYSTEM_ID)
    wait = HeartbeatWait(d, None, timeout=1.0, now=0.0, connection="udpin:x")
    d.receive(heartbeat(5))
    d.receive(heartbeat(4))
    assert wait.poll(0.5).system_id == 5


def test_a_wait_times_out_at_its_deadline_naming_who_answered_instead():
    d = Discovery(GCS_SYSTEM_ID)
    wait = HeartbeatWait(d, 2, timeout=3.0, now=100.0, connection="udpout:h:1")
    d.receive(heartbeat(1, autopilot=12))
    assert wait.poll(102.999) is None
    with pytest.raises(VehicleNotFound) as info:
        wait.poll(103.0)
    text = str(info.value)
    assert text.startswith("no HEARTBEAT from system 2 on udpout:h:1 within 3 s;")
    assert "system 1 (PX4) answered there instead" in text


@pytest.mark.parametrize("signed", [False, True])
def test_a_wait_with_nobody_there_asks_about_the_connection_and_the_key(signed: bool):
    wait = HeartbeatWait(Discovery(255), None, 0.5, 0.0, connection="c", signed=signed)
    with pytest.raises(VehicleNotFound, match=r"any vehicle on c within 0\.5 s") as info:
        wait.poll(0.5)
    assert ("signing key" in str(info.value)) is signed
