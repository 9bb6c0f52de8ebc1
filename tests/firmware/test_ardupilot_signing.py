"""MAVLink 2 signing between mavplan and ArduPlane 4.5.7 SITL, on a vehicle of its own.

mavplan signs with ``--signing-key`` but has no command to give a vehicle its key: the
test sends SETUP_SIGNING with pymavlink, as MAVProxy's ``signing setup`` does. The key
lives in the vehicle's storage, so this vehicle is started for this test alone.
"""

from __future__ import annotations

import time
from dataclasses import replace

import pytest

from groundstation.formats.waypoints import write_waypoints
from mavproto.items import Command, Frame, MissionItem
from mavproto.mavlink2 import mavutil
from mavproto.profiles import get_profile
from mavproto.signing import load_signing_key
from sitl_firmware.scenario import count_specs
from tests.firmware._cli import held, mavplan, same_as_stored, words

pytestmark = [pytest.mark.firmware, pytest.mark.timeout(150)]

PLANE = get_profile("ardupilot-plane")
PASSPHRASE = "mavplan firmware test key"
MAV_CMD_COMPONENT_ARM_DISARM = 400


def setup_signing(connection: str, sysid: int, key: bytes) -> None:
    """Send SETUP_SIGNING (mavplan has no command for it; MAVProxy's ``signing setup``
    does the same): ArduPilot stores the key and signs on every channel at once
    (``GCS_MAVLINK::handle_setup_signing``). An all-zero key turns signing off."""
    conn = mavutil.mavlink_connection(connection, source_system=255, source_component=190)
    try:
        if conn.wait_heartbeat(timeout=10) is None:
            raise AssertionError(f"no HEARTBEAT on {connection}")
        stamp = int((time.time() - 1420070400) * 1e5) if any(key) else 0  # 10 us since 2015
        for _ in range(3):
            conn.mav.setup_signing_send(sysid, 1, key, stamp)
            time.sleep(0.1)
    finally:
        conn.close()


def signed_heartbeat(connection: str, sysid: int, key: bytes) -> bool:
    """Whether the vehicle's HEARTBEAT comes signed with ``key`` (checked by pymavlink)."""
    conn = mavutil.mavlink_connection(connection, source_system=255, source_component=190)
    try:
        conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda *_: False)
        msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        return msg is not None and msg.get_srcSystem() == sysid and bool(msg._signed)
    finally:
        conn.close()


def arm(connection: str, sysid: int, armed: bool) -> None:
    """Arm (or force-disarm) on the ground, confirmed by the HEARTBEAT."""
    conn = mavutil.mavlink_connection(connection, source_system=255, source_component=190)
    try:
        conn.wait_heartbeat(timeout=10)
        force = 0 if armed else 21196  # MAV_CMD_COMPONENT_ARM_DISARM's force-disarm magic
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            conn.mav.command_long_send(
                sysid, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, int(armed), force, 0, 0, 0, 0, 0
            )
            hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
            if hb is not None and bool(hb.base_mode & 128) == armed:
                return
        raise AssertionError(f"vehicle {sysid} not {'armed' if armed else 'disarmed'}")
    finally:
        conn.close()


def test_setup_signing_is_ignored_while_armed_and_taken_when_disarmed(
    ardupilot_firmware, firmware_fleet
):
    v = firmware_fleet(ardupilot_firmware, count_specs(1, ardupilot_firmware)).vehicles[0]
    key = load_signing_key(PASSPHRASE)
    arm(v.connection, v.spec.sysid, True)
    setup_signing(v.check_connection, v.spec.sysid, key)
    assert not signed_heartbeat(v.check_connection, v.spec.sysid, key)  # ignored: armed
    arm(v.connection, v.spec.sysid, False)
    setup_signing(v.check_connection, v.spec.sysid, key)
    assert signed_heartbeat(v.check_connection, v.spec.sysid, key)


def test_signing_with_the_vehicles_key_verifies_and_an_unsigned_upload_is_ignored(
    ardupilot_firmware, firmware_fleet, tmp_path
):
    v = firmware_fleet(ardupilot_firmware, count_specs(1, ardupilot_firmware)).vehicles[0]
    sysid = v.spec.sysid
    key = load_signing_key(PASSPHRASE)
    lat, lon, _ = v.spec.home
    items = [
        MissionItem(0, Command.NAV_WAYPOINT, Frame.GLOBAL, current=1, x=lat, y=lon, z=584.0),
        *(
            MissionItem(k, Command.NAV_WAYPOINT, x=lat + 0.002 * k, y=lon, z=100.0)
            for k in range(1, 6)
        ),
    ]
    path = tmp_path / f"vehicle-{sysid}.waypoints"
    write_waypoints(path, items)
    # SERIAL1 (the vehicle's second port, MAVLink channel 1) is the link under test here:
    # ArduPilot takes unsigned messages on channel 0 (SERIAL0) always, as the trusted
    # port (GCS_Signing.cpp accept_unsigned_callback), and on no other channel.
    port = v.check_connection
    setup_signing(port, sysid, key)
    try:
        assert signed_heartbeat(port, sysid, key), "the firmware does not sign after SETUP_SIGNING"
        signed = mavplan("upload", str(path), "--to", port, "--signing-key", PASSPHRASE)
        assert signed.exit_code == 0, signed.output
        assert "yes" in words(signed)

        other = replace(items[3], x=items[3].x + 0.001)
        write_waypoints(path, [*items[:3], other, *items[4:]])
        unsigned = mavplan("upload", str(path), "--to", port, "--timeout", "0.5")
        assert unsigned.exit_code == 1, unsigned.output
        assert "nothing was uploaded" in words(unsigned), words(unsigned)
        now = held(port, system_id=sysid, signing_key=key)
        assert same_as_stored(items, now, PLANE) is None  # the signed upload's mission
        # channel 0 takes unsigned messages still: the firmware's rule, not a bypass of ours
        assert len(held(v.connection, system_id=sysid)) == len(items)
    finally:
        setup_signing(v.connection, sysid, bytes(32))  # off again, over the trusted channel
    assert not signed_heartbeat(port, sysid, key)
    assert len(held(port, system_id=sysid)) == len(items)
