"""mavplan against ArduPlane 4.5.7 SITL: a planned scenario flown, and the list operations.

Two ArduPlanes stand for the two vehicles of ``missions/cmac-2x6-firmware.yaml`` (their
homes, headings, system ids and the parameters derived from the scenario), shared by the
tests of this module; each test leaves them able to take the next upload. Everything is
checked against what the firmware itself says: its GLOBAL_POSITION_INT and
MISSION_CURRENT on its second port for the flight, a download over that port for what
it holds.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shapely import LineString, Point, Polygon

from groundstation.formats.waypoints import read_waypoints, write_waypoints
from groundstation.link import Link
from groundstation.transfer import upload_mission
from mavproto.items import Command, Frame, MissionItem, MissionType
from mavproto.profiles import get_profile
from planner.load import load_scenario
from sitl_firmware.scenario import scenario_specs
from tests.firmware._cli import held, mavplan, mavplan_process, same_as_stored, words
from tests.firmware._support import ROOT
from tests.firmware._telemetry import Fix, Recorder

pytestmark = [pytest.mark.firmware, pytest.mark.timeout(150)]

SCENARIO = ROOT / "missions" / "cmac-2x6-firmware.yaml"
PLANE = get_profile("ardupilot-plane")
FLIGHT_WALL_S = 420  # a ~50 s flight at x10, on a machine ready to be very busy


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


def local_track(scenario, fixes: list[Fix]) -> LineString:
    """The flown positions in the scenario's frame, metres."""
    x, y = scenario.frame.to_local(
        np.array([f.lat for f in fixes]), np.array([f.lon for f in fixes])
    )
    return LineString(np.column_stack([np.atleast_1d(x), np.atleast_1d(y)]))


@pytest.mark.timeout(FLIGHT_WALL_S + 60)
def test_the_plan_flies_through_every_task_and_keeps_the_clearance_floor(
    planes, plan_dir, scenario, module_firmware_fleet
):
    index = plan_index(plan_dir)
    vehicles = {str(v.spec.vehicle): v for v in planes.vehicles}
    planned = [v for v in index["vehicles"] if v["file"]]
    rtl_seq = {}
    for v in planned:
        items = read_waypoints(plan_dir / v["file"])
        rtl_seq[v["id"]] = next(
            it.seq for it in items if it.command == Command.NAV_RETURN_TO_LAUNCH
        )
    to = [arg for v in planned for arg in ("--to", f"{v['id']}={vehicles[v['id']].connection}")]
    recorders = {
        vid: Recorder(vehicles[vid].check_connection, vehicles[vid].spec.sysid) for vid in rtl_seq
    }
    try:
        for r in recorders.values():
            r.__enter__()
        assert all(r.wait_for(lambda d: d.heard, 20) for r in recorders.values())
        t0 = time.monotonic()
        result = mavplan("upload", str(plan_dir), *to, "--fence", "--start")
        started_ms = {vid: r.snapshot().fixes[-1].time_boot_ms for vid, r in recorders.items()}
        assert result.exit_code == 0, result.output
        text = words(result)
        for vid in rtl_seq:
            assert f"vehicle {vid}: start: mission started at item 1" in text, text
        # the flight is timed by the firmware's own clock (time_boot_ms), so a busy machine
        # slows it down without failing it: each vehicle must reach its final RTL within
        # twice its planned flight time and a minute for the take-off
        for vid, r in recorders.items():
            duration = next(v["flight"]["duration_s"] for v in planned if v["id"] == vid)
            start_ms = started_ms[vid]
            limit_ms = 1000 * (2 * duration + 60)

            def over(d, s=rtl_seq[vid], t0=start_ms, limit=limit_ms) -> bool:
                done = d.mission_seq >= s or d.fixes[-1].time_boot_ms - t0 > limit
                return done or bool(module_firmware_fleet.exited())

            in_time = r.wait_for(over, FLIGHT_WALL_S - (time.monotonic() - t0))
            data = r.snapshot()
            flown_s = (data.fixes[-1].time_boot_ms - start_ms) / 1000
            assert not module_firmware_fleet.exited(), module_firmware_fleet.exited()
            assert in_time, (
                f"the firmware ran too slowly: {flown_s:.0f} simulated s in "
                f"{time.monotonic() - t0:.0f} wall s"
            )
            assert data.mission_seq >= rtl_seq[vid], (
                f"vehicle {vid} did not reach its RTL (item {rtl_seq[vid]}) in {flown_s:.0f} "
                f"simulated s (planned {duration:.0f} s); last said {data.texts[-3:]}"
            )
        wall = time.monotonic() - t0
    finally:
        for r in recorders.values():
            r.stop()
    for v in planned:  # the zones went up as the FENCE, as the firmware holds it
        fence = held(vehicles[v["id"]].check_connection, MissionType.FENCE)
        assert len(fence) == sum(len(z.polygon) for z in scenario.zones), fence
    floor = scenario.safety_distance - scenario.mission.max_deviation
    tasks = {t.id: t for t in scenario.tasks}
    summary = []
    for v in planned:
        vid = v["id"]
        data = recorders[vid].snapshot()
        mission = [f for f in data.fixes if 1 <= f.mission_seq < rtl_seq[vid]]
        assert len(mission) > 100, f"vehicle {vid}: {len(mission)} positions in the mission"
        track = local_track(scenario, mission)
        along = []
        for task in v["flight"]["tasks"]:
            point = Point(tasks[task["id"]].position)
            miss = track.distance(point)
            assert miss <= task["radius_m"], (
                f"vehicle {vid} passed task {task['id']} at {miss:.1f} m "
                f"(acceptance radius {task['radius_m']} m)"
            )
            along.append(track.project(point))
            summary.append(f"{vid}:{task['id']} {miss:.1f} m")
        assert along == sorted(along), f"vehicle {vid} passed its tasks out of order"
        for zone in scenario.zones:
            clearance = Polygon(zone.polygon).distance(track)
            assert clearance >= floor, (
                f"vehicle {vid} came {clearance:.1f} m from zone {zone.id} "
                f"(floor {floor:g} m = safety_distance - max_deviation)"
            )
            summary.append(f"{vid}/{zone.id} {clearance:.1f} m")
        # the firmware's own word: every item up to the RTL reached in turn
        assert f"Mission: {rtl_seq[vid]} RTL" in data.texts, data.texts[-5:]
    print(f"flight: {wall:.1f} s wall; " + ", ".join(summary))


# -- 5. download equals upload; rally points; clear ---------------------------------------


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
