"""What a firmware vehicle flies, recorded from its own telemetry.

A :class:`FlightRecorder` listens on a vehicle's second MAVLink port (the one the
upload does not use), asks for GLOBAL_POSITION_INT at ``rate_hz`` with
MAV_CMD_SET_MESSAGE_INTERVAL (ArduPilot ``GCS_MAVLINK::handle_command_set_message_interval``,
PX4 ``MavlinkReceiver::handle_message_command_long`` -> ``set_message_interval``;
REQUEST_DATA_STREAM as ArduPilot's fallback, ``GCS_MAVLINK::handle_request_data_stream``)
and keeps, in the firmware's simulated time (``time_boot_ms``): positions,
MISSION_ITEM_REACHED, MISSION_CURRENT, HEARTBEAT (armed, mode) and STATUSTEXT.
"""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from mavproto.mavlink2 import mavutil

MAV_CMD_SET_MESSAGE_INTERVAL = 511
GLOBAL_POSITION_INT = 33
MISSION_CURRENT = 42
ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED
SILENT_S = 3.0  # wall s without a message from the vehicle before the recorder redials


@dataclass
class Recording:
    """One vehicle's flight as its telemetry told it (times in simulated s since boot)."""

    sysid: int
    t: list[float] = field(default_factory=list)
    lat: list[float] = field(default_factory=list)
    lon: list[float] = field(default_factory=list)
    alt: list[float] = field(default_factory=list)  # m above home
    course: list[float] = field(default_factory=list)  # deg, from the velocity
    speed: list[float] = field(default_factory=list)  # m/s over ground
    reached: dict[int, float] = field(default_factory=dict)  # vehicle seq -> t
    current: int = -1
    armed_at: float | None = None
    disarmed_at: float | None = None  # after having been armed (landed, or refused)
    texts: list[tuple[float, str]] = field(default_factory=list)
    now: float = 0.0

    def until(self, t_end: float | None) -> Recording:
        """The recording up to simulated time ``t_end`` (None: all of it)."""
        if t_end is None:
            return self
        k = int(np.searchsorted(np.asarray(self.t), t_end, side="right"))
        return Recording(
            self.sysid,
            self.t[:k],
            self.lat[:k],
            self.lon[:k],
            self.alt[:k],
            self.course[:k],
            self.speed[:k],
            {s: w for s, w in self.reached.items() if w <= t_end},
            self.current,
            self.armed_at,
            self.disarmed_at
            if self.disarmed_at is not None and self.disarmed_at <= t_end
            else None,
            [(w, x) for w, x in self.texts if w <= t_end],
            min(self.now, t_end),
        )

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.asarray(self.t), np.asarray(self.lat), np.asarray(self.lon)


class FlightRecorder:
    """Record one vehicle in a background thread until :meth:`stop`."""

    def __init__(self, connection: str, sysid: int, rate_hz: float = 10.0) -> None:
        self.connection = connection
        self.rate_hz = rate_hz
        self.recording = Recording(sysid)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._conn = mavutil.mavlink_connection(connection, source_system=255, source_component=191)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _request(self) -> None:
        mav, sysid = self._conn.mav, self.recording.sysid
        mav.heartbeat_send(6, 8, 0, 0, 0)
        interval = int(1e6 / self.rate_hz)
        for msg_id in (GLOBAL_POSITION_INT, MISSION_CURRENT):
            mav.command_long_send(
                sysid, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, interval, 0, 0, 0, 0, 0
            )
        # ArduPilot's older way, harmless on PX4: position and extended status streams.
        mav.request_data_stream_send(sysid, 1, 6, int(self.rate_hz), 1)  # MAV_DATA_STREAM_POSITION
        mav.request_data_stream_send(sysid, 1, 2, 2, 1)  # MAV_DATA_STREAM_EXTENDED_STATUS

    def _redial(self) -> None:
        """A new connection on the same port: ArduPilot SITL's TCP port, just left by the
        readiness check, sometimes takes a new client without ever sending to it."""
        with contextlib.suppress(OSError):
            self._conn.close()
        with contextlib.suppress(OSError):
            self._conn = mavutil.mavlink_connection(
                self.connection, source_system=255, source_component=191, autoreconnect=True
            )

    def _run(self) -> None:
        next_request = 0.0
        heard = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now - heard > SILENT_S:  # nothing from the vehicle: dial again
                self._redial()
                heard, next_request = now, 0.0
            if now >= next_request:  # again now and then: a stream request may be lost
                with contextlib.suppress(OSError):
                    self._request()
                next_request = now + 2.0
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.1)
            except OSError:
                msg = None
            if msg is None or msg.get_srcSystem() != self.recording.sysid:
                continue
            heard = time.monotonic()
            with self.lock:
                self._take(msg)

    def _take(self, msg) -> None:
        rec, kind = self.recording, msg.get_type()
        if kind == "GLOBAL_POSITION_INT":
            t = msg.time_boot_ms / 1000.0
            if rec.t and t <= rec.t[-1]:
                return
            rec.now = t
            rec.t.append(t)
            rec.lat.append(msg.lat / 1e7)
            rec.lon.append(msg.lon / 1e7)
            rec.alt.append(msg.relative_alt / 1000.0)
            vn, ve = msg.vx / 100.0, msg.vy / 100.0
            rec.course.append(float(np.degrees(np.arctan2(ve, vn))) % 360.0)
            rec.speed.append(float(np.hypot(vn, ve)))
        elif kind == "MISSION_ITEM_REACHED":
            rec.reached.setdefault(int(msg.seq), rec.now)
        elif kind == "MISSION_CURRENT":
            rec.current = int(msg.seq)
        elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            armed = bool(msg.base_mode & ARMED)
            if armed and rec.armed_at is None:
                rec.armed_at = rec.now
            elif not armed and rec.armed_at is not None and rec.disarmed_at is None:
                rec.disarmed_at = rec.now
        elif kind == "STATUSTEXT":
            rec.texts.append((rec.now, msg.text.rstrip("\0")))

    def snapshot(self) -> Recording:
        """A copy of what is recorded so far."""
        with self.lock:
            r = self.recording
            return Recording(
                r.sysid,
                list(r.t),
                list(r.lat),
                list(r.lon),
                list(r.alt),
                list(r.course),
                list(r.speed),
                dict(r.reached),
                r.current,
                r.armed_at,
                r.disarmed_at,
                list(r.texts),
                r.now,
            )

    def stop(self) -> Recording:
        self._stop.set()
        self._thread.join(2.0)
        with contextlib.suppress(OSError):
            self._conn.close()
        return self.snapshot()


def turn_rate(t: np.ndarray, course_deg: np.ndarray, window_s: float = 1.0) -> np.ndarray:
    """deg/s of the course over ``window_s`` (a central difference over the samples within
    the window, so the 1 cm/s velocity resolution at low speed does not read as turning)."""
    if len(t) < 3:
        return np.zeros(len(t))
    unwrapped = np.degrees(np.unwrap(np.radians(course_deg)))
    lo = np.searchsorted(t, t - window_s / 2)
    hi = np.clip(np.searchsorted(t, t + window_s / 2, side="right") - 1, 0, len(t) - 1)
    dt = t[hi] - t[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(dt > 0, (unwrapped[hi] - unwrapped[lo]) / dt, 0.0)
    return rate
