"""Third-party ground stations against the simulated fleet: MAVSDK 4 and MAVProxy."""

from __future__ import annotations

import math
import re
import time
from dataclasses import replace

import pytest

from groundstation.formats.waypoints import write_waypoints
from groundstation.mavsdk_backend import items_from_mavsdk
from mavproto.items import MissionItem, MissionType
from mavproto.profiles import ARDUPILOT_PLANE
from sitl_mock.fleet import Fleet
from sitl_mock.peers import MavProxy
from sitl_mock.vehicle import VehicleConfig
from tests._sitl_client import Gcs, waypoints


@pytest.fixture
def fleet():
    with Fleet(2, base_port=None) as f:
        yield f


def test_mavsdk_mission_raw_upload_and_download_round_trip(fleet):
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionItem as RawItem
    from mavsdk.plugins.mission_raw import MissionRaw

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpout://127.0.0.1:{fleet.port(2)}")
    system = sdk.first_autopilot(10.0)
    mission = MissionRaw(system)
    sent = [
        RawItem(
            i,
            0 if i == 0 else 3,
            16,
            int(i == 0),
            1,
            0.0,
            20.0,
            0.0,
            math.nan,
            round((47.397742 + i * 1e-3) * 1e7),
            round((8.545594 - i * 7e-4) * 1e7),
            120.0 + i,
            0,
        )
        for i in range(60)
    ]
    mission.upload_mission(sent)
    stored = fleet.vehicle(2).items()
    assert [(it.seq, it.wire_x, it.wire_y, it.z) for it in stored] == [
        (r.seq, r.x, r.y, r.z) for r in sent
    ]
    got = mission.download_mission()
    # what ArduPlane hands back: seq 0 is home (frame 0, params 0), param4 NaN not stored
    kept = [ARDUPILOT_PLANE.stored(it, MissionType.MISSION) for it in items_from_mavsdk(sent)]
    assert [(r.seq, r.frame, r.command, r.x, r.y, r.z, r.param2, r.param4) for r in got[1:]] == [
        (k.seq, k.frame, k.command, k.wire_x, k.wire_y, k.z, k.param2, k.param4) for k in kept[1:]
    ]
    # seq 0 reads back as the vehicle's own home (AP_Mission::read_cmd_from_storage(0))
    lat, lon, _alt = fleet.vehicle(2).config.home
    assert (got[0].x, got[0].y, got[0].frame) == (round(lat * 1e7), round(lon * 1e7), 0)
    assert got[1].param2 == 20.0
    assert fleet.vehicle(1).items() == []  # the other vehicle was not touched


def test_mavproxy_wp_load_then_read_back_with_pymavlink(fleet, tmp_path):
    items = waypoints(25)
    path = tmp_path / "mission.waypoints"
    write_waypoints(path, items)
    with MavProxy(fleet.port(1), tmp_path, f"wp load {path}") as mavproxy:
        mavproxy.wait_for("MISSION_ACK")
    output = mavproxy.output
    assert "Sent all 25 waypoints" in output, output
    assert "ACCEPTED" in output, output
    with Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        got = gcs.download()
    assert len(got) == len(items)
    for a, sent in zip(got, items, strict=True):
        b = ARDUPILOT_PLANE.stored(sent, MissionType.MISSION)
        # MAVProxy truncates degE7 where we round: one unit (about 1 cm) apart at most.
        assert abs(a.wire_x - b.wire_x) <= 1 and abs(a.wire_y - b.wire_y) <= 1, (a, b)
        assert a.same_on_wire(replace(b, x=a.x, y=a.y)), (a, b)


def test_mavproxy_shows_position_mode_and_mission_progress(tmp_path):
    """Headless MAVProxy loads a mission; armed in AUTO the vehicle flies it and MAVProxy
    reports the mode, each new current waypoint and the position moving."""
    items = waypoints(5, step=0.003)
    path = tmp_path / "mission.waypoints"
    write_waypoints(path, items)
    config = VehicleConfig(speed=50.0, max_turn_rate=20.0, speedup=4.0)
    with Fleet(1, base_port=None, config=config) as fleet:
        commands = f"wp load {path}; repeat add 1 status GLOBAL_POSITION_INT"
        with MavProxy(fleet.port(1), tmp_path, commands) as mavproxy:
            mavproxy.wait_for("MISSION_ACK")
            with Gcs(fleet.connection(1)) as gcs:
                assert gcs.hello() is not None
                assert gcs.command(400, 1).result == 0  # arm
                assert gcs.command(176, 1, 10).result == 0  # DO_SET_MODE AUTO (ArduPlane 10)
            mavproxy.wait_for("Mission complete")
            time.sleep(1.5)  # one more position report
    output = mavproxy.output
    assert "Got MISSION_ACK: TYPE_MISSION: ACCEPTED" in output, output
    assert "ARMED" in output and "Mode AUTO" in output, output
    assert all(f"waypoint {k}" in output for k in range(1, 5)), output
    assert "Mission complete, changing mode to RTL" in output, output
    assert "Mode RTL" in output, output
    lats = [int(m) for m in re.findall(r"GLOBAL_POSITION_INT \{[^}]*lat : (-?\d+)", output)]
    assert len(set(lats)) >= 2 and max(lats) > round(items[0].x * 1e7) + 10_000, lats


def test_mavplan_upload_verifies_against_the_arduplane_simulator_on_a_lossy_slow_link(tmp_path):
    """`mavplan upload` of an RTL-ended mission, 10% loss and 100 ms delay each way: the
    resends draw INVALID_SEQUENCE answers, and the vehicle holds what ArduPlane keeps."""
    from click.testing import CliRunner

    from groundstation.cli import main
    from sitl_mock.faults import Faults

    items = waypoints(12, step=1e-3)
    items.append(MissionItem(seq=12, command=20, frame=3))  # RTL
    path = tmp_path / "vehicle-1.waypoints"
    write_waypoints(path, items)
    config = VehicleConfig(faults=Faults(loss=0.1, delay=0.1, seed=3))
    with Fleet(1, base_port=None, config=config) as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f"1={f.connection(1)}"]
        )
        assert res.exit_code == 0, res.output
        stored = f.vehicle(1).items()
    assert len(stored) == 13
    assert (stored[12].command, stored[12].frame, stored[12].x) == (20, 0, 0.0)
