"""One simulated vehicle over UDP: identity, commands, addressing, several vehicles."""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import pytest

from sitl_mock.fleet import Fleet, FleetError
from sitl_mock.vehicle import VehicleConfig
from tests._sitl_client import Gcs, waypoints


def test_ardupilot_and_px4_heartbeats_and_system_ids():
    configs = [VehicleConfig(), VehicleConfig(autopilot="px4")]
    fleet = Fleet(2, base_port=None, config=configs)
    with fleet, Gcs(fleet.connection(1), target=1) as a, Gcs(fleet.connection(2), target=2) as b:
        hb1, hb2 = a.hello(), b.hello()
    assert (hb1.type, hb1.autopilot, hb1.get_srcSystem()) == (1, 3, 1)  # FIXED_WING, APM
    assert (hb2.type, hb2.autopilot, hb2.get_srcSystem()) == (1, 12, 2)  # PX4


def test_autopilot_version_on_request_and_unknown_command_unsupported():
    with Fleet(1, base_port=None) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        assert gcs.command(520, 1).result == 0
        version = gcs.recv("AUTOPILOT_VERSION", 30.0)
        assert version is not None and version.capabilities & 4  # MISSION_INT
        assert gcs.command(512, 148).result == 0  # REQUEST_MESSAGE(AUTOPILOT_VERSION)
        assert gcs.recv("AUTOPILOT_VERSION", 30.0) is not None
        assert gcs.command(183, 1, 1500).result == 3  # DO_SET_SERVO: MAV_RESULT_UNSUPPORTED
        # ArduPlane ACKs MISSION_START even without a mission (mode AUTO, nothing flown)
        assert gcs.command(300).result == 0


def test_answers_whoever_sent_last():
    with Fleet(1, base_port=None) as fleet:
        with Gcs(fleet.connection(1)) as first, Gcs(fleet.connection(1)) as second:
            assert first.hello() is not None
            assert second.hello() is not None
            ack = second.upload(waypoints(4))
            assert ack.type == 0
            assert first.collect("MISSION_ACK", 0.3) == []
        assert len(fleet.vehicle(1).items()) == 4


def test_ten_vehicles_upload_in_parallel():
    with Fleet(10, base_port=None) as fleet:
        results: dict[int, int] = {}

        def run(k: int) -> None:
            with Gcs(fleet.connection(k), target=k) as gcs:
                gcs.hello()
                results[k] = gcs.upload(waypoints(300, step=1e-4), timeout=20).type

        threads = [threading.Thread(target=run, args=(k,)) for k in range(1, 11)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        assert results == {k: 0 for k in range(1, 11)}
        assert all(len(fleet.vehicle(k).items()) == 300 for k in range(1, 11))


def test_port_in_use_is_a_clear_error():
    with Fleet(1, base_port=None) as fleet:
        taken = fleet.port(1)
        with pytest.raises(FleetError, match=f"127.0.0.1:{taken} \\(in use\\)"):
            Fleet(1, base_port=taken).start()


def test_heartbeat_and_telemetry_a_ground_station_relies_on():
    with Fleet(1, base_port=None) as fleet, Gcs(fleet.connection(1)) as gcs:
        hb = gcs.hello()
        assert (hb.type, hb.autopilot, hb.custom_mode) == (1, 3, 0)  # fixed wing, ArduPilot, MANUAL
        assert hb.base_mode & 1 and not hb.base_mode & 128  # custom mode, disarmed
        kinds = ["SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD"]
        wanted = {*kinds, "MISSION_CURRENT"}
        seen = gcs.collect_until(list(wanted), lambda ms: {m.get_type() for m in ms} >= wanted)
        got = {m.get_type(): m for m in seen}
        assert set(got) == set(kinds) | {"MISSION_CURRENT"}
        assert got["GPS_RAW_INT"].fix_type == 3
        assert got["GLOBAL_POSITION_INT"].lat == round(-35.363261 * 1e7)
        current = got["MISSION_CURRENT"]
        assert (current.total, current.mission_state) == (0, 1)  # no mission
        assert gcs.command(512, 242).result == 0  # REQUEST_MESSAGE(HOME_POSITION)
        home = gcs.recv("HOME_POSITION", 30.0)
        assert home is not None and home.altitude == 584000
        assert gcs.command(512, 9999).result == 4  # no such message: FAILED


def test_px4_heartbeat_and_seq0_is_the_first_item():
    px4 = VehicleConfig(autopilot="px4")
    with Fleet(1, base_port=None, config=px4) as fleet, Gcs(fleet.connection(1)) as gcs:
        hb = gcs.hello()
        assert (hb.autopilot, hb.custom_mode >> 16 & 0xFF) == (12, 4)  # PX4, AUTO main mode
        items = [replace(it, seq=i - 1, param2=0.0) for i, it in enumerate(waypoints(3))][1:]
        assert gcs.upload(items).type == 0
        # PX4 SITL answers DO_SET_MISSION_CURRENT with MAV_RESULT_UNSUPPORTED
        assert gcs.command(224, 1).result == 3
        gcs.collect("MISSION_CURRENT", 0.1)
        current = gcs.recv("MISSION_CURRENT", 30.0)
        assert current is not None and current.total == 2  # no home in PX4's count


def test_parameters_list_read_and_set():
    with Fleet(1, base_port=None) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        gcs.m.mav.param_request_list_send(1, 1)
        listed = gcs.collect_until("PARAM_VALUE", lambda ms: ms and len(ms) >= ms[0].param_count)
        values = {m.param_id: m for m in listed}
        assert {"NAVL1_PERIOD", "NAVL1_DAMPING", "WP_RADIUS"} <= set(values)
        assert values["NAVL1_PERIOD"].param_value == 20.0
        assert values["NAVL1_DAMPING"].param_value == 0.75
        assert len(values) == values["WP_RADIUS"].param_count
        gcs.m.mav.param_set_send(1, 1, b"NAVL1_PERIOD", 17.0, 9)
        echo = gcs.recv("PARAM_VALUE", 30.0)
        assert (echo.param_id, echo.param_value) == ("NAVL1_PERIOD", 17.0)
        gcs.m.mav.param_request_read_send(1, 1, b"NAVL1_PERIOD", -1)
        assert gcs.recv("PARAM_VALUE", 30.0).param_value == 17.0
        gcs.m.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, 9)
        assert gcs.collect("PARAM_VALUE", 0.5) == []  # unknown names are ignored
        assert fleet.vehicle(1).params["NAVL1_PERIOD"].value == 17.0


def test_auto_flies_only_when_armed_and_modes_are_acked():
    config = VehicleConfig(speed=50.0, max_turn_rate=20.0, speedup=5.0)
    with Fleet(1, base_port=None, config=config) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        assert gcs.upload(waypoints(4)).type == 0
        assert gcs.command(176, 1, 10).result == 0  # DO_SET_MODE AUTO, disarmed
        time.sleep(0.5)
        assert not fleet.vehicle(1).flying  # AUTO but not armed: on the ground
        hb = gcs.recv("HEARTBEAT", 30.0)
        assert hb.custom_mode == 10 and not hb.base_mode & 128
        assert gcs.command(176, 0, 10).result == 2  # no CUSTOM_MODE flag: DENIED
        assert gcs.command(176, 1, 77).result == 4  # no such mode: FAILED
        assert gcs.command(224, 2).result == 0  # DO_SET_MISSION_CURRENT 2
        # beyond the mission: DENIED, as ArduPlane 4.5.7 (tests/firmware/test_differential.py)
        assert gcs.command(224, 9).result == 2
        assert gcs.command(400, 1).result == 0  # arm: takes off in AUTO
        assert fleet.wait_for(lambda f: f.vehicle(1).flying, 30)
        assert gcs.command(400, 0).result == 4  # disarm in flight refused
        reached = gcs.recv("MISSION_ITEM_REACHED", 20.0)
        assert reached is not None and reached.seq == 2  # started at the current item
        beats = gcs.collect_until("HEARTBEAT", lambda ms: ms and ms[-1].base_mode & 128)
        armed = [m for m in beats if m.base_mode & 128]
        assert armed and armed[-1].system_status == 4  # ACTIVE
        gcs.m.mav.set_mode_send(1, 1, 11)  # SET_MODE RTL: ArduPilot ACKs command 11
        ack = gcs.recv("COMMAND_ACK", 30.0)
        assert (ack.command, ack.result) == (11, 0)
        assert fleet.vehicle(1).mode == "rtl"


def test_mission_set_current_is_answered_with_that_seq():
    with Fleet(1, base_port=None) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        assert gcs.upload(waypoints(5)).type == 0
        gcs.collect("MISSION_CURRENT", 0.2)
        gcs.m.mav.mission_set_current_send(1, 1, 3)
        current = gcs.recv("MISSION_CURRENT", 30.0)
        assert current.seq == 3 and current.total == 4  # total excludes home


def test_scenario_gives_each_vehicle_its_start_speed_turn_rate_and_system_id(tmp_path):
    from sitl_mock.cli import scenario_configs

    path = tmp_path / "s.yaml"
    path.write_text(
        "name: t\norigin: {lat: 45.75, lon: 126.63, alt: 150}\nframe: local\n"
        "safety_distance: 100\nmission: {altitude: 100, max_deviation: 10}\n"
        "vehicles:\n"
        "  - {id: 1, position: [0, 0], heading: 90, speed: 22, max_turn_rate: 12}\n"
        "  - {id: 2, position: [1000, 0], speed: 30, max_turn_rate: 8, system_id: 7}\n"
        "tasks:\n  - {id: 1, position: [500, 500], score: 10}\n"
    )
    configs = scenario_configs(str(path), VehicleConfig())
    assert [(c.speed, c.max_turn_rate, c.sysid, c.heading) for c in configs] == [
        (22.0, 12.0, 1, 90.0),
        (30.0, 8.0, 7, None),
    ]
    assert configs[0].home == pytest.approx((45.75, 126.63, 150.0))
    assert configs[1].home[1] > 126.63 + 0.01  # 1 km east
    with Fleet(2, base_port=None, config=configs) as fleet, Gcs(fleet.connection(2), target=7) as g:
        assert g.hello() is not None  # the scenario's system id answers


def test_protocol_timers_run_on_simulated_time_as_the_firmware_s():
    """At --speedup 10 ArduPlane SITL re-requests every 0.1 s and gives up after 0.8 s wall
    (its AP_HAL::millis() is simulated time); so does the simulator (issue 19: MAVSDK
    over a lossy link fails with INVALID_SEQUENCE on both at x10, TIMEOUT on both at x1)."""
    config = VehicleConfig(speedup=10.0)
    with Fleet(1, base_port=None, config=config) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        gcs.m.mav.mission_count_send(1, 1, 3, 0)
        got = gcs.collect_until(
            ["MISSION_REQUEST", "MISSION_ACK"],
            lambda ms: any(m.get_type() == "MISSION_ACK" for m in ms),
            5.0,
        )
    requests = [m for m in got if m.get_type() == "MISSION_REQUEST"]
    assert len(requests) >= 4 and all(m.seq == 0 for m in requests)
    assert got[-1].get_type() == "MISSION_ACK" and got[-1].type == 15  # OPERATION_CANCELLED
