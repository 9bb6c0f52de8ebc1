"""What a firmware vehicle says on its second MAVLink port, recorded in a thread.

ArduPilot's SITL serves SERIAL1 (``FirmwareVehicle.check_connection``) beside the
ground station's SERIAL0, so the tests watch the flight there, from the firmware's own
GLOBAL_POSITION_INT, MISSION_CURRENT and STATUSTEXT, never from mavplan's model.
A TCP serial port takes one client at a time: one recorder per vehicle, closed after.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from mavproto.mavlink2 import mavutil

GLOBAL_POSITION_INT = 33
MISSION_CURRENT = 42
MAV_CMD_SET_MESSAGE_INTERVAL = 511


@dataclass(frozen=True)
class Fix:
    """One GLOBAL_POSITION_INT: the firmware's own position estimate."""

    time_boot_ms: int
    lat: float  # deg
    lon: float  # deg
    relative_alt: float  # m above home
    mission_seq: int  # the MISSION_CURRENT seq last heard before it (-1: none yet)


@dataclass
class Recording:
    fixes: list[Fix] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)
    mission_seq: int = -1
    heard: bool = False


class Recorder:
    """Record ``connection`` (the vehicle ``sysid``) until :meth:`stop`; positions at
    ``rate_hz`` of the firmware's clock (asked with MAV_CMD_SET_MESSAGE_INTERVAL)."""

    def __init__(self, connection: str, sysid: int, rate_hz: float = 10.0) -> None:
        self.connection, self.sysid, self.rate_hz = connection, sysid, rate_hz
        self.data = Recording()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Recorder:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)

    def snapshot(self) -> Recording:
        with self._lock:
            return Recording(
                list(self.data.fixes), list(self.data.texts), self.data.mission_seq, self.data.heard
            )

    def wait_for(self, done: Callable[[Recording], bool], timeout: float) -> bool:
        """Poll the recording until ``done`` holds or ``timeout`` wall s pass."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._error is not None:
                raise RuntimeError(f"telemetry on {self.connection}: {self._error}")
            if done(self.snapshot()):
                return True
            time.sleep(0.1)
        return done(self.snapshot())

    def _run(self) -> None:
        conn = None
        try:
            conn = mavutil.mavlink_connection(
                self.connection, source_system=255, source_component=191, autoreconnect=True
            )
            interval_us = 1e6 / self.rate_hz
            next_ask = 0.0
            while not self._stop.is_set():
                now = time.monotonic()
                if now >= next_ask:  # until the stream flows, and again now and then
                    for msgid in (GLOBAL_POSITION_INT, MISSION_CURRENT):
                        conn.mav.command_long_send(
                            self.sysid,
                            1,
                            MAV_CMD_SET_MESSAGE_INTERVAL,
                            0,
                            msgid,
                            interval_us,
                            0,
                            0,
                            0,
                            0,
                            0,
                        )
                    next_ask = now + (5.0 if self.data.heard else 0.5)
                msg = conn.recv_match(blocking=True, timeout=0.1)
                if msg is None or msg.get_srcSystem() != self.sysid:
                    continue
                self._take(msg)
        except BaseException as exc:  # told by wait_for, not lost in the thread
            self._error = exc
        finally:
            if conn is not None:
                conn.close()

    def _take(self, msg) -> None:
        kind = msg.get_type()
        with self._lock:
            d = self.data
            if kind == "GLOBAL_POSITION_INT":
                d.heard = True
                d.fixes.append(
                    Fix(
                        msg.time_boot_ms,
                        msg.lat / 1e7,
                        msg.lon / 1e7,
                        msg.relative_alt / 1000.0,
                        d.mission_seq,
                    )
                )
            elif kind == "MISSION_CURRENT":
                d.mission_seq = int(msg.seq)
            elif kind == "STATUSTEXT":
                d.texts.append(msg.text.rstrip("\0"))
