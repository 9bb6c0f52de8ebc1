"""``mission.end: land`` on the real firmware: ArduPlane flies the tasks and lands at home;
PX4 (fixed wing, default MIS_TKO_LAND_REQ) takes the mission and arms on it.

The firmware directories come from MAVPLAN_ARDUPILOT_DIR / MAVPLAN_PX4_DIR (default
../shared/ardupilot and ../shared/px4 beside the repository); without them these tests skip,
or fail when the environment variable CI is set.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from groundstation.cli import main
from mavproto.mavlink2 import mavutil
from planner.frame import LocalFrame
from planner.load import load_scenario
from sitl_firmware import FirmwareError, FirmwareFleet, find_firmware
from sitl_firmware.scenario import scenario_specs

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "missions" / "cmac-2x6-firmware.yaml"
ARDUPILOT_SPEEDUP = 10
PX4_SPEEDUP = 5


def _firmware(env: str, default: str):
    """The firmware named by ``env`` (or ../shared/``default``): skip without it, fail in CI."""
    given = os.environ.get(env)
    path = Path(given) if given else ROOT.parent / "shared" / default
    why = None
    if not path.exists():
        why = f"no firmware at {path} (set {env})"
    else:
        try:
            return find_firmware(path)
        except FirmwareError as exc:
            why = str(exc)
    if os.environ.get("CI"):
        pytest.fail(why)
    pytest.skip(why)


def _land_scenario(tmp_path: Path) -> Path:
    """cmac-2x6-firmware with one vehicle, its three northern tasks and ``end: land``."""
    doc = yaml.safe_load(SCENARIO.read_text())
    doc["name"] = "cmac-1x3-land"
    doc["mission"]["end"] = "land"
    doc["vehicles"] = doc["vehicles"][:1]
    doc["tasks"] = [t for t in doc["tasks"] if t["id"] in ("t1", "t2", "t3")]
    path = tmp_path / "land.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _plan(tmp_path: Path) -> tuple[Path, Path]:
    scenario = _land_scenario(tmp_path)
    out = tmp_path / "plan"
    res = CliRunner(env={"COLUMNS": "250"}).invoke(main, ["plan", str(scenario), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return scenario, out


def _upload(out: Path, connection: str, fence: bool = True) -> str:
    args = ["upload", str(out), "--to", f"1={connection}", "--start"]
    res = CliRunner(env={"COLUMNS": "250"}).invoke(main, args + (["--fence"] if fence else []))
    assert res.exit_code == 0, res.output
    return res.output


class _Telemetry:
    """What the vehicle says on its second MAVLink port."""

    def __init__(self, connection: str, sysid: int, speak: bool = True) -> None:
        self.conn = mavutil.mavlink_connection(
            connection, source_system=254, source_component=190, autoreconnect=True
        )
        self.sysid = sysid
        self.speak = speak
        self.texts: list[str] = []
        self.reached: set[int] = set()
        self.armed_seen = False
        self.armed = False
        self.rel_alt = math.nan
        self.latlon = (math.nan, math.nan)
        self.landed_state = -1
        self._beat = 0.0

    def poll(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if self.speak and time.monotonic() >= self._beat:  # tcp/udpout: say who we are
                self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)
                self._beat = time.monotonic() + 1.0
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            if msg is None or msg.get_srcSystem() != self.sysid:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                self.armed = bool(msg.base_mode & 128)  # MAV_MODE_FLAG_SAFETY_ARMED
                self.armed_seen |= self.armed
            elif kind == "STATUSTEXT":
                self.texts.append(msg.text.rstrip("\0"))
            elif kind == "MISSION_ITEM_REACHED":
                self.reached.add(int(msg.seq))
            elif kind == "GLOBAL_POSITION_INT":
                self.rel_alt = msg.relative_alt / 1000.0
                self.latlon = (msg.lat * 1e-7, msg.lon * 1e-7)
            elif kind == "EXTENDED_SYS_STATE":
                self.landed_state = int(msg.landed_state)

    def close(self) -> None:
        self.conn.close()


def _mission_items(out: Path) -> list[list[str]]:
    lines = (out / "vehicle-1.waypoints").read_text().splitlines()[1:]
    return [line.split("\t") for line in lines]


@pytest.mark.timeout(200)
def test_arduplane_flies_the_tasks_and_lands_at_home(tmp_path):
    fw = _firmware("MAVPLAN_ARDUPILOT_DIR", "ardupilot")
    if "plane" not in fw.binaries:
        pytest.skip(f"{fw.root} has no arduplane")
    scenario_path, out = _plan(tmp_path)
    rows = _mission_items(out)
    commands = [int(r[3]) for r in rows]
    assert commands[-2:] == [16, 21]  # the approach waypoint, NAV_LAND at home
    assert 189 not in commands  # no DO_LAND_START: ArduPlane would not arm (RTL_AUTOLAND 0)
    task_seqs = {int(r[0]) for r in rows if int(r[3]) == 16 and float(r[5]) > 0}
    land_seq = int(rows[-1][0])
    scenario = load_scenario(scenario_path)
    with FirmwareFleet(fw, scenario_specs(scenario, fw), speedup=ARDUPILOT_SPEEDUP) as fleet:
        v = fleet.vehicles[0]
        _upload(out, v.connection)
        tele = _Telemetry(v.check_connection, v.spec.sysid)
        try:
            deadline = time.monotonic() + 150
            while time.monotonic() < deadline:
                tele.poll(1.0)
                if tele.armed_seen and not tele.armed:
                    break  # Plane::disarm_if_autoland_complete: down and disarmed
            tele.poll(1.0)
        finally:
            tele.close()
    said = " | ".join(tele.texts[-12:])
    assert tele.armed_seen, said
    assert not tele.armed, f"still armed after 150 s: {said}"
    assert task_seqs <= tele.reached, (sorted(task_seqs), sorted(tele.reached), said)
    assert land_seq - 1 in tele.reached, said  # the approach waypoint
    assert any(t.startswith("Landing approach start") for t in tele.texts), said
    assert any(t.startswith("Flare") for t in tele.texts), said
    assert abs(tele.rel_alt) < 5.0, (tele.rel_alt, said)
    home = LocalFrame(scenario.origin.lat, scenario.origin.lon)
    x, y = home.to_local(*tele.latlon)
    # it touches down on the line through home and rolls out along it
    assert math.hypot(float(x), float(y)) < 300.0, (x, y, said)


def _px4_payload_link(instance: int) -> str:
    """A listen-only telemetry link of PX4 instance ``instance``: its onboard payload link sends
    to UDP 14030+N (etc/init.d-posix/px4-rc.mavlink). The vehicle's check_connection cannot
    serve: a PX4 UDP link keeps the first peer that spoke to it (MavlinkReceiver::run,
    set_client_source_initialized), there the ready check's."""
    return f"udpin:127.0.0.1:{14030 + instance}"


@pytest.mark.timeout(150)
def test_px4_fixed_wing_arms_on_the_landing_mission_and_flies_it(tmp_path):
    fw = _firmware("MAVPLAN_PX4_DIR", "px4")
    scenario_path, out = _plan(tmp_path)
    scenario = load_scenario(scenario_path)
    specs = scenario_specs(scenario, fw, frame="airplane")
    with FirmwareFleet(fw, specs, speedup=PX4_SPEEDUP) as fleet:
        v = fleet.vehicles[0]
        tele = _Telemetry(_px4_payload_link(v.instance), v.spec.sysid, speak=False)
        try:
            tele.poll(1.0)
            # (no --fence: PX4 hands fence items back with autocontinue 0, which the PX4
            # profile's fence rule is being taught separately)
            output = _upload(out, v.connection, fence=False)
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not (tele.armed_seen and tele.reached):
                tele.poll(1.0)
        finally:
            tele.close()
    said = " | ".join(tele.texts[-12:])
    assert "armed (MAV_CMD_COMPONENT_ARM_DISARM accepted)" in output, output
    assert not any("Landing waypoint/pattern required" in t for t in tele.texts), said
    assert not any(t.startswith("Mission rejected") for t in tele.texts), said
    assert tele.armed_seen, f"{said}\n{output}"
    assert tele.reached, f"armed but no item reached in 60 s: {said}"
