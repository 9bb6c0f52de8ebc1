"""What a vehicle said (STATUSTEXT) is shown with its refusals.

The sans-IO part (:class:`StatusTexts`: chunks, severities, the window) with messages
built by hand and the time a number; then over UDP a small vehicle that refuses arming
the way PX4 SITL does (COMMAND_ACK TEMPORARILY_REJECTED, then "Arming denied: ..." in two
chunks 0.2 s later) and an upload the way ArduPilot refuses one (a STATUSTEXT, then an
error MISSION_ACK), through :class:`groundstation.link.Link` and ``start_mission``.
"""

from __future__ import annotations

import socket
import threading
import time

import pytest

from groundstation.link import Link
from groundstation.protocol.engine import mavlink
from groundstation.protocol.results import CommandFailed, TransferRejected
from groundstation.protocol.statustext import StatusTexts, said
from groundstation.transfer import TransferReport, start_mission, upload_mission
from mavproto.items import MissionItem

pytestmark = pytest.mark.timeout(30)

CRITICAL, INFO = mavlink.MAV_SEVERITY_CRITICAL, mavlink.MAV_SEVERITY_INFO
DENIED = "Arming denied: Resolve system health failures first\t"  # PX4's, with its tab


def text(t: str, severity: int = CRITICAL, ident: int = 0, chunk: int = 0):
    return mavlink.MAVLink_statustext_message(severity, t.encode(), ident, chunk)


def chunks(t: str, ident: int, severity: int = CRITICAL) -> list:
    """``t`` as PX4 sends a long text: 50-character chunks, the last one shorter."""
    parts = [t[i : i + 50] for i in range(0, len(t), 50)]
    if len(parts[-1]) == 50:
        parts.append("")
    return [text(p, severity, ident, k) for k, p in enumerate(parts)]


@pytest.mark.parametrize("ident", [7, 0])  # PX4 chunks its text number 0 too
def test_chunks_are_joined_and_the_tab_dropped(ident):
    log = StatusTexts()
    first, second = chunks(DENIED, ident=ident)
    log.receive(first, 1.0)
    assert [t.text for t in log.since(0.0)] == [DENIED[:50]]  # as far as it came
    log.receive(second, 1.01)
    [got] = log.since(0.0)
    assert got.text == "Arming denied: Resolve system health failures first"
    assert got.time == 1.01 and got.severity == CRITICAL


def test_texts_of_id_0_under_50_characters_stand_alone():
    log = StatusTexts()
    log.receive(text("PreArm: Throttle below failsafe"), 1.0)
    log.receive(text("PreArm: Hardware safety switch"), 1.1)
    assert [t.text for t in log.since(0.0)] == [
        "PreArm: Throttle below failsafe",
        "PreArm: Hardware safety switch",
    ]


def test_a_chunk_whose_end_never_comes_is_taken_as_it_is():
    log = StatusTexts()
    log.receive(chunks(DENIED, ident=3)[0], 1.0)
    log.receive(text("next one", ident=3), 1.2)  # chunk 0 of a new text 3: the old one ended
    assert [t.text for t in log.since(0.0)] == [DENIED[:50], "next one"]
    log.receive(chunks(DENIED, ident=4)[0], 2.0)
    [late] = log.since(1.5, now=3.1)  # after CHUNK_TIMEOUT without its end
    assert late.text == DENIED[:50] and late.time == 2.0


def test_info_chatter_is_not_kept_and_the_window_starts_where_asked():
    log = StatusTexts()
    log.receive(text("[logger] ./log/x.ulg", INFO), 1.0)
    log.receive(text("PreArm: Throttle below failsafe"), 2.0)
    log.receive(text("PreArm: Hardware safety switch"), 3.0)
    log.receive(mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3), 3.5)  # ignored
    assert [t.text for t in log.since(0.0)] == [
        "PreArm: Throttle below failsafe",
        "PreArm: Hardware safety switch",
    ]
    assert [t.text for t in log.since(2.5)] == ["PreArm: Hardware safety switch"]


def test_said_names_the_last_distinct_texts_in_order():
    log = StatusTexts()
    for k, t in enumerate(["A", "RTL: unsupported MAV_FRAME", "B", "RTL: unsupported MAV_FRAME"]):
        log.receive(text(t), float(k))
    assert said(log.since(0.0)) == ' (vehicle said: "A"; "B"; "RTL: unsupported MAV_FRAME")'
    assert said(log.since(0.0), limit=1) == ' (vehicle said: "RTL: unsupported MAV_FRAME")'
    assert said([]) == ""


# -- over UDP --------------------------------------------------------------------------


class RefusingVehicle:
    """System 1 on a UDP socket: HEARTBEAT (PX4 fixed wing), refuses arming as PX4 SITL
    does and answers a MISSION_COUNT with a STATUSTEXT and MISSION_ACK NO_SPACE."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.peer = None
        self.later: list[tuple[float, object]] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def send(self, msg) -> None:
        if self.peer is not None:
            self.sock.sendto(msg.pack(self.mav), self.peer)

    def run(self) -> None:
        next_beat = 0.0
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_beat:
                next_beat = now + 0.2
                self.send(mavlink.MAVLink_heartbeat_message(1, 12, 0, 0, 3, 3))
            for due, msg in [x for x in self.later if x[0] <= now]:
                self.later.remove((due, msg))
                self.send(msg)
            try:
                data, self.peer = self.sock.recvfrom(2048)
            except (TimeoutError, OSError):
                continue
            for msg in self.mav.parse_buffer(data) or []:
                self.handle(msg, time.monotonic())

    def handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == "COMMAND_LONG":
            if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.send(mavlink.MAVLink_command_ack_message(msg.command, 1))  # TEMP. REJECTED
                self.later += [(now + 0.2, m) for m in chunks(DENIED, ident=2)]
            else:
                self.send(mavlink.MAVLink_command_ack_message(msg.command, 0))
        elif kind == "MISSION_COUNT":
            self.send(text("Mission storage: no space for 3 items"))
            self.send(mavlink.MAVLink_mission_ack_message(255, 190, 4, msg.mission_type))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        self.sock.close()


def test_a_refused_arming_says_what_the_vehicle_said_after_its_ack():
    vehicle = RefusingVehicle()
    try:
        with Link(f"udpout:127.0.0.1:{vehicle.port}") as link:
            link.wait_heartbeat(1, 5)
            report = TransferReport("1", 1, "PX4", 0, 5, "home line dropped (px4)", True, 0, 0, 0)
            with pytest.raises(CommandFailed) as err:
                start_mission(link, 1, report)
    finally:
        vehicle.close()
    assert str(err.value) == (
        "vehicle 1 (sysid 1): MAV_CMD_COMPONENT_ARM_DISARM (arm) refused: "
        "MAV_RESULT_TEMPORARILY_REJECTED "
        '(vehicle said: "Arming denied: Resolve system health failures first")'
    )


def test_a_rejected_upload_says_what_the_vehicle_said():
    vehicle = RefusingVehicle()
    items = [MissionItem(seq=k, command=16, frame=6, x=-35.36, y=149.16, z=50.0) for k in range(4)]
    try:
        with (
            Link(f"udpout:127.0.0.1:{vehicle.port}") as link,
            pytest.raises(TransferRejected) as err,
        ):
            upload_mission(link, items, system_id=1)
    finally:
        vehicle.close()
    message = str(err.value)
    assert "MAV_MISSION_NO_SPACE" in message
    assert message.endswith('(vehicle said: "Mission storage: no space for 3 items")')
    assert err.value.detail.endswith('(vehicle said: "Mission storage: no space for 3 items")')
