"""Wait until a firmware vehicle is ready to arm, over its own MAVLink port.

Ready means: its HEARTBEAT (from the system id asked for), a 3D GPS fix
(GPS_RAW_INT fix_type >= 3), a position (GLOBAL_POSITION_INT), and the pre-arm
checks passing, which both autopilots report as the MAV_SYS_STATUS_PREARM_CHECK
bit of SYS_STATUS ``onboard_control_sensors_health`` (ArduPilot:
``GCS_MAVLINK::update_sensor_status_flags`` from ``AP_Arming::get_last_prearm_checks_result``;
PX4: ``MavlinkStreamSysStatus`` from the health report's ``can_arm``). The last
STATUSTEXT is kept so a vehicle that never gets ready can say why.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass

from mavproto.mavlink2 import mavutil

PREARM_CHECK = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
ARDUPILOTMEGA = 3  # MAV_AUTOPILOT_ARDUPILOTMEGA


@dataclass
class Readiness:
    heartbeat: bool = False
    gps_fix: int = 0
    position: bool = False
    prearm: bool = False
    last_text: str = ""
    autopilot: int = -1
    vehicle_type: int = -1

    @property
    def ready(self) -> bool:
        return self.heartbeat and self.gps_fix >= 3 and self.position and self.prearm

    def missing(self) -> str:
        """What is still missing, in words."""
        if not self.heartbeat:
            return "no HEARTBEAT"
        parts = []
        if self.gps_fix < 3:
            parts.append(f"GPS fix {self.gps_fix} (needs 3D)")
        if not self.position:
            parts.append("no position")
        if not self.prearm:
            parts.append("pre-arm checks failing")
        said = f"; last said {self.last_text!r}" if self.last_text else ""
        return ", ".join(parts) + said


def wait_ready(
    connection: str,
    sysid: int,
    timeout: float,
    alive=lambda: True,
) -> Readiness:
    """Poll ``connection`` until the vehicle ``sysid`` is ready, ``timeout`` (wall s) passes
    or ``alive()`` turns false; the state reached either way. The connection is closed
    after (ArduPilot's TCP serial ports take one client at a time)."""
    state = Readiness()
    deadline = time.monotonic() + timeout
    conn = None
    try:
        while time.monotonic() < deadline and alive() and not state.ready:
            if conn is None:
                if not _listening(connection):
                    time.sleep(0.2)
                    continue
                try:
                    conn = mavutil.mavlink_connection(
                        connection, source_system=255, source_component=190, autoreconnect=True
                    )
                except OSError:  # the TCP port is not listening yet
                    time.sleep(0.2)
                    continue
                next_beat = 0.0
            now = time.monotonic()
            if now >= next_beat:  # udpout: the vehicle hears of us only once we speak
                conn.mav.heartbeat_send(6, 8, 0, 0, 0)
                if state.autopilot == ARDUPILOTMEGA:
                    # ArduCopter streams nothing but HEARTBEAT on a port whose SRn_ rates are
                    # 0 (its defaults): ask for every stream at 4 Hz
                    # (GCS_MAVLINK::handle_request_data_stream, MAV_DATA_STREAM_ALL)
                    conn.mav.request_data_stream_send(sysid, 1, 0, 4, 1)
                next_beat = now + 1.0
            msg = conn.recv_match(blocking=True, timeout=0.2)
            if msg is None or msg.get_srcSystem() != sysid:
                continue
            _take(state, msg)
    finally:
        if conn is not None:
            conn.close()
    return state


def _listening(connection: str) -> bool:
    """Whether a ``tcp:HOST:PORT`` connection's port accepts (pymavlink would print and
    retry otherwise); other connections are always tried."""
    if not connection.startswith("tcp:"):
        return True
    host, port = connection[4:].rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=0.5):
            return True
    except OSError:
        return False


def _take(state: Readiness, msg) -> None:
    kind = msg.get_type()
    if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
        state.heartbeat = True
        state.autopilot, state.vehicle_type = msg.autopilot, msg.type
    elif kind == "GPS_RAW_INT":
        state.gps_fix = max(state.gps_fix, msg.fix_type)
    elif kind == "GLOBAL_POSITION_INT":
        state.position = True
    elif kind == "SYS_STATUS":
        state.prearm = bool(msg.onboard_control_sensors_health & PREARM_CHECK)
    elif kind == "STATUSTEXT":
        state.last_text = msg.text.rstrip("\0")
