"""One simulated autopilot: heartbeat, telemetry, parameters, commands, the mission server, flight.

A :class:`SimVehicle` has no socket either: :meth:`SimVehicle.receive` takes a
datagram, the address it came from and the time; :meth:`SimVehicle.poll`
takes the time and returns the datagrams to send to :attr:`SimVehicle.peer`
(whoever sent the last valid message). :mod:`sitl_mock.fleet` does the UDP.

It is the vehicle side of an autopilot profile (:mod:`mavproto.profiles`):
``ardupilot-plane`` (the default), ``ardupilot-copter`` or ``px4``. The
profile decides what is stored and how the mission protocol runs
(:mod:`sitl_mock.mission_server`); this module adds what a ground station
sees of the vehicle:

- HEARTBEAT with the profile's MAV_TYPE / MAV_AUTOPILOT, base_mode flags and
  custom_mode as the autopilot sets them (``GCS_MAVLINK_Plane::base_mode``);
  SYS_STATUS, GPS_RAW_INT, GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD,
  MISSION_CURRENT (``GCS_MAVLINK::send_mission_current``: total excludes home
  on ArduPilot), MISSION_ITEM_REACHED, HOME_POSITION on request;
- a small parameter set over the PARAM protocol;
- arming (MAV_CMD_COMPONENT_ARM_DISARM) and modes (MAV_CMD_DO_SET_MODE,
  SET_MODE): the mission is flown only in AUTO and armed, from where the
  vehicle stands (ArduPilot keeps its own home whatever seq 0 says).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavproto import wire as mavlink_wire
from mavproto.items import Command, MissionItem, MissionType
from mavproto.modes import (
    COPTER_MODES,
    PLANE_MODES,
    PX4_AUTO_SUB,
    PX4_MAIN_AUTO,
    PX4_MAIN_MANUAL,
    px4_custom_mode,
)
from mavproto.param_encoding import decode_value, encode_value
from mavproto.profiles import AutopilotProfile, get_profile
from mavproto.px4_feasibility import default_requirement, requirement_problem
from planner.errors import MavplanError
from planner.frame import LocalFrame
from planner.tracks.flight import NAV_DT, Guidance
from sitl_mock.faults import Faults, FaultyLink
from sitl_mock.flight import Flight, Reached, Target, Track, Zone
from sitl_mock.mission_server import MissionServer, ServerConfig

Address = tuple[str, int]

# Old --autopilot values, kept as aliases.
AUTOPILOT_ALIASES = {"ardupilot": "ardupilot-plane"}
AUTOPILOTS = ("ardupilot-plane", "ardupilot-copter", "px4")


# MAVLink 2 signing timestamps count 10 us units since 2015-01-01 00:00:00 UTC.
_SIGNING_EPOCH = 1420070400
# AP_Arming: param2 magic that forces arming/disarming past the checks.
_FORCE_ARM_DISARM = 21196
_G = 9.80665


class SitlConfigError(MavplanError):
    """A simulated vehicle cannot be configured this way."""


def autopilot_name(name: str) -> str:
    """The profile name for an --autopilot value (old aliases accepted); SitlConfigError if none."""
    name = AUTOPILOT_ALIASES.get(name, name)
    if name not in AUTOPILOTS:
        raise SitlConfigError(
            f"autopilot must be one of {', '.join(AUTOPILOTS)} (or ardupilot), got {name!r}"
        )
    return name


@dataclass(frozen=True)
class VehicleConfig:
    """Everything that distinguishes one simulated vehicle. Defaults: an ArduPlane at CMAC."""

    autopilot: str = "ardupilot-plane"  # a profile name (ardupilot = ardupilot-plane)
    sysid: int | None = None  # MAVLink system id; None: the vehicle's number in the fleet
    speed: float = 200.0  # m/s
    max_turn_rate: float = 6.0  # deg/s
    home: tuple[float, float, float] = (-35.363261, 149.165230, 584.0)  # lat, lon, alt AMSL
    heading: float | None = None  # deg compass at start; None: toward the first item
    acceptance_radius: float = 90.0  # m, for items whose param2 is 0 (ArduPlane WP_RADIUS)
    capacity: int | None = None  # items per mission type; None: the profile's
    legacy_requests: bool = False  # request items with MISSION_REQUEST whatever the profile
    speedup: float = 1.0  # simulated seconds per wall-clock second
    sim_dt: float = NAV_DT  # s of simulated time per step (the planner's flight check too)
    position_rate: float = 4.0  # Hz (wall clock) of the position/attitude streams
    guidance: Guidance = field(default_factory=Guidance)  # NAVL1_PERIOD, NAVL1_DAMPING
    faults: Faults = field(default_factory=Faults)

    def __post_init__(self) -> None:
        object.__setattr__(self, "autopilot", autopilot_name(self.autopilot))
        for name in ("speed", "max_turn_rate", "speedup", "sim_dt", "position_rate"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise SitlConfigError(f"simulated vehicle {name} must be > 0, got {value}")
        if self.capacity is not None and self.capacity < 0:
            raise SitlConfigError(f"simulated vehicle capacity must be >= 0, got {self.capacity}")
        if self.sysid is not None and not 1 <= self.sysid <= 255:
            raise SitlConfigError(f"simulated vehicle system id must be 1..255, got {self.sysid}")

    @property
    def profile(self) -> AutopilotProfile:
        return get_profile(self.autopilot)


@dataclass(frozen=True)
class VehicleEvent:
    """One line worth showing an operator."""

    sysid: int
    kind: str  # received, cleared, started, reached, breach, finished, rebooted, ...
    text: str
    t_wall: float = 0.0

    def __str__(self) -> str:
        return f"vehicle {self.sysid}: {self.text}"


@dataclass
class _Param:
    value: float
    param_type: int  # MAV_PARAM_TYPE
    read_only: bool = False


def _parameters(config: VehicleConfig, sysid: int) -> dict[str, _Param]:
    """The parameter set a ground station can read and set, named as the autopilot names them."""
    real, i16 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT16
    period, damping = float(config.guidance.period), float(config.guidance.damping)
    if config.autopilot == "px4":
        return {
            "MAV_SYS_ID": _Param(sysid, mavlink.MAV_PARAM_TYPE_INT32, read_only=True),
            "NAV_ACC_RAD": _Param(config.acceptance_radius, real),
            "FW_L1_PERIOD": _Param(period, real),
            "FW_L1_DAMPING": _Param(damping, real),
            "FW_AIRSPD_TRIM": _Param(config.speed, real),
            # rc.fw_defaults: param set-default MIS_TKO_LAND_REQ 2 (the simulator is a plane)
            "MIS_TKO_LAND_REQ": _Param(
                default_requirement(config.profile.vehicle_type), mavlink.MAV_PARAM_TYPE_INT32
            ),
        }
    params = {
        "SYSID_THISMAV": _Param(sysid, i16, read_only=True),
        "SYSID_MYGCS": _Param(255, i16),
        "WP_RADIUS": _Param(min(config.acceptance_radius, 32767), i16),
        "ARMING_CHECK": _Param(1, mavlink.MAV_PARAM_TYPE_INT32),
    }
    if config.autopilot == "ardupilot-plane":
        params |= {
            "NAVL1_PERIOD": _Param(period, real),
            "NAVL1_DAMPING": _Param(damping, real),
            "AIRSPEED_CRUISE": _Param(config.speed, real),
            "ROLL_LIMIT_DEG": _Param(45, real),
        }
    else:
        params |= {"WPNAV_SPEED": _Param(config.speed * 100, real)}  # cm/s
    return params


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
        self.config = config or VehicleConfig()
        self.sysid = self.config.sysid or sysid
        self.profile = self.config.profile
        self.on_event = on_event
        now = time.monotonic() if now is None else now
        self._created = now
        self.server = MissionServer(
            self.profile,
            ServerConfig(
                capacity=self.config.capacity,
                request_message="MISSION_REQUEST" if self.config.legacy_requests else None,
                nack=self.config.faults.nack,
            ),
            on_stored=self._on_stored,
            mission_running=self._mission_running,
            home=lambda: self._home_ll,
        )
        self.link = FaultyLink(self.config.faults, self.sysid)
        self.peer: Address | None = None
        self.flight: Flight | None = None
        self.frame: LocalFrame | None = None
        self.rejected_unsigned = 0
        self.received_messages = 0
        self.params = _parameters(self.config, self.sysid)
        self._silent = self.config.faults.silent
        self._reboot_pending = self.config.faults.reboot_after is not None
        self._boot(now)

    # -- Python API ------------------------------------------------------------

    @property
    def is_px4(self) -> bool:
        return self.profile.name == "px4"

    @property
    def is_ardupilot(self) -> bool:
        return self.profile.home_at_seq0

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> str:
        """The flight mode's short name (manual, auto, rtl, loiter, ...)."""
        return self._mode

    def items(self, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
        """What the vehicle has stored for one mission type."""
        return self.server.items(mission_type)

    def store(self, items: list[MissionItem], mission_type: int = MissionType.MISSION) -> None:
        """Put a list on the vehicle directly, as if uploaded (for tests and demos)."""
        self.server.stores[int(mission_type)] = [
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

    def track_geodetic(self):
        """(lat, lon) arrays of the flown track, degrees."""
        track = self.track
        if track is None or self.frame is None:
            return None
        return self.frame.to_geodetic(track.x, track.y)

    def arm(self, now: float, force: bool = False) -> bool:
        """Arm (AP_Arming::arm, checks simplified); in AUTO with a mission this takes off."""
        if not self._armed:
            problem = None if force else self._arming_problem()
            if problem is not None:
                self._emit("arming", f"arming refused: {problem}", now)
                if self.is_px4:
                    # Commander: "Arming denied: Resolve system health failures first", a
                    # 51-character text, so two STATUSTEXT chunks (PX4 SITL sends them so)
                    for chunk in _statustext_chunks(
                        "Arming denied: Resolve system health failures first\t", 1
                    ):
                        self._send(chunk, now)
                else:
                    self._send(_statustext(f"PreArm: {problem}"), now)
                return False
            self._armed = True
            self._emit("armed", "armed", now)
        if self._mode == "auto" and self.flight is None:
            self._fly_mission(now, self._current_seq)
        return True

    def disarm(self, now: float, force: bool = False) -> bool:
        """Disarm; refused in flight unless forced (AP_Arming_Plane::disarm)."""
        if not self._armed:
            return True
        if self.flight is not None and not force:
            return False
        self._armed = False
        self.flight = None
        self._emit("disarmed", "disarmed", now)
        return True

    def set_mode(self, mode: str, now: float) -> bool:
        """Switch to a mode by short name; AUTO flies the mission when armed."""
        if mode not in self._mode_numbers():
            return False
        self._mode = mode
        if mode == "auto":
            if self._armed and self.flight is None:
                self._fly_mission(now, self._current_seq)
        elif mode == "rtl" and self.flight is not None:
            self.flight.return_to_launch()
        return True

    def start_mission(self, now: float, first_seq: int | None = None) -> bool:
        """Arm, switch to AUTO and fly the stored mission; False if there is none to fly."""
        if not self._targets()[0]:
            return False
        if first_seq is not None:
            self._current_seq = first_seq
        self._mode = "auto"
        return self.arm(now) and self.flight is not None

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
            self._send(self._sys_status(), now)
        for msg in self.server.tick(self._protocol_clock(now)):
            self._send(msg, now)
        self._drain_server_events(now)
        if self.flight is not None:
            self._fly(now)
        if now - self._last_position >= 1.0 / self.config.position_rate:
            self._last_position = now
            for msg in (self._position(), self._gps_raw(), self._attitude(), self._vfr_hud()):
                self._send(msg, now)
        if now - self._last_current >= 1.0:
            self._last_current = now
            self._send(self._mission_current(), now)
        if self._param_queue:
            # PARAM_REQUEST_LIST: a few values per poll, as GCS_MAVLINK::queued_param_send
            for _ in range(min(8, len(self._param_queue))):
                self._send(self._param_value(self._param_queue.pop(0)), now)
        out = self.link.due(now)
        if self._silent or self.peer is None:
            return []
        return out

    def _protocol_clock(self, now: float) -> float:
        """The mission protocol's clock: simulated time, as in the firmware SITL builds
        (ArduPilot's AP_HAL::millis() under --speedup, PX4's lockstep hrt_absolute_time).
        At speedup S the 1 s re-request and 8 s upload timeout take 1/S and 8/S wall s,
        as they do on the firmware at that speedup; at 1 (the default) they are a real
        vehicle's."""
        return now * self.config.speedup

    @property
    def busy(self) -> bool:
        """Whether :meth:`poll` wants to be called often (flying, datagrams waiting)."""
        return self.flight is not None or self.link.pending or bool(self._param_queue)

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
        self._mode = "loiter" if self.is_px4 else ("manual" if self._is_plane else "stabilize")
        self._armed = False
        self._mission_rejected: str | None = None  # PX4: why its mission check failed
        self._current_seq = 0 if self.is_px4 else 1
        self._home_ll = self.config.home
        self._param_queue: list[str] = []
        self._last_heading: float | None = None
        self._yaw_rate = 0.0
        if not hasattr(self, "_down_until"):
            self._down_until = -math.inf

    @property
    def _is_plane(self) -> bool:
        return self.profile.name in ("ardupilot-plane", "px4")

    def _mode_numbers(self) -> dict[str, int]:
        if self.is_px4:
            return {name: sub for name, sub in PX4_AUTO_SUB.items()} | {"manual": 0}
        return PLANE_MODES if self._is_plane else COPTER_MODES

    def _custom_mode(self) -> int:
        if self.is_px4:
            if self._mode == "manual":
                return px4_custom_mode(PX4_MAIN_MANUAL)
            return px4_custom_mode(PX4_MAIN_AUTO, PX4_AUTO_SUB[self._mode])
        return self._mode_numbers()[self._mode]

    def _mode_from_custom(self, custom_mode: int, sub_mode: int | None = None) -> str | None:
        if self.is_px4:
            main = custom_mode if sub_mode is not None else (custom_mode >> 16) & 0xFF
            sub = sub_mode if sub_mode is not None else (custom_mode >> 24) & 0xFF
            if main == PX4_MAIN_MANUAL:
                return "manual"
            if main == PX4_MAIN_AUTO:
                return next((n for n, s in PX4_AUTO_SUB.items() if s == sub), None)
            return None
        return next((n for n, v in self._mode_numbers().items() if v == custom_mode), None)

    def _arming_problem(self) -> str | None:
        """AP_Arming::pre_arm_checks, simplified: the simulated sensors are always healthy
        and the mission checks (ARMING_MIS_ITEMS) are off by default. PX4: a mission its
        feasibility check rejected (MIS_TKO_LAND_REQ) fails the health and arming checks."""
        if self.is_px4 and getattr(self, "_mission_rejected", None):
            return f"Mission rejected: {self._mission_rejected}"
        return None

    def _mission_running(self) -> bool:
        return self.flight is not None and self._mode == "auto" and not self.flight.finished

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
        if self.is_px4 and mission_type == MissionType.MISSION:
            # navigator checks a mission when it changes (FeasibilityChecker), with the
            # parameter as it is then; arming in mission mode is refused while it fails
            params = getattr(self, "params", {})
            req = params.get("MIS_TKO_LAND_REQ")
            self._mission_rejected = (
                None
                if req is None
                else requirement_problem(
                    self.server.stores[MissionType.MISSION],
                    int(req.value),
                    self.profile.vehicle_type,
                    landed=not self._armed,
                )
            )
        self._replace_flown_mission(mission_type)

    def _replace_flown_mission(self, mission_type: int) -> None:
        """A stored MISSION changed while flying it: do what the firmware does (measured
        in tests/firmware/test_differential.py, session upload_in_flight), however
        dangerous: no simulator kindness such as going home."""
        flight = self.flight
        if mission_type != MissionType.MISSION or flight is None or flight.finished:
            return
        if self._mode != "auto":
            return  # RTL, loiter...: the mission is not being flown
        targets = self._targets()[0]
        if not targets:
            # an emptied mission (count 0) in flight: not measured on the firmware; the
            # vehicle goes home, as before
            flight.return_to_launch()
            self._mode = "rtl"
            return
        if self.is_ardupilot:
            # ArduPilot rewrites storage in place as items arrive (AP_Mission::replace_cmd,
            # MissionItemProtocol_Waypoints::truncate) and keeps flying AUTO: the loaded
            # _nav_cmd (the old item N) stays the target, MISSION_CURRENT keeps N, and
            # AP_Mission::advance_current_nav_cmd then reads N+1 of the *new* mission.
            current = flight.current
            index = next((i for i, t in enumerate(flight.targets) if t is current), None)
            if index is not None and index < len(targets):
                targets[index] = current
            flight.targets = targets
            return
        # PX4 switches the new mission in when it is complete (MavlinkMissionManager::
        # update_active_mission); Navigator's Mission::onMissionUpdate restarts from the
        # uploaded current item (0 here) and, airborne, skips the takeoff: MISSION_CURRENT
        # 1 and flying to the new item 1 in AUTO.MISSION, as the firmware did.
        items = self.server.stores[MissionType.MISSION]
        first = next((it.seq for it in items if it.current == 1), 0)
        while first < len(items) and items[first].command == Command.NAV_TAKEOFF:
            first += 1
        flight.targets = targets
        flight.set_current(first)
        self._current_seq = first

    def _handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.sysid):
            return
        if getattr(msg, "target_component", 0) not in (0, 1, mavlink.MAV_COMP_ID_MISSIONPLANNER):
            return
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "MISSION_SET_CURRENT":
            self._mission_set_current(msg.seq, now)
        elif kind.startswith("MISSION_"):
            for reply in self.server.handle(msg, sender, self._protocol_clock(now)):
                self._send(reply, now)
            self._drain_server_events(now)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, sender, now)
        elif kind == "SET_MODE":
            self._set_mode_message(msg, sender, now)
        elif kind == "PARAM_REQUEST_LIST":
            self._param_queue = list(self.params)
        elif kind == "PARAM_REQUEST_READ":
            name = self._param_name(msg.param_id, msg.param_index)
            if name is not None:
                self._send(self._param_value(name), now)
        elif kind == "PARAM_SET":
            self._param_set(msg, now)

    # -- parameters ----------------------------------------------------------------

    def _param_name(self, param_id, index: int) -> str | None:
        """GCS_MAVLINK::handle_param_request_read: by index, or by name when index is -1."""
        names = list(self.params)
        if index >= 0:
            return names[index] if index < len(names) else None
        name = _param_id(param_id)
        return name if name in self.params else None

    def _param_value(self, name: str):
        p = self.params[name]
        index = list(self.params).index(name)
        # PX4 copies an integer's bytes into the float (bytewise), ArduPilot casts it
        wire = encode_value(p.value, p.param_type, bytewise=self.is_px4)
        return mavlink.MAVLink_param_value_message(
            name.encode(), wire, p.param_type, len(self.params), index
        )

    def _param_set(self, msg, now: float) -> None:
        """GCS_MAVLINK::handle_param_set: unknown or read-only names are ignored."""
        name = _param_id(msg.param_id)
        p = self.params.get(name)
        if p is None or p.read_only or not math.isfinite(msg.param_value):
            return
        value = decode_value(msg.param_value, p.param_type, bytewise=self.is_px4)
        if p.param_type != mavlink.MAV_PARAM_TYPE_REAL32:
            value = float(round(value))
        p.value = value
        self._emit("param", f"parameter {name} set to {value:g}", now)
        self._send(self._param_value(name), now)

    def _param(self, *names: str, default: float) -> float:
        for name in names:
            if name in self.params:
                return float(self.params[name].value)
        return default

    # -- commands --------------------------------------------------------------------

    def _command(self, msg, sender, now: float) -> None:
        cmd = msg.command
        p1, p2 = msg.param1, msg.param2
        result = mavlink.MAV_RESULT_ACCEPTED
        extra = []
        if cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            # handle_command_request_autopilot_capabilities: param1 must be 1
            if p1 != 1:
                result = mavlink.MAV_RESULT_FAILED
            else:
                extra.append(self._autopilot_version())
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            reply = self._requested_message(int(p1))  # handle_command_request_message
            if reply is None:
                result = mavlink.MAV_RESULT_FAILED
            else:
                extra.append(reply)
        elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            extra.append(self._home_position())
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            pass  # accepted; the streams keep their fixed rates
        elif cmd == mavlink.MAV_CMD_MISSION_START:
            # ArduPlane (GCS_MAVLINK_Plane::handle_command_int_packet): sets mode AUTO and
            # is ACCEPTED whatever happens, flying needs arming too. ArduCopter answers
            # FAILED when AUTO cannot be entered (ModeAuto::init: no mission).
            entered = (self._is_plane or bool(self._targets()[0])) and self.set_mode("auto", now)
            if not entered and not (self._is_plane and not self.is_px4):
                result = mavlink.MAV_RESULT_FAILED
        elif cmd == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT and self.is_px4:
            # PX4's Commander::handle_command has no case for it: "command 224 unsupported",
            # COMMAND_ACK MAV_RESULT_UNSUPPORTED (PX4 SITL v1.17 answers so); the
            # MISSION_SET_CURRENT message works.
            result = mavlink.MAV_RESULT_UNSUPPORTED
        elif cmd == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            result = self._do_set_mission_current(p1, p2, now)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                extra.append(self._mission_current())
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            result = self._do_set_mode(int(p1), int(p2), int(msg.param3), now)
        elif cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(p1, p2, now)
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if not self.set_mode("rtl", now):
                result = mavlink.MAV_RESULT_FAILED
        elif cmd == mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            # handle_preflight_reboot: refused when armed; param1 1 reboots
            if self._armed:
                result = mavlink.MAV_RESULT_FAILED
            elif int(p1) != 1:
                result = mavlink.MAV_RESULT_UNSUPPORTED
            else:
                self._send(self._command_ack(cmd, result, sender), now)
                self.reboot(now)
                return
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self._send(self._command_ack(cmd, result, sender), now)
        for reply in extra:
            self._send(reply, now)

    def _arm_disarm(self, p1: float, p2: float, now: float) -> int:
        """GCS_MAVLINK::handle_command_component_arm_disarm."""
        force = p2 == _FORCE_ARM_DISARM
        if p1 == 1.0:
            ok = self.arm(now, force=force)
            if not ok and self.is_px4:
                # Commander::arm: a failed arming check is TEMPORARILY_REJECTED
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        elif p1 == 0.0:
            ok = self.disarm(now, force=force)
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_FAILED

    def _do_set_mode(self, base_mode: int, custom: int, sub: int, now: float) -> int:
        """GCS_MAVLINK::_set_mode_common: only custom modes are taken."""
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_DENIED
        mode = self._mode_from_custom(custom, sub if self.is_px4 else None)
        if mode is None or not self.set_mode(mode, now):
            return mavlink.MAV_RESULT_FAILED
        return mavlink.MAV_RESULT_ACCEPTED

    def _set_mode_message(self, msg, sender, now: float) -> None:
        """GCS_MAVLINK::handle_set_mode: ArduPilot answers a COMMAND_ACK for command 11."""
        if self.is_px4:
            mode = self._mode_from_custom(msg.custom_mode)
            if mode is not None:
                self.set_mode(mode, now)
            return
        result = self._do_set_mode(msg.base_mode, msg.custom_mode, 0, now)
        self._send(self._command_ack(mavlink.MAVLINK_MSG_ID_SET_MODE, result, sender), now)

    def _do_set_mission_current(self, p1: float, p2: float, now: float) -> int:
        """GCS_MAVLINK::handle_command_do_set_mission_current."""
        if not (p1 == -1.0 or p1 >= 0):
            return mavlink.MAV_RESULT_DENIED
        if p1 >= 0 and not self._set_current(int(p1)):
            # ArduPlane 4.5.7 firmware answers DENIED to an index it does not hold
            # (GCS_MAVLINK::handle_command_do_set_mission_current; seen in
            # tests/firmware/test_differential.py, session set_current)
            return mavlink.MAV_RESULT_DENIED if self.is_ardupilot else mavlink.MAV_RESULT_FAILED
        return mavlink.MAV_RESULT_ACCEPTED

    def _mission_set_current(self, seq: int, now: float) -> None:
        """MISSION_SET_CURRENT (GCS_MAVLINK::handle_mission_set_current / PX4's): no ACK;
        ArduPilot answers MISSION_CURRENT with exactly the sequence asked for."""
        if self.is_px4:
            if not self.server.uploading(MissionType.MISSION):
                self._set_current(seq)
            return
        if self._set_current(seq):
            msg = self._mission_current()
            msg.seq = seq
            self._send(msg, now)

    def _set_current(self, seq: int) -> bool:
        """AP_Mission::set_current_cmd: a stored index (ArduPilot: home, seq 0, is not)."""
        items = self.server.stores[MissionType.MISSION]
        if not 0 <= seq < len(items):
            return False
        if self.is_ardupilot:
            if len(items) <= 1:
                return False
            seq = max(seq, 1)
        self._current_seq = seq
        if self.flight is not None:
            self.flight.set_current(seq)
        return True

    # -- flight ------------------------------------------------------------------------

    def _fly_mission(self, now: float, first_seq: int | None) -> bool:
        """Take off on the stored mission from where the vehicle stands."""
        targets, start, home_ll = self._targets()
        if not targets:
            return False
        self.frame = LocalFrame(home_ll[0], home_ll[1])
        heading = self.config.heading
        if heading is None:
            first = next((t for t in targets if t.has_position), None)
            heading = (
                math.degrees(math.atan2(first.x - start[0], first.y - start[1]))
                if first is not None
                else 0.0
            )
        kwargs = {
            "start": start,
            "heading": heading,
            "speed": self.config.speed,
            "max_turn_rate": self.config.max_turn_rate,
            "home": start,
            "default_radius": self._param("WP_RADIUS", "NAV_ACC_RAD", default=90.0),
            "zones": self._zones(),
            "end_action": "loiter" if self.is_px4 else "rtl",
        }
        # NAVL1_PERIOD / NAVL1_DAMPING (PX4: FW_L1_*) as the parameters now say
        guidance = self.config.guidance
        period = self._param("NAVL1_PERIOD", "FW_L1_PERIOD", default=guidance.period)
        damping = self._param("NAVL1_DAMPING", "FW_L1_DAMPING", default=guidance.damping)
        kwargs["guidance"] = replace(guidance, period=period, damping=damping)
        self.flight = Flight(targets, **kwargs)
        if first_seq is not None and first_seq != targets[0].seq:
            self.flight.set_current(first_seq)
        self._sim_wall = now
        self._sim_debt = 0.0
        self._emit(
            "started",
            f"mission started: {len(targets)} items, {self.config.speed:g} m/s, "
            f"max turn rate {self.config.max_turn_rate:g} deg/s",
            now,
        )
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
        before = flight.heading
        for _ in range(steps):
            for event in flight.step(dt):
                self._flight_event(event, now)
        if steps:
            turn = (flight.heading - before + 180.0) % 360.0 - 180.0
            self._yaw_rate = math.radians(turn) / (steps * dt)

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
        elif event.kind == "finished" and self.flight is not None and self.flight.landed:
            self._landed(event, now)
        elif event.kind == "finished":
            text = b"Mission complete"
            if self.profile.name == "ardupilot-plane" and self._mode == "auto":
                # Plane::exit_mission_callback: "Mission complete, changing mode to RTL"
                self._mode = "rtl"
                text = b"Mission complete, changing mode to RTL"
            elif self.is_px4 and self._mode == "auto":
                self._mode = "loiter"  # PX4: loiter at the last item (NAV_LOITER)
            self._send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, text), now)
            flight = self.flight
            self._emit(
                "finished",
                f"mission finished at t={event.t:.1f} s: {len(flight.reached)} items reached, "
                f"{flight.track.length() / 1000:.1f} km flown",
                now,
            )

    def _landed(self, event, now: float) -> None:
        """Down at the mission's NAV_LAND: disarmed where it stopped, still in AUTO (ArduPlane's
        NAV_LAND never completes; Plane::disarm_if_autoland_complete disarms once landed and
        says "Auto disarmed"; PX4's land detector disarms after COM_DISARM_LAND). The flight
        is kept, so its track and reached items stay readable."""
        self._armed = False
        self._send(
            mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"Auto disarmed"), now
        )
        flight = self.flight
        self._emit(
            "finished",
            f"mission finished at t={event.t:.1f} s: landed, {len(flight.reached)} items "
            f"reached, {flight.track.length() / 1000:.1f} km flown",
            now,
        )
        self._emit("disarmed", "disarmed (landed)", now)

    # -- mission to flight ------------------------------------------------------------

    def _targets(self) -> tuple[list[Target], tuple[float, float], tuple[float, float, float]]:
        """Flight targets (local frame around home), the start point, home (lat, lon, alt)."""
        items = self.server.stores[MissionType.MISSION]
        # The flight starts where the vehicle stands (its own home): ArduPilot keeps the
        # AHRS home whatever was uploaded as seq 0 (AP_Mission::read_cmd_from_storage).
        home = self._home_ll
        if self.is_ardupilot and items:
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
        """GCS_MAVLINK_Plane::base_mode: guided modes report GUIDED|STABILIZE (never
        AUTO_ENABLED), stick mixing MANUAL_INPUT, SAFETY_ARMED when armed, CUSTOM_MODE."""
        f = mavlink
        base = f.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self._mode == "manual":
            base |= f.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        elif self._mode in ("auto", "rtl", "loiter", "guided", "circle"):
            base |= f.MAV_MODE_FLAG_GUIDED_ENABLED | f.MAV_MODE_FLAG_STABILIZE_ENABLED
            base |= f.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            if self.is_px4 and self._mode == "auto":
                base |= f.MAV_MODE_FLAG_AUTO_ENABLED
        else:
            base |= f.MAV_MODE_FLAG_STABILIZE_ENABLED | f.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self._armed:
            base |= f.MAV_MODE_FLAG_SAFETY_ARMED
        status = f.MAV_STATE_ACTIVE if self._armed else f.MAV_STATE_STANDBY
        return f.MAVLink_heartbeat_message(
            self.profile.vehicle_type, self.profile.autopilot, base, self._custom_mode(), status, 3
        )

    def _sys_status(self):
        sensors = (
            mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
            | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
            | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mavlink.MAV_SYS_STATUS_SENSOR_GPS
            | mavlink.MAV_SYS_STATUS_PREARM_CHECK  # healthy: the pre-arm checks pass
        )
        fence = mavlink.MAV_SYS_STATUS_GEOFENCE
        # the fence "sensor": present, enabled once a fence is stored, unhealthy in a breach
        enabled = sensors | (fence if self.server.stores[MissionType.FENCE] else 0)
        breached = self.flight is not None and bool(getattr(self.flight, "breaches", None))
        health = sensors | (0 if breached else fence)
        return mavlink.MAVLink_sys_status_message(
            sensors | fence, enabled, health, 150, 12600, 500, 100, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )

    def _autopilot_version(self):
        caps = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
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
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._position,
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            mavlink.MAVLINK_MSG_ID_VFR_HUD: self._vfr_hud,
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
        return float(lat), float(lon), self.flight.heading, alt

    def _speed_now(self) -> float:
        return self.config.speed if self.flight is not None and not self.flight.landed else 0.0

    def _position(self):
        lat, lon, hdg, rel = self._position_ll()
        home_alt = self._home_ll[2]
        chi = math.radians(hdg)
        v = self._speed_now()
        return mavlink.MAVLink_global_position_int_message(
            self._time_boot_ms(),
            round(lat * 1e7),
            round(lon * 1e7),
            round((home_alt + rel) * 1000),
            round(rel * 1000),
            _clip16(round(v * math.cos(chi) * 100)),  # north, cm/s
            _clip16(round(v * math.sin(chi) * 100)),  # east
            0,
            round(hdg * 100) % 36000,
        )

    def _gps_raw(self):
        lat, lon, hdg, rel = self._position_ll()
        return mavlink.MAVLink_gps_raw_int_message(
            int(max(self._now - self._boot_time, 0.0) * 1e6),
            mavlink.GPS_FIX_TYPE_3D_FIX,
            round(lat * 1e7),
            round(lon * 1e7),
            round((self._home_ll[2] + rel) * 1000),
            121,
            200,
            round(self._speed_now() * 100),
            round(hdg * 100) % 36000,
            10,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def _attitude(self):
        _, _, hdg, _ = self._position_ll()
        rate = self._yaw_rate if self.flight is not None else 0.0
        # a coordinated turn: tan(bank) = V * turn rate / g
        roll = math.atan(self._speed_now() * rate / _G)
        yaw = math.radians((hdg + 180.0) % 360.0 - 180.0)
        return mavlink.MAVLink_attitude_message(self._time_boot_ms(), roll, 0.0, yaw, 0, 0, rate)

    def _vfr_hud(self):
        _, _, hdg, rel = self._position_ll()
        v = self._speed_now()
        throttle = 50 if self.flight is not None else 0
        return mavlink.MAVLink_vfr_hud_message(
            v, v, round(hdg) % 360, throttle, self._home_ll[2] + rel, 0.0
        )

    def _home_position(self):
        lat, lon, alt = self._home_ll
        return mavlink.MAVLink_home_position_message(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0
        )

    def _mission_current(self):
        """GCS_MAVLINK::send_mission_current: total excludes home on ArduPilot;
        mission_mode 1 when the current mode flies the mission."""
        count = len(self.server.stores[MissionType.MISSION])
        total = max(count - 1, 0) if self.is_ardupilot else count
        if count == 0:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif self.flight is None:
            state = mavlink.MISSION_STATE_NOT_STARTED
        elif self.flight.finished:
            state = mavlink.MISSION_STATE_COMPLETE
        elif self._mode == "auto":
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_PAUSED
        mission_mode = 1 if self._mode == "auto" else 0
        return mavlink.MAVLink_mission_current_message(
            self._current_seq, total, state, mission_mode
        )

    def _command_ack(self, command: int, result: int, sender):
        return mavlink.MAVLink_command_ack_message(command, result, 0, 0, sender[0], sender[1])

    def _time_boot_ms(self) -> int:
        return int(max(self._now - self._boot_time, 0.0) * 1000) & 0xFFFFFFFF


def _param_id(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode(errors="replace")
    return str(raw).split("\0", 1)[0]


def _statustext(text: str):
    return mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, text.encode()[:50])


def _statustext_chunks(text: str, ident: int) -> list:
    """``text`` as STATUSTEXT chunks of 50 bytes with ``id`` ``ident`` (MAVLink 2), the
    last one shorter."""
    raw = text.encode()
    parts = [raw[i : i + 50] for i in range(0, len(raw), 50)] or [b""]
    if len(parts[-1]) == 50:
        parts.append(b"")
    return [
        mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, p, ident, k)
        for k, p in enumerate(parts)
    ]


def _single_v2_packet(data: bytes) -> bool:
    """Whether ``data`` is exactly one MAVLink 2 packet (header 10, CRC 2, signature 13)."""
    if len(data) < 12 or data[0] != mavlink.PROTOCOL_MARKER_V2:
        return False
    signed = data[2] & mavlink.MAVLINK_IFLAG_SIGNED
    return len(data) == data[1] + 12 + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if signed else 0)


def _clip16(v: int) -> int:
    return max(-32768, min(32767, v))
