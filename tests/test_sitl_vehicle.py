"""One simulated vehicle over UDP: identity, commands, addressing, several vehicles."""

from __future__ import annotations

import threading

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
        version = gcs.recv("AUTOPILOT_VERSION", 2.0)
        assert version is not None and version.capabilities & 4  # MISSION_INT
        assert gcs.command(512, 148).result == 0  # REQUEST_MESSAGE(AUTOPILOT_VERSION)
        assert gcs.recv("AUTOPILOT_VERSION", 2.0) is not None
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
