"""Every injectable fault does what it says, seen from a pymavlink ground station."""

from __future__ import annotations

import hashlib
import itertools
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega

from sitl_mock.faults import Faults, FaultSpecError, parse_nack
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import SimVehicle, VehicleConfig
from tests._sitl_client import Gcs, TransferTimeout, waypoints


def fleet_with(**faults) -> Fleet:
    return Fleet(1, base_port=None, config=VehicleConfig(faults=Faults(**faults)))


def test_loss_forces_retries_but_a_robust_client_finishes():
    items = waypoints(30, step=1e-4)
    with fleet_with(loss=0.05, seed=3) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        assert gcs.upload(items, timeout=60).type == 0
        got = gcs.download(timeout=30)
        link = fleet.vehicle(1).link
        assert link.dropped_in > 0 and link.dropped_out > 0
    assert all(a.same_on_wire(b) for a, b in zip(got, items, strict=True))
    assert len(got) == len(items)


def test_delay_holds_every_answer():
    with fleet_with(delay=0.3) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        gcs.collect(["MISSION_REQUEST"], 0.4)  # drain
        t0 = time.monotonic()
        gcs.m.mav.mission_count_send(1, 1, 2, 0)
        req = gcs.recv("MISSION_REQUEST", 30.0)  # ArduPilot asks with MISSION_REQUEST
        assert req is not None and time.monotonic() - t0 >= 0.28  # never sooner than the delay


def test_duplicate_sends_twice():
    with fleet_with(duplicate=1.0) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        gcs.m.mav.mission_count_send(1, 1, 3, 0)
        requests = [gcs.recv("MISSION_REQUEST", 30.0) for _ in range(2)]
        assert None not in requests
        assert [r.seq for r in requests] == [0, 0]
        assert requests[0].get_seq() == requests[1].get_seq()  # the same packet twice


def test_reorder_swaps_packets_and_upload_still_works():
    items = waypoints(40, step=1e-4)
    with fleet_with(reorder=0.5, seed=1) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        streams = [
            "HEARTBEAT",
            "SYS_STATUS",
            "GLOBAL_POSITION_INT",
            "GPS_RAW_INT",
            "ATTITUDE",
            "VFR_HUD",
        ]
        # read the streams until two arrive out of order (bounded: a busy machine is slow)
        seqs: list[int] = []
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not any(b < a for a, b in itertools.pairwise(seqs)):
            msg = gcs.recv(streams, 1.0)
            if msg is not None:
                seqs.append(msg.get_seq())
        assert any(b < a for a, b in itertools.pairwise(seqs)), seqs
        assert gcs.upload(items, timeout=30).type == 0
    assert len(fleet.vehicle(1).items()) == 40


def test_nack_at_item_k_returns_that_code():
    with fleet_with(nack=parse_nack("NO_SPACE@3")) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        ack = gcs.upload(waypoints(6))
        assert ack.type == 4
        # ArduPilot replaces items in place as they come: the first three are stored
        assert len(fleet.vehicle(1).items()) == 3
        assert any("item 3" in e.text for e in fleet.events())


def test_silent_vehicle_sends_nothing():
    with fleet_with(silent=True) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello(timeout=1.2) is None
        with pytest.raises(TransferTimeout):
            gcs.download(timeout=0.5)


def test_silent_after_n_messages():
    with fleet_with(silent_after=3) as fleet, Gcs(fleet.connection(1)) as gcs:
        for _ in range(3):
            gcs.heartbeat()
        assert fleet.wait_for(lambda f: f.vehicle(1).silent, 30.0)
        while gcs.recv("HEARTBEAT", 0.5) is not None:  # drain what was sent before
            pass
        assert gcs.collect(["HEARTBEAT"], 1.3) == []


def test_reboot_forgets_the_mission():
    with Fleet(1, base_port=None) as fleet, Gcs(fleet.connection(1)) as gcs:
        assert gcs.hello() is not None
        assert gcs.upload(waypoints(5)).type == 0
        fleet.call(lambda v, now: v.reboot(now), 1)
        assert fleet.vehicle(1).items() == []
        assert gcs.download() == []  # re-requested until the reboot downtime is over


def test_reboot_after_t_seconds_on_the_vehicle_clock():
    # Driven by an explicit clock (SimVehicle.poll(now)), not the wall: a busy machine can
    # neither make the reboot come before the mission is stored nor after the test looks.
    events: list = []
    config = VehicleConfig(faults=Faults(reboot_after=0.75, reboot_downtime=0.25))
    vehicle = SimVehicle(1, config, now=100.0, on_event=events.append)
    gcs = ardupilotmega.MAVLink(None, srcSystem=255, srcComponent=190)
    beat = gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs)  # a ground station's HEARTBEAT
    vehicle.receive(beat, ("127.0.0.1", 14550), 100.0)
    vehicle.store(waypoints(5))
    assert vehicle.poll(100.0) != []  # up: heartbeat and status at once
    vehicle.poll(100.74)
    assert len(vehicle.items()) == 5 and not any(e.kind == "rebooted" for e in events)
    assert vehicle.poll(100.75) == []  # rebooting: nothing goes out
    assert [e.t_wall for e in events if e.kind == "rebooted"] == [100.75]
    assert vehicle.items() == []  # the mission is forgotten
    assert vehicle.poll(100.99) == []  # still down
    assert vehicle.poll(101.0) != []  # back after the downtime, heartbeat first
    vehicle.store(waypoints(3))
    vehicle.poll(200.0)
    assert len(vehicle.items()) == 3  # once only


KEY = hashlib.sha256(b"mavplan test key").digest()


def test_signing_rejects_unsigned_and_wrong_key_and_signs_replies():
    with fleet_with(signing_key=KEY) as fleet:
        with Gcs(fleet.connection(1)) as unsigned:
            assert unsigned.hello(timeout=1.0) is None
        with Gcs(fleet.connection(1), signing_key=bytes(32)) as wrong:
            assert wrong.hello(timeout=1.0) is None
        with Gcs(fleet.connection(1), signing_key=KEY) as signed:
            hb = signed.hello()
            assert hb is not None and hb._signed
            # the unsigned heartbeats were read (and refused) before the signed ones
            assert fleet.vehicle(1).items() == [] and fleet.vehicle(1).rejected_unsigned > 0
            assert signed.upload(waypoints(5)).type == 0
    assert len(fleet.vehicle(1).items()) == 5


def test_fault_specs_parse_or_fail_clearly(tmp_path):
    assert parse_nack("4@3") == (4, 3)
    assert parse_nack("mav_mission_denied@0") == (14, 0)
    for bad in ("4", "NOPE@1", "4@x", "0@2"):
        with pytest.raises(FaultSpecError):
            parse_nack(bad)
    with pytest.raises(FaultSpecError, match="probability"):
        Faults(loss=1.5)
