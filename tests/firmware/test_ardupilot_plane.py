"""mavplan against ArduPlane 4.5.7 SITL: the list operations on a planned scenario.

Two ArduPlanes stand for the two vehicles of ``missions/cmac-2x6-firmware.yaml`` (their
homes, headings, system ids and the parameters derived from the scenario), shared by the
tests of this module; each test leaves them able to take the next upload. Everything is
checked against what the firmware itself says: a download over its second port for what
it holds. (The plan flown with ``--fence --start``, every task and the clearance floor
measured from the firmware's GLOBAL_POSITION_INT, is tests/firmware/test_sitl_firmware_cli.py's
demo on ArduPlane.)
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from groundstation.formats.waypoints import read_waypoints, write_waypoints
from groundstation.link import Link
from groundstation.transfer import upload_mission
from mavproto.items import Command, Frame, MissionItem, MissionType
from mavproto.profiles import get_profile
from planner.load import load_scenario
from sitl_firmware.scenario import scenario_specs
from tests.firmware._cli import held, mavplan, mavplan_process, same_as_stored
from tests.firmware._support import ROOT

pytestmark = [pytest.mark.firmware, pytest.mark.timeout(150)]

SCENARIO = ROOT / "missions" / "cmac-2x6-firmware.yaml"
PLANE = get_profile("ardupilot-plane")


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan")
    result = mavplan("plan", str(SCENARIO), "--out", str(out))
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def planes(ardupilot_firmware, module_firmware_fleet, scenario):
    """The scenario's two ArduPlanes, started in parallel, ready to arm."""
    return module_firmware_fleet(ardupilot_firmware, scenario_specs(scenario, ardupilot_firmware))


@pytest.fixture(autouse=True)
def still_running(module_firmware_fleet):
    """After each test: every firmware process of the module still runs (else say which
    ended and how, rather than leave the next test facing a silent port)."""
    yield
    gone = module_firmware_fleet.exited()
    assert not gone, gone


def plan_index(plan_dir: Path) -> dict:
    return json.loads((plan_dir / "plan.json").read_text())


# -- 1. the plan, uploaded with its fence, started and flown ------------------------------


def test_download_equals_upload_and_rally_points_verify_then_clear_all_empties_them(
    planes, plan_dir, tmp_path
):
    v = planes.vehicles[1]
    sysid = v.spec.sysid
    entry = next(e for e in plan_index(plan_dir)["vehicles"] if e["id"] == v.spec.vehicle)
    sent = plan_dir / entry["file"]
    up = mavplan("upload", str(sent), "--to", f"{v.spec.vehicle}={v.connection}", "--fence")
    assert up.exit_code == 0, up.output

    out = tmp_path / "down.waypoints"
    down = mavplan("download", v.connection, "-o", str(out), "--system-id", str(sysid))
    assert down.exit_code == 0, down.output
    assert same_as_stored(read_waypoints(sent), read_waypoints(out), PLANE) is None
    assert held(v.check_connection, MissionType.FENCE, system_id=sysid)  # the zones

    # rally points: `mavplan upload` sends missions and fences only; the Python API
    # (upload_mission with MissionType.RALLY) uploads and verifies any list
    lat, lon, _ = v.spec.home
    rally = [
        MissionItem(
            seq=i,
            command=Command.NAV_RALLY_POINT,
            frame=Frame.GLOBAL_RELATIVE_ALT,
            x=lat + 0.003 * (i + 1),
            y=lon - 0.002 * i,
            z=80.0 + 10 * i,
            mission_type=MissionType.RALLY,
        )
        for i in range(3)
    ]
    with Link(v.connection) as link:
        report = upload_mission(link, rally, MissionType.RALLY, system_id=sysid)
    assert report.verified and report.items == 3
    rally_file = tmp_path / "rally.waypoints"
    got = mavplan("download", v.connection, "--type", "rally", "-o", str(rally_file))
    assert got.exit_code == 0, got.output
    # a .waypoints file has no mission type: the list's is the one downloaded
    back = [replace(it, mission_type=MissionType.RALLY) for it in read_waypoints(rally_file)]
    assert same_as_stored(rally, back, PLANE, MissionType.RALLY, home=False) is None

    cleared = mavplan("clear", v.connection, "--type", "all", "--system-id", str(sysid))
    assert cleared.exit_code == 0, cleared.output
    mission = held(v.check_connection, system_id=sysid)
    # a cleared ArduPilot mission reads back empty (AP_Mission::clear), or home alone once
    # the firmware writes its home again (AP_Mission::write_home_to_storage)
    assert len(mission) <= 1, mission
    assert all(it.command == Command.NAV_WAYPOINT and it.seq == 0 for it in mission), mission
    assert held(v.check_connection, MissionType.FENCE, system_id=sysid) == []
    assert held(v.check_connection, MissionType.RALLY, system_id=sysid) == []


# -- 7. refused before anything is sent ---------------------------------------------------


def test_an_acceptance_radius_arduplane_cannot_store_is_refused_and_nothing_changes(
    planes, plan_dir, tmp_path
):
    v = planes.vehicles[0]
    sysid = v.spec.sysid
    entry = next(e for e in plan_index(plan_dir)["vehicles"] if e["id"] == v.spec.vehicle)
    items = read_waypoints(plan_dir / entry["file"])
    task = next(it for it in items if it.param2 > 0)  # a task's waypoint: its radius
    bad = [replace(it, param2=300.0) if it.seq == task.seq else it for it in items]
    good = mavplan("upload", str(plan_dir / entry["file"]), "--to", v.connection)
    assert good.exit_code == 0, good.output  # the vehicle holds a mission to keep
    path = tmp_path / f"vehicle-{sysid}.waypoints"
    write_waypoints(path, bad)
    before = held(v.check_connection, system_id=sysid)
    assert len(before) == len(items)
    result = mavplan_process("upload", str(path), "--to", v.connection)
    after = held(v.check_connection, system_id=sysid)
    assert result.returncode == 1, result.stdout + result.stderr
    error = result.stderr.strip().splitlines()
    assert error and error[-1].startswith("Error: "), result.stderr
    text = error[-1]
    assert f"item {task.seq}" in text and "param2" in text, text
    assert "nothing was sent" in result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    # unchanged (but the home, seq 0, which the vehicle itself moves as its altitude
    # estimate settles)
    assert same_as_stored(before, after, PLANE) is None
