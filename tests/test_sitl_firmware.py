"""sitl_firmware without firmware: what a directory holds, derived parameters, a firmware
that fails to start or never gets ready, and `mavplan sitl --firmware` usage errors."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from planner.load import load_scenario
from sitl_firmware import FirmwareError, FirmwareFleet, find_firmware
from sitl_firmware.detect import ARDUPILOT, PX4
from sitl_firmware.fleet import free_instances
from sitl_firmware.params import (
    TURN_RATE_FRACTION,
    ardupilot_params,
    bank_for_turn_rate,
    px4_params,
)
from sitl_firmware.scenario import count_specs, scenario_specs

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "missions" / "cmac-2x6-firmware.yaml"


def _script(path: Path, body: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)
    return path


def test_an_ardupilot_build_is_told_by_its_executables_and_finds_its_parameter_files(tmp_path):
    _script(tmp_path / "build" / "sitl" / "bin" / "arduplane", "exit 0")
    models = tmp_path / "Tools" / "autotest" / "models"
    models.mkdir(parents=True)
    (models / "plane.parm").write_text("WP_RADIUS 50\n")
    fw = find_firmware(tmp_path / "build" / "sitl")
    assert fw.kind == ARDUPILOT
    assert fw.frames == ("plane",)
    assert fw.defaults["plane"] == (models / "plane.parm").resolve()


def test_a_px4_build_is_told_by_bin_px4_and_its_startup_script(tmp_path):
    _script(tmp_path / "bin" / "px4", "exit 0")
    rcs = tmp_path / "etc" / "init.d-posix" / "rcS"
    rcs.parent.mkdir(parents=True)
    rcs.write_text("")
    fw = find_firmware(tmp_path)
    assert fw.kind == PX4
    assert fw.etc == (tmp_path / "etc").resolve()


def test_a_directory_without_firmware_says_what_was_looked_for(tmp_path):
    (tmp_path / "arduplane").write_text("not executable")
    with pytest.raises(FirmwareError, match=r"no SITL firmware there .*arduplane"):
        find_firmware(tmp_path)
    with pytest.raises(FirmwareError, match="no such directory"):
        find_firmware(tmp_path / "missing")


def test_the_bank_limit_is_that_of_a_level_turn_below_the_planned_rate():
    # w = g tan(phi) / V: 20 m/s at 12 deg/s banks atan(20 * 0.2094 / 9.80665) = 23.1 deg
    assert bank_for_turn_rate(20.0, 12.0) == pytest.approx(23.13, abs=0.01)
    v = load_scenario(SCENARIO).vehicles[0]
    assert (v.speed, v.max_turn_rate) == (13.0, 12.0)
    ap = ardupilot_params(v)  # at sea level the equivalent airspeed is the true one
    assert ap["AIRSPEED_CRUISE"] == 13.0
    assert (ap["NAVL1_PERIOD"], ap["NAVL1_DAMPING"], ap["WP_RADIUS"]) == (15.0, 0.75, 50.0)
    assert ap["AIRSPEED_MIN"] < 13.0 < ap["AIRSPEED_MAX"]
    # the bank of TURN_RATE_FRACTION of the rate: the flown rate, higher at a lower airspeed
    # or a roll overshoot, stays near the plan's
    turn = math.degrees(9.80665 * math.tan(math.radians(ap["ROLL_LIMIT_DEG"])) / 13.0)
    assert turn == pytest.approx(TURN_RATE_FRACTION * 12.0, abs=0.05)
    px = px4_params(v)
    assert px["FW_AIRSPD_TRIM"] == 13.0 and px["NAV_ACC_RAD"] == 50.0
    assert px["FW_R_LIM"] == 35.0  # PX4's FW_R_LIM has a minimum of 35 deg
    # 684 m AMSL (CMAC 584 m + 100 m): ISA density ratio 0.9358, EAS = 0.9674 TAS
    high = ardupilot_params(v, altitude_amsl_m=684.0)
    assert high["AIRSPEED_CRUISE"] == pytest.approx(13.0 * 0.9674, abs=0.01)
    assert px4_params(v, altitude_amsl_m=684.0)["FW_AIRSPD_TRIM"] == high["AIRSPEED_CRUISE"]


def test_scenario_vehicles_start_at_their_start_with_their_heading_and_system_id(tmp_path):
    _script(tmp_path / "arduplane", "exit 0")
    (tmp_path / "plane.parm").write_text("")
    fw = find_firmware(tmp_path)
    scenario = load_scenario(SCENARIO)
    specs = scenario_specs(scenario, fw)
    assert [s.sysid for s in specs] == [1, 2]
    lat, lon = scenario.frame.to_geodetic(*scenario.vehicles[1].position)
    assert specs[1].home == pytest.approx((lat, lon, 584.0))
    assert specs[1].heading == 0.0 and specs[1].frame == "plane"
    assert [s.sysid for s in count_specs(3, fw)] == [1, 2, 3]


def test_a_firmware_that_exits_at_start_is_reported_in_one_line_and_nothing_is_left(tmp_path):
    _script(tmp_path / "arduplane", 'echo "starting"; echo "Failed to open eeprom.bin" >&2; exit 3')
    (tmp_path / "plane.parm").write_text("")
    fw = find_firmware(tmp_path)
    fleet = FirmwareFleet(fw, count_specs(1, fw), speedup=1, ready_timeout=20)
    with pytest.raises(FirmwareError) as info:
        fleet.start()
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("vehicle 1 (ArduPilot instance ")
    assert "exited with code 3 before it was ready: Failed to open eeprom.bin" in message
    assert fleet.vehicles == []


def test_a_firmware_that_never_gets_ready_is_stopped_by_pid(tmp_path):
    _script(tmp_path / "arduplane", "exec sleep 60")
    (tmp_path / "plane.parm").write_text("")
    fw = find_firmware(tmp_path)
    fleet = FirmwareFleet(fw, count_specs(1, fw), speedup=1, ready_timeout=1.0)
    started = []
    fleet.on_status = lambda text: started.append(text)
    with pytest.raises(FirmwareError, match=r"not ready to arm after 1 s: no HEARTBEAT"):
        fleet.start()
    pid = int(started[0].rsplit(" ", 1)[1])
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and _alive(pid):
        time.sleep(0.05)
    assert not _alive(pid)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/stat")
    return status.exists() and status.read_text().split()[2] != "Z"


def test_instances_held_by_one_fleet_are_not_given_to_another():
    first = free_instances(ARDUPILOT, 2)
    try:
        second = free_instances(ARDUPILOT, 1)
        try:
            assert second[0].n not in {lock.n for lock in first}
        finally:
            for lock in second:
                lock.release()
    finally:
        for lock in first:
            lock.release()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--loss", "0.1"], "--loss simulate(s) our autopilot model; not with --firmware"),
        (["--autopilot", "px4"], "--autopilot simulate(s)"),
        (["--vehicles", "2", "--scenario", str(SCENARIO)], "exclude each other"),
    ],
)
def test_simulator_only_options_are_refused_with_firmware(tmp_path, args, message):
    result = CliRunner().invoke(main, ["sitl", "--firmware", str(tmp_path), *args])
    assert result.exit_code == 2
    assert message in result.output


def test_defaults_and_frame_without_firmware_are_usage_errors(tmp_path):
    parm = tmp_path / "x.parm"
    parm.write_text("")
    result = CliRunner().invoke(main, ["sitl", "--defaults", str(parm), "--duration", "0"])
    assert result.exit_code == 2 and "go with --firmware" in result.output


def test_a_directory_without_firmware_is_one_line_and_exit_1(tmp_path):
    result = CliRunner().invoke(main, ["sitl", "--firmware", str(tmp_path)])
    assert result.exit_code == 1
    assert result.output.strip().startswith("Error: --firmware ")
    assert "Traceback" not in result.output


def test_a_turn_rate_the_firmware_cannot_hold_is_named():
    from sitl_firmware.params import bank_limit_unheld

    v = load_scenario(SCENARIO).vehicles[0]
    assert bank_limit_unheld(v, "ardupilot") is None  # ROLL_LIMIT_DEG 13.3 is allowed
    # PX4's FW_R_LIM has a floor of 35 deg: 13.3 deg cannot be set
    assert bank_limit_unheld(v, "px4") == (
        "FW_R_LIM is at least 35 deg, above the 13.3 deg that 12 deg/s at 13 m/s needs"
    )
