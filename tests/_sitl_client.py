"""A small, independent pymavlink ground station for testing the simulated vehicles.

Deliberately not mavplan's transfer engine: the simulated autopilot is tested
against a client written from the protocol, plus MAVSDK and MAVProxy.
"""

from __future__ import annotations

import time

from pymavlink import mavutil

from groundstation.protocol.engine import item_to_message
from mavproto.items import MissionItem


class TransferTimeout(AssertionError):
    pass


class Gcs:
    """A pymavlink connection to one simulated vehicle, as system 255/190.

    Time bounds are generous (a busy machine is slow, never wrong): each call returns as soon
    as its answer comes, the bound only ends a test that would otherwise hang.
    """

    def __init__(self, connection: str, signing_key: bytes | None = None, target: int = 1):
        self.m = mavutil.mavlink_connection(connection, source_system=255, source_component=190)
        self.target = target
        if signing_key is not None:
            self.m.setup_signing(signing_key, sign_outgoing=True)

    def close(self) -> None:
        self.m.close()

    def __enter__(self) -> Gcs:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def heartbeat(self) -> None:
        self.m.mav.heartbeat_send(6, 8, 0, 0, 0)

    def hello(self, timeout: float = 20.0):
        """Heartbeat until the vehicle's HEARTBEAT arrives; return it (None on timeout)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.heartbeat()
            msg = self.m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3)
            if msg is not None and msg.get_srcSystem() == self.target:
                return msg
        return None

    def recv(self, types, timeout: float):
        return self.m.recv_match(type=types, blocking=True, timeout=timeout)

    def collect(self, types, duration: float) -> list:
        """Every message of these types for ``duration`` seconds."""
        out, deadline = [], time.monotonic() + duration
        while (left := deadline - time.monotonic()) > 0:
            msg = self.m.recv_match(type=types, blocking=True, timeout=left)
            if msg is not None:
                out.append(msg)
        return out

    def collect_until(self, types, done, timeout: float = 30.0) -> list:
        """Messages of these types until ``done(messages)`` holds (or ``timeout`` s pass: the
        caller's asserts then say what is missing). Bounded generously, it waits for an
        outcome, not for a speed: a busy machine makes it slower, never wrong."""
        out, deadline = [], time.monotonic() + timeout
        while not done(out) and (left := deadline - time.monotonic()) > 0:
            msg = self.m.recv_match(type=types, blocking=True, timeout=min(left, 0.5))
            if msg is not None:
                out.append(msg)
        return out

    def send_item(self, it: MissionItem) -> None:
        self.m.mav.send(item_to_message(it, self.target, 1))

    def upload(self, items: list[MissionItem], mission_type: int = 0, timeout: float = 30.0):
        """Upload robustly (resend MISSION_COUNT while unanswered); return the final ACK."""
        deadline = time.monotonic() + timeout
        self.m.mav.mission_count_send(self.target, 1, len(items), mission_type)
        last_sent = None
        while time.monotonic() < deadline:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 0.3)
            if msg is None:
                if last_sent is None:
                    self.m.mav.mission_count_send(self.target, 1, len(items), mission_type)
                continue
            if msg.mission_type != mission_type:
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == 13:
                    continue  # INVALID_SEQUENCE: ArduPilot's answer to a duplicate; not fatal
                return msg
            last_sent = items[msg.seq]
            self.send_item(last_sent)
        raise TransferTimeout(f"upload of {len(items)} items timed out")

    def download(self, mission_type: int = 0, timeout: float = 30.0) -> list[MissionItem]:
        """Download robustly (re-request what does not come) and ACK."""
        deadline = time.monotonic() + timeout
        count = None
        while count is None:
            if time.monotonic() > deadline:
                raise TransferTimeout("no MISSION_COUNT")
            self.m.mav.mission_request_list_send(self.target, 1, mission_type)
            msg = self.recv("MISSION_COUNT", 0.3)
            if msg is not None and msg.mission_type == mission_type:
                count = msg.count
        items: list[MissionItem] = []
        while len(items) < count:
            if time.monotonic() > deadline:
                raise TransferTimeout(f"download stopped at item {len(items)} of {count}")
            self.m.mav.mission_request_int_send(self.target, 1, len(items), mission_type)
            msg = self.recv("MISSION_ITEM_INT", 0.3)
            if msg is not None and msg.seq == len(items) and msg.mission_type == mission_type:
                items.append(MissionItem.from_message(msg))
        self.m.mav.mission_ack_send(self.target, 1, 0, mission_type)
        return items

    def command(self, command: int, *params: float, timeout: float = 20.0):
        p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
        self.m.mav.command_long_send(self.target, 1, command, 0, *p)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.recv("COMMAND_ACK", 0.2)
            if msg is not None and msg.command == command:
                return msg
        return None


def waypoints(n: int, lat: float = -35.363261, lon: float = 149.165230, step: float = 0.002):
    """Home then n-1 waypoints going north-east, 100 m up."""
    home = MissionItem(seq=0, command=16, frame=0, current=1, x=lat, y=lon, z=584.0)
    return [home] + [
        MissionItem(
            seq=i, command=16, frame=3, param2=30.0, x=lat + i * step, y=lon + i * step, z=100.0
        )
        for i in range(1, n)
    ]
