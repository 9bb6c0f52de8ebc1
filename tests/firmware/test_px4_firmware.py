"""mavplan against real PX4 firmware (PX4 SITL, SIH airplane and quad): what PX4 refuses.

- a plan with ``--fence`` uploads and verifies (PX4 hands fence items back in frame 5
  with autocontinue 0: MavlinkMissionManager::send_mission_item);
- PX4 answers MAV_CMD_DO_SET_MISSION_CURRENT with UNSUPPORTED, as our simulator's PX4 does;
- the SIH airplane holds MIS_TKO_LAND_REQ 2 (rc.fw_defaults): ``upload`` warns and
  ``upload --start`` refuses before sending, naming the parameter, its value and the fix;
  armed anyway, PX4 refuses and the error carries PX4's own STATUSTEXT;
- (the flight through every task, measured from PX4's GLOBAL_POSITION_INT, is
  tests/firmware/test_sitl_firmware_cli.py's PX4 demo, which lands as PX4 requires);
- the quad (sihsim_quadx) takes a .plan file and flies it.

PX4's ground-station UDP port answers only the first address that spoke to it
(mavlink_receiver: set_client_source_initialized), so each mavplan run reaches the
vehicle through one relay (sitl_mock.relay.LossyProxy, no loss) whose socket stays the
same; the relay also taps what the vehicle sends (GLOBAL_POSITION_INT, STATUSTEXT).

Firmware from $MAVPLAN_PX4_DIR or ../shared/px4 beside the repository; without it the
module is skipped (with env CI set it fails).
"""

from __future__ import annotations

import contextlib
import os
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from groundstation.cli import main
from groundstation.formats.waypoints import read_waypoints
from groundstation.link import Link
from groundstation.protocol.engine import mavlink
from groundstation.protocol.results import CommandFailed
from groundstation.transfer import download_mission, start_mission, upload_mission
from mavproto import wire
from mavproto.items import MissionType
from planner.load import load_scenario
from sitl_firmware import FirmwareError, FirmwareFleet, VehicleSpec, find_firmware
from sitl_firmware.scenario import scenario_specs
from sitl_mock.fleet import Fleet
from sitl_mock.relay import LossyProxy, mavlink2_msgid
from sitl_mock.vehicle import VehicleConfig

pytestmark = [pytest.mark.firmware, pytest.mark.timeout(240)]

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "missions" / "cmac-2x6-firmware.yaml"
# PX4 drops a mission transfer after 5 simulated s without an item
# (MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT): on a busy machine x5 leaves 1 s of wall time,
# too little (it then ACKs a resent item ACCEPTED); the transfer tests run at x2, the
# flight at x5.
SPEEDUP = 2.0
DENIED = "Arming denied: Resolve system health failures first"  # PX4 Commander's STATUSTEXT


def _unavailable(reason: str):
    if os.environ.get("CI"):
        pytest.fail(f"PX4 firmware: {reason}")
    pytest.skip(f"PX4 firmware: {reason}")


PX4_ROOT = (
    Path(os.environ["MAVPLAN_PX4_DIR"])
    if os.environ.get("MAVPLAN_PX4_DIR")
    else ROOT.parent / "shared" / "px4"
)


@pytest.fixture(scope="module")
def px4_dir():
    """The PX4 SITL firmware ($MAVPLAN_PX4_DIR, else ../shared/px4 beside the repo)."""
    if not PX4_ROOT.exists():
        _unavailable(f"{PX4_ROOT} not found (set MAVPLAN_PX4_DIR)")
    try:
        return find_firmware(PX4_ROOT)
    except FirmwareError as exc:
        _unavailable(str(exc))


@contextlib.contextmanager
def px4(
    firmware, spec: VehicleSpec, speedup: float = SPEEDUP
) -> Iterator[tuple[object, LossyProxy, Tap]]:
    """One PX4 vehicle, ready to arm, behind a relay that taps what it sends."""
    try:
        fleet = FirmwareFleet(firmware, [spec], speedup=speedup).__enter__()
    except FirmwareError as exc:
        _unavailable(str(exc))
    try:
        port = int(fleet.vehicles[0].connection.rsplit(":", 1)[1])
        tap = Tap()
        with LossyProxy(port, drop=tap) as relay:
            # one socket carries both ways: room for PX4's 50 Hz streams on a busy machine
            relay.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
            quiet_streams(relay, port, spec.sysid)
            yield fleet.vehicles[0], relay, tap
    finally:
        fleet.stop()


# The GCS link's 50 Hz streams (px4-rc.mavlink) that no test here reads, x5 in wall time:
# ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, SERVO_OUTPUT_RAW, RC_CHANNELS,
# ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED, OPTICAL_FLOW_RAD. GLOBAL_POSITION_INT 20 Hz.
_UNREAD_STREAMS = (30, 31, 32, 36, 65, 83, 85, 106)


def quiet_streams(relay: LossyProxy, port: int, sysid: int) -> None:
    """MAV_CMD_SET_MESSAGE_INTERVAL from the relay's socket (the link's partner): the
    streams nobody reads off, GLOBAL_POSITION_INT at 20 Hz."""
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    for _ in range(2):
        for msg_id, interval in [(m, -1) for m in _UNREAD_STREAMS] + [(33, 50_000)]:
            cmd = mavlink.MAVLink_command_long_message(
                sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, interval, 0, 0, 0, 0, 0
            )
            relay.sock.sendto(cmd.pack(mav), ("127.0.0.1", port))
        time.sleep(0.2)


class Tap:
    """A relay drop rule that drops nothing and keeps the vehicle's positions and texts."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None)
        self.positions: list[tuple[float, float, float]] = []  # lat, lon deg, relative alt m
        self.texts: list[str] = []
        self.lock = threading.Lock()

    def __call__(self, datagram: bytes, toward_target: bool) -> bool:
        if toward_target or mavlink2_msgid(datagram) not in (33, 253):
            return False  # only GLOBAL_POSITION_INT and STATUSTEXT are decoded
        try:
            msgs = wire.decode_datagram(self.mav, datagram)
        except Exception:
            return False
        with self.lock:
            for m in msgs:
                kind = m.get_type()
                if kind == "GLOBAL_POSITION_INT":
                    self.positions.append((m.lat * 1e-7, m.lon * 1e-7, m.relative_alt * 1e-3))
                elif kind == "STATUSTEXT":
                    self.texts.append(str(m.text))
        return False


def one_vehicle_scenario(tmp_path: Path) -> Path:
    """cmac-2x6-firmware with vehicle 1 alone and its two nearest tasks (a 5 km round),
    ending with an RTL instead of the scenario's landing: the mission PX4 will not arm with
    by default (tests/firmware/test_sitl_firmware_cli.py flies the landing one)."""
    data = yaml.safe_load(SCENARIO.read_text())
    data["name"] = "cmac-1-firmware"
    data["mission"]["end"] = "rtl"
    data["vehicles"] = data["vehicles"][:1]
    data["tasks"] = [t for t in data["tasks"] if t["id"] in ("t5", "t6")]
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def planned(tmp_path_factory) -> tuple[Path, Path]:
    """The one-vehicle scenario and its plan directory."""
    tmp = tmp_path_factory.mktemp("px4plan")
    scenario = one_vehicle_scenario(tmp)
    out = tmp / "plan"
    res = CliRunner().invoke(main, ["plan", str(scenario), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return scenario, out


def upload(relay: LossyProxy, path: Path, *flags: str):
    return CliRunner(env={"COLUMNS": "250"}).invoke(
        main,
        ["upload", str(path), "--to", f"1=udpout:127.0.0.1:{relay.port}", "--timeout", "3", *flags],
    )


def airplane(scenario: Path, firmware, **params: float) -> VehicleSpec:
    """The scenario's vehicle 1 as a SIH airplane with PX4's own airspeeds: the SIH plane
    tops out near 14 m/s, and with the scenario's 20 m/s as FW_AIRSPD_TRIM
    (sitl_firmware.params) it never leaves the first waypoint."""
    spec = scenario_specs(load_scenario(scenario), firmware)[0]
    return VehicleSpec(spec.vehicle, spec.sysid, spec.home, spec.heading, "airplane", params)


def test_fence_verifies_and_a_mission_px4_will_not_arm_with_is_told(px4_dir, planned):
    scenario, plan = planned
    with px4(px4_dir, airplane(scenario, px4_dir)) as (_vehicle, relay, _tap):
        # a plain upload with --fence: both lists verified; PX4's MIS_TKO_LAND_REQ 2 warned of
        res = upload(relay, plan, "--fence")
        assert res.exit_code == 0, res.output
        assert "NO" not in res.output.split("error")[0]
        assert (
            "warning: vehicle 1 (sysid 1): PX4 will refuse to arm with this mission: "
            "MIS_TKO_LAND_REQ is 2 (require a landing)"
        ) in res.output
        # --start: refused before anything is sent, one line with the parameter and the fix
        res = upload(relay, plan, "--fence", "--start")
        assert res.exit_code == 1
        last = res.output.strip().splitlines()[-1]
        assert "MIS_TKO_LAND_REQ is 2 (require a landing)" in last
        assert "`mission.end: land`" in last and "set MIS_TKO_LAND_REQ 0" in last
        assert "nothing was sent" in last and "Traceback" not in res.output

        with Link(f"udpout:127.0.0.1:{relay.port}") as link:
            info = link.wait_heartbeat(1, 10)
            fence, _ = download_mission(link, MissionType.FENCE, system_id=1)
            assert len(fence) == 8 and {(it.frame, it.autocontinue) for it in fence} == {(5, 0)}
            # DO_SET_MISSION_CURRENT: PX4 has no such command (its MISSION_SET_CURRENT works)
            result = link.command_long(info, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (0,))
            assert result == mavlink.MAV_RESULT_UNSUPPORTED
            # arming with the mission anyway: refused, and the error says what PX4 said
            items = read_waypoints(plan / "vehicle-1.waypoints")
            report = upload_mission(link, items, system_id=1)
            with pytest.raises(CommandFailed) as err:
                start_mission(link, 1, report)
    message = str(err.value)
    assert "MAV_CMD_COMPONENT_ARM_DISARM (arm) refused: MAV_RESULT_TEMPORARILY_REJECTED" in message
    # (PX4 may have said other things in that second too, e.g. "RTL: unsupported MAV_FRAME")
    assert "(vehicle said: " in message and f'"{DENIED}"' in message


def test_our_px4_answers_do_set_mission_current_as_the_firmware_does():
    with (
        Fleet(1, base_port=None, config=VehicleConfig(autopilot="px4")) as f,
        Link(f.connection(1)) as link,
    ):
        info = link.wait_heartbeat(1, 10)
        result = link.command_long(info, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (0,))
    assert result == mavlink.MAV_RESULT_UNSUPPORTED  # as PX4 SITL answered above


def test_the_quad_takes_a_plan_file_and_flies_it(px4_dir, planned):
    _scenario, plan = planned
    spec = VehicleSpec("1", 1, (-35.363261, 149.165230, 584.0), 0.0, "quad")
    with px4(px4_dir, spec) as (_vehicle, relay, tap):
        res = upload(relay, plan / "vehicle-1.plan", "--start")
        assert res.exit_code == 0, res.output
        assert "warning" not in res.output  # a quad's MIS_TKO_LAND_REQ is 0
        assert "mission started at item 0 (MAV_CMD_MISSION_START accepted)" in res.output
        deadline = time.monotonic() + 30.0
        climbed = False
        while time.monotonic() < deadline and not climbed:
            time.sleep(0.5)
            with tap.lock:
                climbed = any(p[2] > 20.0 for p in tap.positions)
    assert climbed, "the quad did not climb above 20 m"
