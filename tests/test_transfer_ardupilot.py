"""mavplan's uploader against the ArduPlane simulator over UDP: the cases of issue 10.

The simulator is the vehicle side of the ``ardupilot-plane`` profile
(``MissionItemProtocol``'s state machine, ArduPlane's storage), so each upload
here verifies, or is refused, as it would against ArduPlane.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from groundstation.formats.qgc_plan import write_plan
from groundstation.link import Link
from groundstation.transfer import upload_mission
from mavproto.items import Command, Frame, MissionItem, MissionType
from sitl_mock.faults import Faults
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import VehicleConfig
from tests.transfer_helpers import LossyProxy, file_items

pytestmark = pytest.mark.timeout(90)
ZONE = ((45.76, 126.64), (45.77, 126.64), (45.77, 126.66))


def plane(**faults) -> Fleet:
    config = VehicleConfig(faults=Faults(**faults), autopilot="ardupilot-plane")
    return Fleet(1, base_port=None, config=config)


def with_rtl(n: int) -> list[MissionItem]:
    items = file_items(n)
    return [*items, MissionItem(seq=len(items), command=Command.NAV_RETURN_TO_LAUNCH)]


def test_an_rtl_ended_mission_verifies_although_rtl_comes_back_in_frame_0():
    with plane() as f, Link(f.connection(1)) as link:
        report = upload_mission(link, with_rtl(10), heartbeat_timeout=5)
        held = f.vehicle(1).items()
    assert report.verified and report.profile == "ardupilot-plane"
    assert held[-1].command == Command.NAV_RETURN_TO_LAUNCH and held[-1].frame == Frame.GLOBAL


def test_fence_upload_verifies_although_vertices_come_back_frame_0_z_0(tmp_path):
    path = tmp_path / "one.plan"
    write_plan(path, file_items(6), [ZONE])
    with plane() as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f.connection(1), "--fence"]
        )
        fence = f.vehicle(1).items(MissionType.FENCE)
    assert res.exit_code == 0, res.output
    assert len(fence) == 3 and all(v.frame == 0 and v.autocontinue == 0 for v in fence)


@pytest.mark.parametrize(
    ("loss", "delay", "n"), [(0.10, 0.100, 30), (0.0, 0.300, 10)], ids=["10%+100ms", "300ms"]
)
def test_slow_and_lossy_links_verify_invalid_sequence_taken_in_stride(loss, delay, n):
    with (
        plane() as f,
        LossyProxy(f.port(1), loss=loss, delay=delay, seed=7) as proxy,
        Link(f"udpout:127.0.0.1:{proxy.port}") as link,
    ):
        report = upload_mission(link, with_rtl(n), heartbeat_timeout=10)
    assert report.verified and report.items == n + 2


def test_duplicated_items_make_an_invalid_sequence_storm_that_is_not_fatal():
    with (
        plane() as f,
        LossyProxy(f.port(1), duplicate=0.5, seed=3) as proxy,
        Link(f"udpout:127.0.0.1:{proxy.port}") as link,
    ):
        report = upload_mission(link, file_items(40), heartbeat_timeout=5)
    assert report.verified
    assert report.invalid_sequence > 0  # ArduPilot answered the duplicates, the upload went on


class DropFirstMissionAck:
    """A relay (client dials ``port``, vehicle at ``vehicle_port``) that loses the first
    MISSION_ACK the vehicle sends (MAVLink 2 message id 47) and passes the rest."""

    def __init__(self, vehicle_port: int) -> None:
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.client = None
        self.dropped = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            if addr != self.vehicle:
                self.client = addr
                dest = self.vehicle
            else:
                dest = self.client
                msg_id = int.from_bytes(data[7:10], "little") if data[:1] == b"\xfd" else -1
                if msg_id == 47 and not self.dropped:
                    self.dropped += 1
                    continue
            if dest is not None:
                with contextlib.suppress(OSError):
                    self.sock.sendto(data, dest)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()


def test_a_lost_final_ack_is_settled_by_the_verifying_download():
    with plane() as f:
        relay = DropFirstMissionAck(f.port(1))
        try:
            with Link(f"udpout:127.0.0.1:{relay.port}") as link:
                report = upload_mission(link, file_items(8), heartbeat_timeout=5)
        finally:
            relay.close()
    assert relay.dropped == 1
    assert report.verified
    assert any("final MISSION_ACK was lost" in n and "settled" in n for n in report.notes)


def test_start_sets_the_item_mode_arms_and_the_vehicle_flies(tmp_path):
    path = tmp_path / "m.waypoints"
    from groundstation.formats.waypoints import write_waypoints

    write_waypoints(path, with_rtl(5))
    with plane() as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f.connection(1), "--start"]
        )
        assert res.exit_code == 0, res.output
        assert f.wait_for(lambda fl: fl.vehicle(1).flying, 30)
        assert f.vehicle(1).armed
    assert "start: current item 1" in res.output
    assert "start: mode AUTO" in res.output and "start: armed" in res.output
    assert "start: mission started at item 1" in res.output or "mission running" in res.output


def test_an_upload_refused_before_sending_leaves_the_vehicle_untouched():
    from dataclasses import replace

    from groundstation.protocol.results import ItemRefused

    bad = file_items(5)
    bad[3] = replace(bad[3], param2=300.0)
    with plane() as f, Link(f.connection(1)) as link:
        upload_mission(link, with_rtl(4), heartbeat_timeout=5)
        before = f.vehicle(1).items()
        with pytest.raises(ItemRefused, match=r"item 3: param2 \(acceptance radius, m\) 300"):
            upload_mission(link, bad, heartbeat_timeout=5)
        # nothing was sent: the vehicle (which replaces items as they come) still has the old
        # mission once anything in flight has been read
        time.sleep(0.3)
        assert f.vehicle(1).items() == before
