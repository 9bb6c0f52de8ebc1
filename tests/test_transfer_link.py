"""The pymavlink transport and the upload orchestration: cancel, busy, shared links, inputs."""

from __future__ import annotations

import hashlib
import json
import socket
import threading
import time

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from groundstation.fence import fence_items
from groundstation.formats.qgc_plan import write_plan
from groundstation.formats.waypoints import write_waypoints
from groundstation.link import Link
from groundstation.protocol.engine import Download
from groundstation.protocol.results import TransferBusy, TransferCancelled
from groundstation.targets import (
    UploadInputError,
    UploadOptions,
    UploadTarget,
    parse_to,
    targets_from_path,
)
from groundstation.transfer import upload_mission
from groundstation.upload import upload_all
from mavproto.items import MissionType
from mavproto.profiles import ARDUPILOT_PLANE
from mavproto.signing import load_signing_key
from sitl_mock.faults import Faults
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import VehicleConfig
from tests.transfer_helpers import file_items

pytestmark = pytest.mark.timeout(30)
ZONE = ((45.76, 126.64), (45.77, 126.64), (45.77, 126.66))


def slow_fleet(n: int = 1, autopilot: str = "ardupilot-plane") -> Fleet:
    """Vehicles whose every datagram is delayed 5 ms: a 300-item upload takes > 1.5 s."""
    config = VehicleConfig(faults=Faults(delay=0.005), autopilot=autopilot)
    return Fleet(n, base_port=None, config=config)


# The cancel tests run against PX4, which stops an upload on the ground station's
# MISSION_ACK(OPERATION_CANCELLED) (MavlinkMissionManager::handle_mission_ack). ArduPilot
# ignores a ground station's MISSION_ACK (GCS_MAVLINK::handle_common_mission_message,
# "not used") and gives the upload up only after its 8 s timeout.


def test_cancel_mid_transfer_tells_the_vehicle_and_ends_at_once():
    with slow_fleet(autopilot="px4") as f, Link(f.connection(1)) as link:
        link.wait_heartbeat(timeout=5)
        errors: list[Exception] = []

        def run():
            try:
                upload_mission(link, file_items(300))
            except Exception as exc:
                errors.append(exc)

        worker = threading.Thread(target=run)
        worker.start()
        assert f.wait_for(lambda fl: fl.vehicle(1).server.uploading(), 30)
        time.sleep(0.2)
        link.cancel(1, "by Ctrl-C")
        worker.join(30)  # bounded generously: the cancel ends it long before 300 items
        assert not worker.is_alive()
        assert isinstance(errors[0], TransferCancelled)
        assert "mission upload cancelled by Ctrl-C at item" in str(errors[0])
        # the vehicle got OPERATION_CANCELLED and stopped waiting for items
        assert f.wait_for(lambda fl: not fl.vehicle(1).server.uploading(), 30)


def test_a_second_operation_on_a_busy_vehicle_is_refused():
    with slow_fleet() as f, Link(f.connection(1)) as link:
        info = link.wait_heartbeat(timeout=5)
        worker = threading.Thread(
            target=lambda: upload_mission(link, file_items(200), verify=False), daemon=True
        )
        worker.start()
        assert f.wait_for(lambda fl: fl.vehicle(1).server.uploading(), 30)
        with pytest.raises(TransferBusy, match=r"mission download refused: a mission upload"):
            link.run(Download(target_system=info.system_id))
        worker.join(10)


class Hub:
    """One UDP endpoint in front of several vehicles: every system id on one link."""

    def __init__(self, ports: list[int]) -> None:
        self.ports = [("127.0.0.1", p) for p in ports]
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.port = self.sock.getsockname()[1]
        self.gcs = None
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            if addr in self.ports:
                if self.gcs:
                    self.sock.sendto(data, self.gcs)
            else:
                self.gcs = addr
                for p in self.ports:
                    self.sock.sendto(data, p)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        self.sock.close()


def test_several_system_ids_on_one_link_upload_in_parallel(tmp_path):
    with Fleet(3, base_port=None) as f:
        hub = Hub(f.ports)
        try:
            plan = tmp_path / "plan"
            plan.mkdir()
            entries = []
            for k in (1, 2, 3):
                write_waypoints(plan / f"vehicle-{k}.waypoints", file_items(20 + k))
                entries.append({"id": str(k), "file": f"vehicle-{k}.waypoints"})
            (plan / "plan.json").write_text(json.dumps({"vehicles": entries}))
            conn = f"udpout:127.0.0.1:{hub.port}"
            targets = targets_from_path(plan, {str(k): conn for k in (1, 2, 3)})
            assert [t.system_id for t in targets] == [1, 2, 3]  # told apart by system id
            outcomes = upload_all(targets, UploadOptions(), show_progress=False)
            assert [o.ok for o in outcomes] == [True] * 3, [o.error for o in outcomes]
            assert [len(f.vehicle(k).items()) for k in (1, 2, 3)] == [22, 23, 24]
        finally:
            hub.close()


def test_plan_dir_with_fence_and_recorded_connections(tmp_path):
    with Fleet(2, base_port=None) as f:
        entries = []
        for k in (1, 2):
            items = file_items(10)
            write_waypoints(tmp_path / f"vehicle-{k}.waypoints", items)
            write_plan(tmp_path / f"vehicle-{k}.plan", items, [ZONE])
            entries.append(
                {"id": str(k), "file": f"vehicle-{k}.waypoints", "connection": f.connection(k)}
            )
        (tmp_path / "plan.json").write_text(json.dumps({"vehicles": entries}))
        res = CliRunner(env={"COLUMNS": "250"}).invoke(main, ["upload", str(tmp_path), "--fence"])
        assert res.exit_code == 0, res.output
        for k in (1, 2):
            assert len(f.vehicle(k).items(MissionType.FENCE)) == 3
            assert [it.command for it in f.vehicle(k).items(MissionType.FENCE)] == [5002] * 3


def test_upload_of_a_plan_file_with_fence_and_start_through_mavsdk(tmp_path):
    path = tmp_path / "one.plan"
    write_plan(path, file_items(8), [ZONE])
    with Fleet(1, base_port=None) as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main,
            [
                "upload",
                str(path),
                "--to",
                f.connection(1),
                "--backend",
                "mavsdk",
                "--fence",
                "--start",
            ],
        )
        assert res.exit_code == 0, res.output
        assert "(MAVSDK)" in res.output
        assert len(f.vehicle(1).items()) == 9
        assert len(f.vehicle(1).items(MissionType.FENCE)) == 3
        kept = ARDUPILOT_PLANE.stored(fence_items([ZONE])[0], MissionType.FENCE)
        assert f.vehicle(1).items(MissionType.FENCE)[0].same_on_wire(kept)
        assert f.wait_for(lambda fl: fl.vehicle(1).flying, 30)


def test_signing_key_from_env_reaches_a_signed_vehicle(tmp_path, monkeypatch):
    key = hashlib.sha256(b"correct horse").digest()
    path = tmp_path / "m.waypoints"
    write_waypoints(path, file_items(5))
    monkeypatch.setenv("MAVPLAN_SIGNING_KEY", "correct horse")
    with Fleet(1, base_port=None, config=VehicleConfig(faults=Faults(signing_key=key))) as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f.connection(1)]
        )
        assert res.exit_code == 0, res.output
        assert len(f.vehicle(1).items()) == 6


def test_load_signing_key_forms(tmp_path, monkeypatch):
    raw = bytes(range(32))
    (tmp_path / "raw.key").write_bytes(raw)
    (tmp_path / "hex.key").write_text(raw.hex() + "\n")
    assert load_signing_key(str(tmp_path / "raw.key")) == raw
    assert load_signing_key(str(tmp_path / "hex.key")) == raw
    assert load_signing_key(raw.hex()) == raw
    assert load_signing_key("secret") == hashlib.sha256(b"secret").digest()
    monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)
    assert load_signing_key(None) is None


def test_upload_inputs_are_checked(tmp_path):
    assert parse_to(["1=udpout:127.0.0.1:14550", "udpin:0.0.0.0:14551"]) == {
        "1": "udpout:127.0.0.1:14550",
        "": "udpin:0.0.0.0:14551",
    }
    write_waypoints(tmp_path / "vehicle-1.waypoints", file_items(3))
    (tmp_path / "plan.json").write_text(
        json.dumps({"vehicles": [{"id": "1", "file": "vehicle-1.waypoints"}]})
    )
    with pytest.raises(UploadInputError, match=r"vehicle 1 has no connection: pass --to 1="):
        targets_from_path(tmp_path, {})
    with pytest.raises(UploadInputError, match=r"--to names vehicle 7"):
        targets_from_path(tmp_path, {"7": "udpout:127.0.0.1:1"})
    with pytest.raises(UploadInputError, match=r"--fence needs vehicle-1.plan"):
        targets_from_path(tmp_path, {"1": "udpout:127.0.0.1:1"}, fence=True)
    with pytest.raises(UploadInputError, match="exactly one --to"):
        targets_from_path(tmp_path / "vehicle-1.waypoints", {})


def test_ctrl_c_cancels_every_vehicle_mid_transfer():
    import _thread

    with slow_fleet(3, autopilot="px4") as f:
        targets = [UploadTarget(str(k), f.connection(k), tuple(file_items(300))) for k in (1, 2, 3)]

        def press_ctrl_c():
            f.wait_for(lambda fl: all(v.server.uploading() for v in fl.vehicles), 30)
            time.sleep(0.1)
            _thread.interrupt_main()

        threading.Thread(target=press_ctrl_c, daemon=True).start()
        outcomes = upload_all(targets, UploadOptions(), show_progress=False)
        assert all("cancelled by Ctrl-C" in (o.error or "") for o in outcomes), outcomes
        # every vehicle was told (OPERATION_CANCELLED) and stopped waiting for items
        assert f.wait_for(lambda fl: not any(v.server.uploading() for v in fl.vehicles), 30)


def test_vehicles_without_tasks_are_not_uploaded(tmp_path):
    write_waypoints(tmp_path / "vehicle-2.waypoints", file_items(3))
    vehicles = [{"id": "1", "file": None}, {"id": "2", "file": "vehicle-2.waypoints"}]
    (tmp_path / "plan.json").write_text(json.dumps({"vehicles": vehicles}))
    targets = targets_from_path(tmp_path, {"2": "udpout:127.0.0.1:1"})
    assert [t.vehicle for t in targets] == ["2"]
    assert len(targets[0].items) == len(file_items(3))

    (tmp_path / "plan.json").write_text(json.dumps({"vehicles": vehicles[:1]}))
    with pytest.raises(UploadInputError, match="nothing to upload, no vehicle has a mission"):
        targets_from_path(tmp_path, {})
