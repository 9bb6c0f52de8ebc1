"""`--start` step by step, with a fake link: each fallback when a command is never ACKed."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest

from groundstation.link import VehicleInfo
from groundstation.protocol.engine import mavlink
from groundstation.protocol.results import CommandFailed, CommandNotAcked
from groundstation.transfer import TransferReport, start_mission

ARMED = 128


class FakeLink:
    """Answers COMMAND_LONG from a table (None: never ACKed) and acts on messages sent."""

    def __init__(self, answers: dict[int, int | None], *, armed=False, mode=0, obey=True, said=""):
        self.answers = answers
        self.said = said  # what vehicle_said returns (the link collects STATUSTEXT)
        self.said_since: list[float] = []
        self.info = VehicleInfo(1, 1, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1)
        self.base_mode, self.mode, self.current = (ARMED if armed else 0), mode, 0
        self.obey = obey  # whether SET_MODE / MISSION_SET_CURRENT take effect
        self.commands: list[int] = []
        self.sent: list[str] = []

    def wait_heartbeat(self, system_id=None, timeout=10.0):
        return self.info

    def command_long(self, info, command, params=(), timeout=1.5, retries=3):
        self.commands.append(command)
        result = self.answers.get(command, mavlink.MAV_RESULT_ACCEPTED)
        if result is None:
            raise CommandNotAcked(f"no COMMAND_ACK for command {command}")
        if result == mavlink.MAV_RESULT_ACCEPTED:
            if command == mavlink.MAV_CMD_DO_SET_MODE:
                self.mode = int(params[1])
            if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.base_mode |= ARMED
        return result

    def vehicle_said(self, system_id, since, wait=0.5):
        self.said_since.append(since)
        return self.said

    def send(self, msg):
        self.sent.append(msg.get_type())
        if not self.obey:
            return
        if msg.get_type() == "SET_MODE":
            self.mode = msg.custom_mode
        if msg.get_type() == "MISSION_SET_CURRENT":
            self.current = msg.seq

    def latest(self, system_id, kind):
        if kind == "HEARTBEAT":
            return SimpleNamespace(base_mode=self.base_mode, custom_mode=self.mode)
        if kind == "MISSION_CURRENT":
            return SimpleNamespace(seq=self.current)
        return None


REPORT = TransferReport(
    "1", 1, "ArduPilot", 0, 10, "home kept as seq 0 (ardupilot-plane)", True, 0, 0, 0
)


def test_every_command_accepted_takes_four_steps_in_order():
    link = FakeLink({})
    steps = start_mission(link, 1, REPORT)
    assert link.commands == [
        mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
        mavlink.MAV_CMD_DO_SET_MODE,
        mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
        mavlink.MAV_CMD_MISSION_START,
    ]
    assert steps[0].startswith("current item 1 ")  # seq 0 is home on ArduPilot
    assert steps[1].startswith("mode AUTO") and steps[2].startswith("armed")
    assert steps[3].startswith("mission started at item 1")
    assert link.mode == 10  # ArduPlane Mode::Number::AUTO


def test_commands_never_acked_fall_back_to_the_older_messages_and_say_so():
    silent = {
        mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: None,
        mavlink.MAV_CMD_DO_SET_MODE: None,
        mavlink.MAV_CMD_MISSION_START: None,
    }
    link = FakeLink(silent, armed=True)
    said: list[str] = []
    steps = start_mission(link, 1, REPORT, vehicle="7", say=said.append)
    assert link.sent == ["MISSION_SET_CURRENT", "SET_MODE"]
    assert "not acknowledged; sent MISSION_SET_CURRENT, MISSION_CURRENT confirms" in steps[0]
    assert "SET_MODE, HEARTBEAT confirms" in steps[1]
    assert steps[2] == "already armed"
    assert "MAV_CMD_MISSION_START not acknowledged; armed in AUTO" in steps[3]
    assert said[0].startswith("vehicle 7 (sysid 1): current item 1")
    assert mavlink.MAV_CMD_COMPONENT_ARM_DISARM not in link.commands


def test_a_fallback_that_does_not_take_fails_naming_the_step():
    link = FakeLink({mavlink.MAV_CMD_DO_SET_MODE: None}, obey=False)
    with pytest.raises(CommandFailed, match=r"vehicle 1 \(sysid 1\): mode AUTO not taken"):
        start_mission(link, 1, REPORT)


def test_a_refusal_is_an_error_not_a_fallback():
    link = FakeLink({mavlink.MAV_CMD_COMPONENT_ARM_DISARM: mavlink.MAV_RESULT_DENIED})
    with pytest.raises(CommandFailed, match="ARM_DISARM \\(arm\\) refused: MAV_RESULT_DENIED"):
        start_mission(link, 1, REPORT)
    assert mavlink.MAV_CMD_MISSION_START not in link.commands


def test_a_refusal_says_what_the_vehicle_said():
    said = ' (vehicle said: "Arming denied: Resolve system health failures first")'
    link = FakeLink({mavlink.MAV_CMD_COMPONENT_ARM_DISARM: 1}, said=said)
    t0 = time.monotonic()
    with pytest.raises(CommandFailed) as err:
        start_mission(link, 1, REPORT)
    assert str(err.value) == (
        "vehicle 1 (sysid 1): MAV_CMD_COMPONENT_ARM_DISARM (arm) refused: "
        'MAV_RESULT_TEMPORARILY_REJECTED (vehicle said: "Arming denied: Resolve system '
        'health failures first")'
    )
    # the texts asked for are those from just before the arming command on
    assert len(link.said_since) == 1 and t0 - 1.5 < link.said_since[0] <= time.monotonic()


def test_px4_gets_its_main_and_sub_mode():
    link = FakeLink({})
    link.info = VehicleInfo(1, 1, mavlink.MAV_AUTOPILOT_PX4, 1)
    px4 = TransferReport("1", 1, "PX4", 0, 10, "home line dropped (px4)", True, 0, 0, 0)
    steps = start_mission(link, 1, px4)
    assert steps[0].startswith("current item 0 ")
    assert link.mode == 4  # DO_SET_MODE param2: main mode AUTO (param3: sub mode MISSION)
