"""One simulated autopilot: heartbeat, commands, the mission server, flight, faults.

A :class:`SimVehicle` has no socket either: :meth:`SimVehicle.receive` takes a
datagram, the address it came from and the time; :meth:`SimVehicle.poll`
takes the time and returns the datagrams to send to :attr:`SimVehicle.peer`
(whoever sent the last valid message). :mod:`sitl_mock.fleet` does the UDP.

It behaves like ArduPilot (ArduPlane) by default and like PX4 when asked:

======================  ===========================  ============================
                        ``autopilot="ardupilot"``    ``autopilot="px4"``
======================  ===========================  ============================
HEARTBEAT               FIXED_WING, ARDUPILOTMEGA    FIXED_WING, PX4
mission seq 0           home (flight starts there)   the first item flown
end of mission          RTL, then circle home        circle the last item
======================  ===========================  ============================
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavproto import wire as mavlink_wire
from mavproto.items import Command, MissionItem, MissionType
from planner.errors import MavplanError
from planner.flight import NAV_DT, Guidance
from planner.frame import LocalFrame
from sitl_mock.faults import Faults, FaultyLink
from sitl_mock.flight import Flight, Reached, Target, Track, Zone
from sitl_mock.mission_server import MissionServer, ServerConfig

Address = tuple[str, int]

# ArduPlane custom modes; PX4 packs main mode << 16 | sub mode << 24.
PLANE_MANUAL, PLANE_AUTO, PLANE_RTL, PLANE_LOITER = 0, 10, 11, 12
PX4_AUTO = 4
PX4_SUB_LOITER, PX4_SUB_MISSION, PX4_SUB_RTL = 3, 4, 5

# MAVLink 2 signing timestamps count 10 us units since 2015-01-01 00:00:00 UTC.
_SIGNING_EPOCH = 1420070400

_CMD_REQUEST_MESSAGE = 512
_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
_CMD_SET_MESSAGE_INTERVAL = 511
_CMD_MISSION_START = 300
_CMD_DO_SET_MISSION_CURRENT = 224
_CMD_DO_SET_MODE = 176
_CMD_ARM_DISARM = 400
_CMD_RTL = 20
_CMD_REBOOT = 246


class SitlConfigError(MavplanError):
    """A simulated vehicle cannot be configured this way."""


@dataclass(frozen=True)
class VehicleConfig:
    """Everything that distinguishes one simulated vehicle. Defaults: an ArduPlane at CMAC."""

    autopilot: str = "ardupilot"  # ardupilot | px4
    speed: float = 200.0  # m/s
    max_turn_rate: float = 6.0  # deg/s
    home: tuple[float, float, float] = (-35.363261, 149.165230, 584.0)  # lat, lon, alt AMSL
    heading: float | None = None  # deg compass at start; None: toward the first item
    acceptance_radius: float = 90.0  # m, for items whose param2 is 0 (ArduPlane WP_RADIUS)
    capacity: int = 20000  # items per mission type
    legacy_requests: bool = False  # request items with MISSION_REQUEST
    speedup: float = 1.0  # simulated seconds per wall-clock second
    sim_dt: float = NAV_DT  # s of simulated time per step (the planner's flight check too)
    position_rate: float = 4.0  # Hz (wall clock) of GLOBAL_POSITION_INT
    guidance: Guidance = field(default_factory=Guidance)  # NAVL1_PERIOD, NAVL1_DAMPING
    faults: Faults = field(default_factory=Faults)

    def __post_init__(self) -> None:
        if self.autopilot not in ("ardupilot", "px4"):
            raise SitlConfigError(f"autopilot must be ardupilot or px4, got {self.autopilot!r}")
        for name in ("speed", "max_turn_rate", "speedup", "sim_dt", "position_rate"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise SitlConfigError(f"simulated vehicle {name} must be > 0, got {value}")
        if self.capacity < 0:
            raise SitlConfigError(f"simulated vehicle capacity must be >= 0, got {self.capacity}")


@dataclass(frozen=True)
class VehicleEvent:
    """One line worth showing an operator."""

    sysid: int
    kind: str  # received, cleared, started, reached, breach, finished, rebooted, ...
    text: str
    t_wall: float = 0.0

    def __str__(self) -> str:
        return f"vehicle {self.sysid}: {self.text}"


class SimVehicle:
    """One simulated autopilot (system id ``sysid``, component 1)."""

    def __init__(
        self,
        sysid: int,
        config: VehicleConfig | None = None,
        *,
        now: float | None = None,
        on_event: Callable[[VehicleEvent], None] | None = None,
    ) -> None:
        self.sysid = sysid
        self.config = config or VehicleConfig()
        self.on_event = on_event
        now = time.monotonic() if now is None else now
        self._created = now
        self.server = MissionServer(
            ServerConfig(
                capacity=self.config.capacity,
                legacy_requests=self.config.legacy_requests,
                nack=self.config.faults.nack,
            ),
            on_stored=self._on_stored,
        )
        self.link = FaultyLink(self.config.faults, sysid)
        self.peer: Address | None = None
        self.flight: Flight | None = None
        self.frame: LocalFrame | None = None
        self.rejected_unsigned = 0
        self.received_messages = 0
        self._silent = self.config.faults.silent
        self._reboot_pending = self.config.faults.reboot_after is not None
        self._boot(now)

    # -- Python API ------------------------------------------------------------

    @property
    def is_px4(self) -> bool:
        return self.config.autopilot == "px4"

    def items(self, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
        """What the vehicle has stored for one mission type."""
        return self.server.items(mission_type)

    def store(self, items: list[MissionItem], mission_type: int = MissionType.MISSION) -> None:
        """Put a list on the vehicle directly, as if uploaded (for tests and demos)."""
        self.server.stores[mission_type] = [
            replace(it, seq=i, mission_type=mission_type) for i, it in enumerate(items)
        ]
        self._on_stored(mission_type)

    @property
    def track(self) -> Track | None:
        """The flown track of the current (or last) flight, local metres around home."""
        return None if self.flight is None else self.flight.track

    @property
    def reached(self) -> list[Reached]:
        return [] if self.flight is None else list(self.flight.reached)

    @property
    def finished(self) -> bool:
        return self.flight is not None and self.flight.finished

    @property
    def flying(self) -> bool:
        return self.flight is not None

    @property
    def silent(self) -> bool:
        return self._silent

    def set_silent(self, silent: bool = True) -> None:
        """Stop (or resume) answering anything, heartbeats included."""
        self._silent = silent

    def track_geodetic(self):
        """(lat, lon) arrays of the flown track, degrees."""
        track = self.track
        if track is None or self.frame is None:
            return None
        return self.frame.to_geodetic(track.x, track.y)

    def start_mission(self, now: float, first_seq: int | None = None) -> bool:
        """Take off on the stored mission (as MISSION_START does); False if there is none."""
        targets, start, home_ll = self._targets()
        if not targets:
            return False
        self.frame = LocalFrame(home_ll[0], home_ll[1])
        self._home_ll = home_ll
        heading = self.config.heading
        if heading is None:
            first = next((t for t in targets if t.has_position), None)
            heading = (
                math.degrees(math.atan2(first.x - start[0], first.y - start[1]))
                if first is not None
                else 0.0
            )
        self.flight = Flight(
            targets,
            start=start,
            heading=heading,
            speed=self.config.speed,
            max_turn_rate=self.config.max_turn_rate,
            home=start,
            default_radius=self.config.acceptance_radius,
            zones=self._zones(),
            end_action="loiter" if self.is_px4 else "rtl",
            guidance=self.config.guidance,
        )
        if first_seq is not None and first_seq != targets[0].seq:
            self.flight.set_current(first_seq)
        self._sim_wall = now
        self._sim_debt = 0.0
        self._mode = "auto"
        self._emit(
            "started",
            f"mission started: {len(targets)} items, {self.config.speed:g} m/s, "
            f"max turn rate {self.config.max_turn_rate:g} deg/s",
            now,
        )
        return True

    def reboot(self, now: float) -> None:
        """Restart: every stored list is forgotten, the flight ends, quiet for a moment."""
        self.server.reset()
        self.server.drain_events()
        self.link.clear()
        self.flight = None
        self._down_until = now + self.config.faults.reboot_downtime
        self._emit("rebooted", "rebooted: mission, fence and rally forgotten", now)
        self._boot(now)

    # -- I/O ---------------------------------------------------------------------

    def receive(self, data: bytes, addr: Address, now: float) -> None:
        """One datagram from ``addr``."""
        self._now = now
        if self._silent or now < self._down_until:
            return
        if not self.link.accept_incoming():
            return
        for msg in self._parse(data):
            if msg.get_type() == "BAD_DATA":
                if "signature" in getattr(msg, "reason", ""):
                    self._rejected(now)
                continue
            if addr != self.peer:
                # A new ground station: greet it now rather than up to a second later.
                self.peer = addr
                self._last_heartbeat = -math.inf
            self.received_messages += 1
            self._handle(msg, now)
            limit = self.config.faults.silent_after
            if limit is not None and self.received_messages >= limit and not self._silent:
                self._silent = True
                self._emit("silent", f"silent after {limit} messages (injected fault)", now)
                return

    def _parse(self, data: bytes) -> list:
        """The messages in one datagram (rejected ones as BAD_DATA)."""
        if self.mav.signing.secret_key is None:
            # Unsigned: one packet per datagram decoded directly (mavlink_wire, as the ground
            # station does); a signing vehicle keeps pymavlink's path, which reports rejections.
            return mavlink_wire.decode_datagram(self.mav, data)
        if _single_v2_packet(data):
            # The usual case, one MAVLink 2 packet per datagram: decode it directly, without
            # pymavlink's byte-by-byte stream parser (a third of the receive cost).
            try:
                return [self.mav.decode(bytearray(data))]
            except mavlink.MAVError as exc:
                return [mavlink.MAVLink_bad_data(bytearray(data), exc.message)]
        try:
            return self.mav.parse_buffer(data) or []
        except mavlink.MAVError:
            return []

    def poll(self, now: float) -> list[bytes]:
        """Run timers and the flight up to ``now``; return the datagrams due to go out."""
        self._now = now
        if self._reboot_pending and now - self._created >= self.config.faults.reboot_after:
            self._reboot_pending = False
            self.reboot(now)
        if now < self._down_until:
            return []
        if now - self._last_heartbeat >= 1.0:
            self._last_heartbeat = now
            self._send(self._heartbeat(), now)
        for msg in self.server.tick(now):
            self._send(msg, now)
        self._drain_server_events(now)
        if self.flight is not None:
            self._fly(now)
        if now - self._last_position >= 1.0 / self.config.position_rate:
            self._last_position = now
            self._send(self._position(), now)
        if now - self._last_current >= 1.0:
            self._last_current = now
            self._send(self._mission_current(), now)
        out = self.link.due(now)
        if self._silent or self.peer is None:
            return []
        return out

    @property
    def busy(self) -> bool:
        """Whether :meth:`poll` wants to be called often (flying, datagrams waiting)."""
        return self.flight is not None or self.link.pending

    # -- internals -------------------------------------------------------------------

    def _boot(self, now: float) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
        self.mav.robust_parsing = True
        key = self.config.faults.signing_key
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.link_id = 0
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - _SIGNING_EPOCH) * 1e5)
        self._boot_time = now
        self._now = now
        self._last_heartbeat = -math.inf
        self._last_position = now
        self._last_current = now
        self._mode = "manual"
        self._armed = False
        self._current_seq = 0 if self.is_px4 else 1
        self._home_ll = self.config.home
        if not hasattr(self, "_down_until"):
            self._down_until = -math.inf

    def _send(self, msg, now: float) -> None:
        if self._silent:
            return
        datagram = mavlink_wire.pack(self.mav, msg)
        self.mav.seq = (self.mav.seq + 1) % 256  # pack() does not advance it; send() would
        self.link.send(datagram, now)

    def _emit(self, kind: str, text: str, now: float) -> None:
        if self.on_event is not None:
            self.on_event(VehicleEvent(self.sysid, kind, text, now))

    def _rejected(self, now: float) -> None:
        self.rejected_unsigned += 1
        n = self.rejected_unsigned
        if n == 1 or n % 100 == 0:
            self._emit("rejected", f"rejected {n} unsigned or wrongly signed message(s)", now)

    def _drain_server_events(self, now: float) -> None:
        for event in self.server.drain_events():
            self._emit(event.kind, event.text, now)

    def _on_stored(self, mission_type: int) -> None:
        # ArduPilot drops the mission as soon as a new upload starts; without one, go home.
        if mission_type == MissionType.MISSION and self.flight and not self.flight.finished:
            self.flight.return_to_launch()

    def _handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.sysid):
            return
        if getattr(msg, "target_component", 0) not in (0, 1):
            return
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind.startswith("MISSION_") and kind not in ("MISSION_SET_CURRENT",):
            for reply in self.server.handle(msg, sender, now):
                self._send(reply, now)
            self._drain_server_events(now)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, sender, now)
        elif kind == "MISSION_SET_CURRENT":
            self._set_current(msg.seq)
            self._send(self._mission_current(), now)
        elif kind == "SET_MODE":
            self._set_mode(msg.custom_mode, now)

    def _command(self, msg, sender, now: float) -> None:
        cmd = msg.command
        p1, p2 = msg.param1, msg.param2
        result = mavlink.MAV_RESULT_ACCEPTED
        extra = []
        if cmd == _CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            extra.append(self._autopilot_version())
        elif cmd == _CMD_REQUEST_MESSAGE:
            reply = self._requested_message(int(p1))
            if reply is None:
                result = mavlink.MAV_RESULT_FAILED
            else:
                extra.append(reply)
        elif cmd == _CMD_SET_MESSAGE_INTERVAL:
            pass  # accepted; the streams keep their fixed rates
        elif cmd == _CMD_MISSION_START:
            first = int(p1) if p1 > 0 else self._current_seq
            if not self.start_mission(now, first_seq=first):
                result = mavlink.MAV_RESULT_FAILED
        elif cmd == _CMD_DO_SET_MISSION_CURRENT:
            if not self._set_current(int(p1)):
                result = mavlink.MAV_RESULT_FAILED
            else:
                extra.append(self._mission_current())
        elif cmd == _CMD_DO_SET_MODE:
            custom = int(p2)
            if self.is_px4:
                custom = (int(p2) << 16) | (int(msg.param3) << 24)
            if not self._set_mode(custom, now):
                result = mavlink.MAV_RESULT_FAILED
        elif cmd == _CMD_ARM_DISARM:
            self._armed = p1 >= 0.5
        elif cmd == _CMD_RTL:
            if self.flight is None:
                result = mavlink.MAV_RESULT_FAILED
            else:
                self.flight.return_to_launch()
                self._mode = "rtl"
        elif cmd == _CMD_REBOOT and int(p1) == 1:
            self._send(self._command_ack(cmd, result, sender), now)
            self.reboot(now)
            return
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self._send(self._command_ack(cmd, result, sender), now)
        for reply in extra:
            self._send(reply, now)

    def _set_current(self, seq: int) -> bool:
        items = self.server.stores[MissionType.MISSION]
        if not 0 <= seq < len(items):
            return False
        self._current_seq = seq
        if self.flight is not None:
            self.flight.set_current(seq)
        return True

    def _set_mode(self, custom_mode: int, now: float) -> bool:
        if self.is_px4:
            main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
            auto, rtl = main == PX4_AUTO and sub == PX4_SUB_MISSION, sub == PX4_SUB_RTL
        else:
            auto, rtl = custom_mode == PLANE_AUTO, custom_mode == PLANE_RTL
        if auto:
            return self.flight is not None or self.start_mission(now, self._current_seq)
        if rtl and self.flight is not None:
            self.flight.return_to_launch()
            self._mode = "rtl"
        return True

    def _fly(self, now: float) -> None:
        flight = self.flight
        # Circling after the mission is not worth simulating faster than real time.
        speedup = 1.0 if flight.finished and flight.loitering else self.config.speedup
        self._sim_debt += (now - self._sim_wall) * speedup
        self._sim_wall = now
        dt = self.config.sim_dt
        steps = int(self._sim_debt / dt)
        max_steps = 20000  # per poll, so the network keeps being served
        if steps > max_steps:
            steps = max_steps
            self._sim_debt = max_steps * dt
        self._sim_debt -= steps * dt
        for _ in range(steps):
            for event in flight.step(dt):
                self._flight_event(event, now)

    def _flight_event(self, event, now: float) -> None:
        if event.kind == "reached":
            self._send(mavlink.MAVLink_mission_item_reached_message(event.seq), now)
            self._emit(
                "reached",
                f"reached item {event.seq} at t={event.t:.1f} s ({event.distance:.0f} m off)",
                now,
            )
        elif event.kind == "current":
            self._current_seq = event.seq
            self._send(self._mission_current(), now)
        elif event.kind == "breach":
            text = f"Fence breach: exclusion zone {event.zone} entered"
            self._send(
                mavlink.MAVLink_statustext_message(
                    mavlink.MAV_SEVERITY_CRITICAL, text.encode()[:50]
                ),
                now,
            )
            self._emit(
                "breach",
                f"BREACH: entered fence exclusion zone {event.zone} at t={event.t:.1f} s",
                now,
            )
        elif event.kind == "finished":
            self._send(
                mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"Mission complete"),
                now,
            )
            flight = self.flight
            self._emit(
                "finished",
                f"mission finished at t={event.t:.1f} s: {len(flight.reached)} items reached, "
                f"{flight.track.length() / 1000:.1f} km flown",
                now,
            )

    # -- mission to flight ------------------------------------------------------------

    def _targets(self) -> tuple[list[Target], tuple[float, float], tuple[float, float, float]]:
        """Flight targets (local frame around home), the start point, home (lat, lon, alt)."""
        items = self.server.stores[MissionType.MISSION]
        home = self.config.home
        if not self.is_px4 and items:
            # ArduPilot: seq 0 is home; a real position there is where the vehicle stands.
            h = items[0]
            if h.is_global and (h.x != 0.0 or h.y != 0.0):
                home = (h.x, h.y, h.z)
            items = items[1:]
        if not items:
            return [], (0.0, 0.0), home
        frame = LocalFrame(home[0], home[1])
        positioned = [it for it in items if it.is_global and (it.x != 0.0 or it.y != 0.0)]
        xs, ys = frame.to_local([it.x for it in positioned], [it.y for it in positioned])
        local = {id(it): (float(x), float(y)) for it, x, y in zip(positioned, xs, ys, strict=True)}
        targets = []
        for it in items:
            xy = local.get(id(it))
            # param2 of a NAV_WAYPOINT; 0: the flight uses turn_distance(WP_RADIUS, next turn).
            radius = it.param2 if it.command == Command.NAV_WAYPOINT and it.param2 > 0 else 0.0
            targets.append(
                Target(
                    seq=it.seq,
                    command=it.command,
                    x=xy[0] if xy else 0.0,
                    y=xy[1] if xy else 0.0,
                    radius=radius,
                    loiter_radius=it.param3 if it.command == Command.NAV_LOITER_UNLIM else 0.0,
                    has_position=xy is not None,
                )
            )
        return targets, (0.0, 0.0), home

    def _zones(self) -> list[Zone]:
        """The FENCE exclusion polygons and circles, in the local frame."""
        fence = self.server.stores[MissionType.FENCE]
        zones: list[Zone] = []
        i = 0
        while i < len(fence):
            it = fence[i]
            if it.command == Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION:
                n = max(int(it.param1), 1)
                group = fence[i : i + n]
                if len(group) >= 3:
                    xs, ys = self.frame.to_local([g.x for g in group], [g.y for g in group])
                    zones.append(Zone.from_vertices(len(zones), list(zip(xs, ys, strict=True))))
                i += n
                continue
            if it.command == Command.NAV_FENCE_CIRCLE_EXCLUSION:
                x, y = self.frame.to_local(it.x, it.y)
                zones.append(Zone.circle(len(zones), x, y, it.param1))
            i += 1
        return zones

    # -- messages ------------------------------------------------------------------------

    def _heartbeat(self):
        flying = self.flight is not None
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if flying or self._armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if flying:
            base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        if self.is_px4:
            sub = {"auto": PX4_SUB_MISSION, "rtl": PX4_SUB_RTL}.get(self._mode, PX4_SUB_LOITER)
            custom = (PX4_AUTO << 16) | (sub << 24) if flying else 0
            autopilot = mavlink.MAV_AUTOPILOT_PX4
        else:
            custom = {"auto": PLANE_AUTO, "rtl": PLANE_RTL}.get(self._mode, PLANE_MANUAL)
            if flying and self.flight.finished:
                custom = PLANE_RTL if self.flight.returning or self.flight.loitering else custom
            autopilot = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        status = mavlink.MAV_STATE_ACTIVE if flying else mavlink.MAV_STATE_STANDBY
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_FIXED_WING, autopilot, base, custom, status, 3
        )

    def _autopilot_version(self):
        caps = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
        )
        # flight_sw_version: major.minor.patch.type (type 255 = official release).
        version = (
            (4 << 24) | (5 << 16) | (0 << 8) | 255
            if not self.is_px4
            else ((1 << 24) | (14 << 16) | (0 << 8) | 255)
        )
        return mavlink.MAVLink_autopilot_version_message(
            caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.sysid, [0] * 18
        )

    def _requested_message(self, msg_id: int):
        builders = {
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._position,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
        }
        build = builders.get(msg_id)
        return None if build is None else build()

    def _position_ll(self) -> tuple[float, float, float, float]:
        """(lat, lon, heading deg, relative alt m) now."""
        lat, lon, _ = self._home_ll
        if self.flight is None or self.frame is None:
            return lat, lon, self.config.heading or 0.0, 0.0
        lat, lon = self.frame.to_geodetic(self.flight.x, self.flight.y)
        target = self.flight.current
        items = self.server.stores[MissionType.MISSION]
        alt = 0.0
        if target is not None:
            alt = next((it.z for it in items if it.seq == target.seq), 0.0)
        elif items:
            alt = items[-1].z
        return lat, lon, self.flight.heading, alt

    def _position(self):
        lat, lon, hdg, rel = self._position_ll()
        home_alt = self._home_ll[2]
        vx = vy = 0
        if self.flight is not None:
            chi = math.radians(hdg)
            vx = round(self.config.speed * math.cos(chi) * 100)  # north, cm/s
            vy = round(self.config.speed * math.sin(chi) * 100)  # east
        return mavlink.MAVLink_global_position_int_message(
            self._time_boot_ms(),
            round(lat * 1e7),
            round(lon * 1e7),
            round((home_alt + rel) * 1000),
            round(rel * 1000),
            _clip16(vx),
            _clip16(vy),
            0,
            round(hdg * 100) % 36000,
        )

    def _home_position(self):
        lat, lon, alt = self._home_ll
        return mavlink.MAVLink_home_position_message(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0
        )

    def _mission_current(self):
        count = len(self.server.stores[MissionType.MISSION])
        if count == 0:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif self.flight is None:
            state = mavlink.MISSION_STATE_NOT_STARTED
        elif self.flight.finished:
            state = mavlink.MISSION_STATE_COMPLETE
        else:
            state = mavlink.MISSION_STATE_ACTIVE
        return mavlink.MAVLink_mission_current_message(self._current_seq, count, state, 0)

    def _command_ack(self, command: int, result: int, sender):
        return mavlink.MAVLink_command_ack_message(command, result, 0, 0, sender[0], sender[1])

    def _time_boot_ms(self) -> int:
        return int(max(self._now - self._boot_time, 0.0) * 1000) & 0xFFFFFFFF


def _single_v2_packet(data: bytes) -> bool:
    """Whether ``data`` is exactly one MAVLink 2 packet (header 10, CRC 2, signature 13)."""
    if len(data) < 12 or data[0] != mavlink.PROTOCOL_MARKER_V2:
        return False
    signed = data[2] & mavlink.MAVLINK_IFLAG_SIGNED
    return len(data) == data[1] + 12 + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if signed else 0)


def _clip16(v: int) -> int:
    return max(-32768, min(32767, v))


def with_faults(config: VehicleConfig, faults: Faults) -> VehicleConfig:
    """The same vehicle with other faults."""
    return replace(config, faults=faults)
