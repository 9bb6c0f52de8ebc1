"""Autopilot profiles: how each autopilot stores what it is sent and hands it back.

One source of truth for both sides: the ground station checks items against a
profile before sending and verifies a download against :meth:`AutopilotProfile.stored`;
the simulated vehicle stores and answers with the same rules.

Every rule is read from the autopilot's own code and names the function it
comes from. Versions read: ArduPilot ``libraries/AP_Mission/AP_Mission.cpp``
(commit 000acc46: ``mavlink_int_to_mission_cmd``, ``mission_cmd_to_mavlink_int``,
``sanity_check_params``, ``read_cmd_from_storage``), ``libraries/GCS_MAVLink/
MissionItemProtocol_Waypoints.cpp`` (08b63b03), ``MissionItemProtocol_Fence.cpp``
(02841dc1), ``MissionItemProtocol_Rally.cpp`` (13c39969); PX4
``src/modules/mavlink/mavlink_mission.cpp`` (``parse_mavlink_mission_item``,
``format_mavlink_mission_item``) and ``mavlink_mission.h``.

Two kinds of answer:

- :meth:`AutopilotProfile.refusal` says why an item cannot be stored as meant:
  what the autopilot answers with an error (UNSUPPORTED, UNSUPPORTED_FRAME,
  INVALID_PARAMn) and also what it would silently change beyond recognition
  (ArduPlane clamps an acceptance radius of 300 m to 255 m; an uploader must not
  let that through, so it is refused here).
- :meth:`AutopilotProfile.stored` is the item as a download returns it: params
  the autopilot does not keep come back 0, whole-number fields truncated,
  frames rewritten, altitudes at the storage resolution.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from mavproto.items import GLOBAL_FRAMES, Command, Frame, MissionItem, MissionType, f32
from mavproto.modes import COPTER_MODES, PLANE_MODES, PX4_AUTO_MISSION
from mavproto.results import MissionResult

# Commands not in mavproto.items.Command that mavplan accepts in files and the
# profiles know (MAV_CMD values, common.xml).
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_LOITER_TO_ALT = 31
DO_JUMP = 177
DO_CHANGE_SPEED = 178
DO_SET_SERVO = 183

MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12

# MAV_TYPE values an ArduPlane build heartbeats with: fixed wing and the VTOL
# types QuadPlane reports. Every other ArduPilot vehicle runs a non-Plane build,
# which takes the ``#else`` branch of mavlink_int_to_mission_cmd (the "copter" rules).
_PLANE_TYPES = frozenset({1, 19, 20, 21, 22, 23, 24, 25})

_INT32 = (-(2**31), 2**31 - 1)
_F32_MAX = 3.4028234663852886e38

_PARAMS = ("param1", "param2", "param3", "param4")


def _trunc_u(value: float) -> int:
    """C's float -> unsigned integer conversion for in-range values (truncation toward 0)."""
    return int(value) if value > 0 else 0


def encoding_refusal(item: MissionItem) -> str | None:
    """Why ``item`` cannot be put into a MISSION_ITEM_INT at all, or None.

    MISSION_ITEM_INT carries command uint16, frame/current/autocontinue uint8,
    params and z float32, x/y int32 (degE7 for global frames, else m * 1e4).
    Non-finite positions and params (NaN is allowed only in param4, which the
    MAVLink spec uses for "keep the current yaw") are refused too.
    """
    if not 0 <= int(item.command) <= 65535:
        return f"command {item.command} does not fit MISSION_ITEM_INT (0..65535)"
    for name in ("frame", "current", "autocontinue"):
        value = int(getattr(item, name))
        if not 0 <= value <= 255:
            return f"{name} {value} does not fit MISSION_ITEM_INT (0..255)"
    for name in (*_PARAMS, "z"):
        value = float(getattr(item, name))
        if math.isnan(value) and name == "param4":
            continue
        if not math.isfinite(value) or abs(value) > _F32_MAX:
            return f"{name} {value:g} is not a finite float32"
    for name, limit in (("x", 90.0), ("y", 180.0)):
        value = float(getattr(item, name))
        if not math.isfinite(value):
            return f"{name} {value:g} is not finite"
        if item.is_global and abs(value) > limit:
            what = "latitude" if name == "x" else "longitude"
            return f"{name} ({what}) {value:.7f} is outside -{limit:g}..{limit:g} degrees"
        wire = item.wire_x if name == "x" else item.wire_y
        if not _INT32[0] <= wire <= _INT32[1]:
            return f"{name} {value:g} does not fit MISSION_ITEM_INT's int32"
    return None


def on_wire(item: MissionItem) -> MissionItem:
    """``item`` after a trip through MISSION_ITEM_INT (float32 params and z, int32 x/y)."""
    back = {name: f32(getattr(item, name)) for name in (*_PARAMS, "z")}
    return MissionItem.from_wire(
        seq=item.seq,
        command=item.command,
        frame=item.frame,
        current=item.current,
        autocontinue=item.autocontinue,
        x=item.wire_x,
        y=item.wire_y,
        mission_type=item.mission_type,
        **back,
    )


@dataclass(frozen=True)
class Problem:
    """Why an item cannot be stored as meant.

    ``result`` is what the autopilot answers (MISSION_ACK), or None where it
    accepts the item and silently changes it (a clamp): the simulator then
    stores :meth:`AutopilotProfile.stored`, an uploader still refuses.
    """

    text: str
    result: MissionResult | None


# A per-command rule: (item already on the wire) -> (problem or None, stored item).
Rule = Callable[[MissionItem], tuple[Problem | None, MissionItem]]


@dataclass(frozen=True)
class AutopilotProfile:
    """What one autopilot does with mission items and how it runs the protocol."""

    name: str  # "ardupilot-plane" | "ardupilot-copter" | "px4" | "generic"
    home_at_seq0: bool  # ArduPilot: seq 0 is home; PX4: seq 0 is the first real item
    request_message: str  # "MISSION_REQUEST" (ArduPilot queued_request_send) or "..._INT"
    resend_interval_s: float  # vehicle re-request interval during an upload
    upload_timeout_s: float  # vehicle gives up (OPERATION_CANCELLED) after this
    capacity: Mapping[MissionType, int]
    autopilot: int  # MAV_AUTOPILOT the vehicle heartbeats with
    vehicle_type: int  # MAV_TYPE it heartbeats with (simulator default)
    # (mission_type, command) -> rule; a command missing here is UNSUPPORTED.
    rules: Mapping[tuple[int, int], Rule] = field(repr=False, default_factory=dict)
    # Without rules every encodable item is stored exactly as sent.
    faithful: bool = False
    # The autopilot's own name for messages ("ArduPlane", "PX4").
    label: str = ""
    # HEARTBEAT custom_mode in AUTO (mission) mode, None if unknown: ArduPlane
    # Mode::Number::AUTO 10, ArduCopter AUTO 3, PX4 main mode AUTO (4) << 16 with
    # sub mode MISSION (4) << 24 (px4_custom_mode.h).
    auto_custom_mode: int | None = None

    def set_mode_params(self) -> tuple[float, float, float] | None:
        """MAV_CMD_DO_SET_MODE params 1..3 for AUTO: base mode CUSTOM_MODE_ENABLED, then
        ArduPilot's mode number, or PX4's main and sub mode."""
        if self.auto_custom_mode is None:
            return None
        if self.autopilot == MAV_AUTOPILOT_PX4:
            mode = self.auto_custom_mode
            return (1.0, float((mode >> 16) & 0xFF), float((mode >> 24) & 0xFF))
        return (1.0, float(self.auto_custom_mode), 0.0)

    def refusal(self, item: MissionItem, mission_type: MissionType) -> str | None:
        """Why this autopilot cannot store ``item`` (names field and limit), or None."""
        problem = self.problem(item, mission_type)
        return None if problem is None else problem.text

    def vehicle_result(self, item: MissionItem, mission_type: MissionType) -> MissionResult:
        """What the autopilot answers to ``item`` arriving in an upload: ACCEPTED (it
        stores :meth:`stored`, perhaps clamped) or the MISSION_ACK error it sends."""
        problem = self.problem(item, mission_type)
        if problem is None or problem.result is None:
            return MissionResult.ACCEPTED
        return problem.result

    def problem(self, item: MissionItem, mission_type: MissionType) -> Problem | None:
        """The :class:`Problem` with ``item`` for this autopilot, or None."""
        text = encoding_refusal(item)
        if text is not None:
            return Problem(text, MissionResult.INVALID)
        if self.faithful:
            return None
        rule = self.rules.get((int(mission_type), int(item.command)))
        if rule is None:
            return Problem(
                f"command {int(item.command)} is not supported by {self.label} in a "
                f"{MissionType(int(mission_type)).name} list (MAV_MISSION_UNSUPPORTED)",
                MissionResult.UNSUPPORTED,
            )
        problem, _ = rule(on_wire(item))
        return problem

    def stored(self, item: MissionItem, mission_type: MissionType) -> MissionItem:
        """The item as this autopilot hands it back on download (params kept/dropped/clamped/
        rounded, frame and position on return, altitude resolution).

        Defined for items :meth:`refusal` accepts; the seq is kept and ``current``
        is 0 (the vehicle sets it for its active item; verification ignores it).
        For ArduPilot seq 0 of a MISSION is the vehicle's home: the result holds the
        sent position as home would hold it (see :attr:`home_at_seq0`).
        """
        wire = on_wire(replace(item, mission_type=int(mission_type)))
        if self.faithful:
            return wire
        rule = self.rules.get((int(mission_type), int(item.command)))
        if rule is None:
            raise ValueError(f"{self.name}: command {item.command} is not stored (see refusal)")
        if self.home_at_seq0 and mission_type == MissionType.MISSION and item.seq == 0:
            return _ardupilot_home(wire)
        _, out = rule(wire)
        return replace(out, seq=item.seq, current=0, mission_type=int(mission_type))

    def sequence_refusal(
        self, items: Sequence[MissionItem], mission_type: MissionType
    ) -> str | None:
        """Why the list as a whole cannot be stored (e.g. an incomplete fence polygon), or None.

        ArduPilot checks a fence when the upload completes (write_fence) and answers
        MAV_MISSION_ERROR to the last item; a simulator does the same.
        """
        if self.faithful or mission_type != MissionType.FENCE:
            return None
        return _fence_sequence_refusal(items, self.label)

    def to_send(self, item: MissionItem) -> MissionItem:
        """``item`` as a ground station should send it to this autopilot.

        PX4 takes commands without a position only in MAV_FRAME_MISSION
        (``parse_mavlink_mission_item``: RTL in a global frame is UNSUPPORTED),
        so they go in frame 2 (DO_LAND_START without the position ArduPilot keeps
        with it); other items, and other autopilots, unchanged.
        """
        if self.name == "px4" and item.command in _PX4_FRAME_MISSION_COMMANDS:
            if item.command in _PX4_DROP_POSITION:
                return replace(item, frame=Frame.MISSION, x=0.0, y=0.0, z=0.0)
            return replace(item, frame=Frame.MISSION)
        return item


# -- ArduPilot --------------------------------------------------------------------------

# AP_Mission::mavlink_int_to_mission_cmd: frames a located command may use, and the
# relative_alt / terrain_alt flags they set; mission_cmd_to_mavlink_int returns
# frame 3 for relative, 10 for terrain, 0 otherwise.
_AP_FRAME_BACK = {
    Frame.MISSION: Frame.GLOBAL,
    Frame.GLOBAL: Frame.GLOBAL,
    Frame.GLOBAL_INT: Frame.GLOBAL,
    Frame.GLOBAL_RELATIVE_ALT: Frame.GLOBAL_RELATIVE_ALT,
    Frame.GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE_ALT,
    Frame.GLOBAL_TERRAIN_ALT: Frame.GLOBAL_TERRAIN_ALT,
    Frame.GLOBAL_TERRAIN_ALT_INT: Frame.GLOBAL_TERRAIN_ALT,
}
LOCATION_ALT_MAX_M = 83000  # AP_Common/Location.h: alt is 24-bit centimetres


def _ap_alt(z: float) -> float:
    """Altitude after ArduPilot storage: ``alt = packet.z * 100.0f`` into int32 cm
    (truncated), back as ``alt / 100.0f`` (mavlink_int_to_mission_cmd / mission_cmd_to_mavlink_int).
    """
    cm = int(f32(f32(z) * 100.0))  # float -> int32 truncates toward zero
    return f32(cm / 100.0)


def _ap_location(item: MissionItem) -> Problem | None:
    """AP_Mission::mavlink_int_to_mission_cmd, "copy location": range and frame checks."""
    if abs(item.wire_x) > 900000000:  # check_lat
        return Problem(
            f"x (latitude) {item.x:.7f} is outside -90..90 (MAV_MISSION_INVALID_PARAM5_X)",
            MissionResult.INVALID_PARAM5_X,
        )
    if abs(item.wire_y) > 1800000000:  # check_lng
        return Problem(
            f"y (longitude) {item.y:.7f} is outside -180..180 (MAV_MISSION_INVALID_PARAM6_Y)",
            MissionResult.INVALID_PARAM6_Y,
        )
    if math.isnan(item.z) or abs(item.z) >= LOCATION_ALT_MAX_M:
        return Problem(
            f"z {item.z:g} m is outside +-{LOCATION_ALT_MAX_M} m (MAV_MISSION_INVALID_PARAM7)",
            MissionResult.INVALID_PARAM7,
        )
    if int(item.frame) not in _AP_FRAME_BACK:
        return Problem(
            f"frame {int(item.frame)} is not supported (MAV_MISSION_UNSUPPORTED_FRAME)",
            MissionResult.UNSUPPORTED_FRAME,
        )
    return None


def _ap_nan_check(item: MissionItem) -> Problem | None:
    """AP_Mission::sanity_check_params: no inf param; NaN only in param4 of
    NAV_WAYPOINT, NAV_LAND, NAV_TAKEOFF."""
    nan_ok_p4 = item.command in (Command.NAV_WAYPOINT, Command.NAV_LAND, Command.NAV_TAKEOFF)
    for i, name in enumerate(_PARAMS, start=1):
        value = getattr(item, name)
        if math.isinf(value) or (math.isnan(value) and not (i == 4 and nan_ok_p4)):
            return Problem(
                f"{name} {value:g} is not allowed (MAV_MISSION_INVALID_PARAM{i})",
                MissionResult(MissionResult.INVALID_PARAM1 + i - 1),
            )
    return None


def _uint_field(item: MissionItem, name: str, what: str, limit: int) -> Problem | None:
    """A param ArduPilot stores as an unsigned integer of at most ``limit``.

    Above it the value is clamped (NAV_WAYPOINT's MIN(0xFF, ...)) or cut by the
    bit packing (LOITER_TURNS); below 0 the C conversion is undefined. Either way
    the vehicle would not fly what was meant, so an uploader refuses it.
    """
    value = getattr(item, name)
    if math.isnan(value):
        return None
    if value < 0 or value > limit:
        return Problem(
            f"{name} ({what}) {value:g} is outside 0..{limit} that ArduPilot stores", None
        )
    return None


def _ap_located(
    params: Callable[[MissionItem], dict[str, float]],
    checks: Callable[[MissionItem], Problem | None] = lambda it: None,
) -> Rule:
    """A command ArduPilot stores with its location (AP_Mission::stored_in_location)."""

    def rule(item: MissionItem) -> tuple[Problem | None, MissionItem]:
        problem = _ap_nan_check(item) or _ap_location(item) or checks(item)
        back = {name: 0.0 for name in _PARAMS}
        if problem is None or problem.result is None:
            back.update({k: f32(v) for k, v in params(item).items()})
        frame = _AP_FRAME_BACK.get(int(item.frame), Frame.GLOBAL)
        fits = not math.isnan(item.z) and abs(item.z) < LOCATION_ALT_MAX_M
        out = replace(
            item,
            frame=frame,
            autocontinue=1,  # MissionItemProtocol_Waypoints::get_item sets it to 1
            z=_ap_alt(item.z) if fits else item.z,
            **back,
        )
        return problem, out

    return rule


def _ap_no_location(
    params: Callable[[MissionItem], dict[str, float]],
    checks: Callable[[MissionItem], Problem | None] = lambda it: None,
) -> Rule:
    """A command with no location: it comes back frame 0 with x, y, z 0
    (mission_cmd_to_mavlink_int leaves them as the zeroed packet has them)."""

    def rule(item: MissionItem) -> tuple[Problem | None, MissionItem]:
        problem = _ap_nan_check(item) or checks(item)
        back = {name: 0.0 for name in _PARAMS}
        if problem is None or problem.result is None:
            back.update({k: f32(v) for k, v in params(item).items()})
        out = replace(item, frame=Frame.GLOBAL, autocontinue=1, x=0.0, y=0.0, z=0.0, **back)
        return problem, out

    return rule


def _sign(value: float) -> float:
    return -1.0 if value < 0 else 1.0


# NAV_WAYPOINT, ArduPlane: acceptance radius (param2) and pass-by distance (param3)
# as whole metres, each MIN(0xFF, ...) into one uint16 p1; param1, param4 not kept.
_AP_PLANE_WAYPOINT = _ap_located(
    lambda it: {
        "param2": min(255, _trunc_u(it.param2)),
        "param3": min(255, _trunc_u(it.param3)),
    },
    lambda it: (
        _uint_field(it, "param2", "acceptance radius, m", 255)
        or _uint_field(it, "param3", "pass-by distance, m", 255)
    ),
)
# NAV_WAYPOINT, other builds: only the delay (param1, whole seconds, uint16 p1).
_AP_OTHER_WAYPOINT = _ap_located(
    lambda it: {"param1": _trunc_u(it.param1)},
    lambda it: _uint_field(it, "param1", "delay, s", 65535),
)


def _do_jump_checks(item: MissionItem) -> Problem | None:
    """DO_JUMP's target must be an item (not 0) and its repeat count an int16."""
    if problem := _uint_field(item, "param1", "target item", 65535):
        return problem
    if int(item.param1) == 0:
        return Problem(
            "param1 (target item) 0 is not allowed (MAV_MISSION_ERROR)", MissionResult.ERROR
        )
    if not -32768 <= item.param2 <= 32767:
        return Problem(f"param2 (repeat count) {item.param2:g} is outside -32768..32767", None)
    return None


# The mission commands ArduPilot stores as mavplan sends them, other than NAV_WAYPOINT
# (AP_Mission::mavlink_int_to_mission_cmd and back, mission_cmd_to_mavlink_int).
_AP_MISSION_RULES: dict[int, Rule] = {
    # NAV_LOITER_UNLIM: p1 = fabsf(param3) (uint16 radius), loiter_ccw = param3 < 0;
    # back as param3 = +-p1.
    Command.NAV_LOITER_UNLIM: _ap_located(
        lambda it: {"param3": _sign(it.param3) * _trunc_u(abs(it.param3))},
        lambda it: _uint_field(replace(it, param3=abs(it.param3)), "param3", "radius, m", 65535),
    ),
    # NAV_LOITER_TURNS: turns in the low byte, |radius| in the high byte of p1;
    # loiter_xtrack = param4 > 0. Back: param1 turns, param3 +-radius, param4 0/1.
    NAV_LOITER_TURNS: _ap_located(
        lambda it: {
            "param1": _trunc_u(it.param1),
            "param3": _sign(it.param3) * _trunc_u(abs(it.param3)),
            "param4": 1.0 if it.param4 > 0 else 0.0,
        },
        lambda it: (
            _uint_field(it, "param1", "turns", 255)
            or _uint_field(replace(it, param3=abs(it.param3)), "param3", "radius, m", 255)
        ),
    ),
    # NAV_LOITER_TIME: p1 = param1 (uint16 s); ccw = param3 < 0 back as param3 -1/+1;
    # xtrack = param4 > 0; param2 not kept.
    NAV_LOITER_TIME: _ap_located(
        lambda it: {
            "param1": _trunc_u(it.param1),
            "param3": _sign(it.param3),
            "param4": 1.0 if it.param4 > 0 else 0.0,
        },
        lambda it: _uint_field(it, "param1", "time, s", 65535),
    ),
    # NAV_RETURN_TO_LAUNCH: nothing stored, no location.
    Command.NAV_RETURN_TO_LAUNCH: _ap_no_location(lambda it: {}),
    # NAV_LAND: p1 = param1 (abort altitude, uint16 m); param4 back as -1/+1
    # (loiter_ccw = is_negative(param4)).
    Command.NAV_LAND: _ap_located(
        lambda it: {"param1": _trunc_u(it.param1), "param4": _sign(it.param4)},
        lambda it: _uint_field(it, "param1", "abort altitude, m", 65535),
    ),
    # NAV_TAKEOFF: p1 = param1 (minimum pitch, uint16 deg); nothing else.
    Command.NAV_TAKEOFF: _ap_located(
        lambda it: {"param1": _trunc_u(it.param1)},
        lambda it: _uint_field(it, "param1", "minimum pitch, deg", 65535),
    ),
    # NAV_LOITER_TO_ALT: p1 = fabsf(param2) radius, ccw = param2 < 0; xtrack param4 > 0.
    NAV_LOITER_TO_ALT: _ap_located(
        lambda it: {
            "param2": _sign(it.param2) * _trunc_u(abs(it.param2)),
            "param4": 1.0 if it.param4 > 0 else 0.0,
        },
        lambda it: _uint_field(replace(it, param2=abs(it.param2)), "param2", "radius, m", 65535),
    ),
    # DO_LAND_START: nothing in p1, but stored with its location (AP_Mission::
    # stored_in_location; mavlink_int_to_mission_cmd "case MAV_CMD_DO_LAND_START: break",
    # mission_cmd_to_mavlink_int gives params 0); jump_to_landing_sequence uses the location.
    Command.DO_LAND_START: _ap_located(lambda it: {}),
    # DO_JUMP: target uint16 (param1), num_times int16 (param2); target 0 is an ERROR
    # (MissionItemProtocol_Waypoints::append_item).
    DO_JUMP: _ap_no_location(
        lambda it: {"param1": _trunc_u(it.param1), "param2": float(int(it.param2))},
        _do_jump_checks,
    ),
    # DO_CHANGE_SPEED: speed_type uint8 (param1), target_ms float (param2),
    # throttle_pct (param3, whole percent).
    DO_CHANGE_SPEED: _ap_no_location(
        lambda it: {
            "param1": _trunc_u(it.param1),
            "param2": it.param2,
            "param3": _trunc_u(it.param3),
        },
        lambda it: (
            _uint_field(it, "param1", "speed type", 255)
            or _uint_field(it, "param3", "throttle, %", 100)
        ),
    ),
    # DO_SET_SERVO: channel uint8 (param1), pwm uint16 (param2).
    DO_SET_SERVO: _ap_no_location(
        lambda it: {"param1": _trunc_u(it.param1), "param2": _trunc_u(it.param2)},
        lambda it: (
            _uint_field(it, "param1", "servo channel", 255)
            or _uint_field(it, "param2", "PWM, us", 65535)
        ),
    ),
}


def _ap_mission_rules(plane: bool) -> dict[int, Rule]:
    """Every MISSION command ArduPilot (Plane, or another build) stores, by command."""
    return {Command.NAV_WAYPOINT: _AP_PLANE_WAYPOINT if plane else _AP_OTHER_WAYPOINT} | (
        _AP_MISSION_RULES
    )


def _ardupilot_home(item: MissionItem) -> MissionItem:
    """Seq 0 as ArduPilot hands it back: AP_Mission::read_cmd_from_storage returns
    NAV_WAYPOINT with the vehicle's home (AHRS home, absolute altitude, p1 0) whatever
    was uploaded there. Modelled as home = the sent position at storage resolution."""
    return replace(
        item,
        seq=0,
        command=Command.NAV_WAYPOINT,
        frame=Frame.GLOBAL,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        z=_ap_alt(item.z),
    )


# MissionItemProtocol_Fence::convert_MISSION_ITEM_INT_to_AC_PolyFenceItem: accepted frames.
_AP_FENCE_FRAMES = frozenset(
    {
        Frame.GLOBAL,
        Frame.GLOBAL_INT,
        Frame.GLOBAL_RELATIVE_ALT,
        Frame.GLOBAL_RELATIVE_ALT_INT,
        Frame.GLOBAL_TERRAIN_ALT,
        Frame.GLOBAL_TERRAIN_ALT_INT,
    }
)
_POLYGON = (Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION, Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
_CIRCLE = (Command.NAV_FENCE_CIRCLE_INCLUSION, Command.NAV_FENCE_CIRCLE_EXCLUSION)


def _ap_fence_rule(item: MissionItem) -> tuple[Problem | None, MissionItem]:
    """Fence item in (convert_MISSION_ITEM_INT_to_AC_PolyFenceItem) and back out
    (get_item_as_mission_item: frame 0, z 0, autocontinue 0, param1 = vertex count,
    circle radius or 0, other params 0)."""
    problem = None
    if int(item.frame) not in _AP_FENCE_FRAMES:
        problem = Problem(
            f"frame {int(item.frame)} is not supported for fence items (UNSUPPORTED_FRAME)",
            MissionResult.UNSUPPORTED_FRAME,
        )
    elif not math.isfinite(item.param1):
        problem = Problem(
            f"param1 {item.param1:g} is not finite (MAV_MISSION_INVALID_PARAM1)",
            MissionResult.INVALID_PARAM1,
        )
    elif item.command in _POLYGON and not 0 <= item.param1 <= 255:
        problem = Problem(
            f"param1 (vertex count) {item.param1:g} is outside 0..255 (INVALID_PARAM1)",
            MissionResult.INVALID_PARAM1,
        )
    elif item.command in _CIRCLE and item.param1 <= 0:
        # accepted here; AC_PolyFence_loader rejects a circle of radius <= 0 on write
        problem = Problem(
            f"param1 (circle radius) {item.param1:g} m must be above 0", MissionResult.ERROR
        )
    if item.command in _POLYGON:
        p1 = float(_trunc_u(item.param1))  # static_cast<uint8_t>
    elif item.command in _CIRCLE:
        p1 = f32(item.param1)  # AC_PolyFenceItem::radius (float)
    else:
        p1 = 0.0  # return point
    out = replace(
        item,
        frame=Frame.GLOBAL,
        autocontinue=0,
        param1=p1,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        z=0.0,
    )
    return problem, out


def _fence_sequence_refusal(items: Sequence[MissionItem], label: str) -> str | None:
    """A fence list the autopilot cannot use: polygons whose vertices do not come as
    ``param1`` consecutive items of the same kind, or with fewer than 3 vertices
    (AC_PolyFence_loader::validate_fence, run by write_fence at the end of the upload:
    MAV_MISSION_ERROR), or more than one return point."""
    i = 0
    returns = 0
    while i < len(items):
        item = items[i]
        if item.command in _POLYGON:
            n = int(item.param1)
            if n < 3:
                return f"{label}: fence item {i}: a polygon needs 3 or more vertices, param1 is {n}"
            group = items[i : i + n]
            if len(group) < n or any(
                g.command != item.command or int(g.param1) != n for g in group
            ):
                return f"{label}: fence item {i}: polygon of {n} vertices is not {n} items in a row"
            i += n
            continue
        if item.command == Command.NAV_FENCE_RETURN_POINT:
            returns += 1
            if returns > 1:
                return f"{label}: fence item {i}: a second return point"
        i += 1
    return None


def _ap_rally_rule(item: MissionItem) -> tuple[Problem | None, MissionItem]:
    """MissionItemProtocol_Rally: frame 3 or 6 only, lat/lon checked, alt int16 metres;
    back as frame 3, params 0, autocontinue 0 (get_item fills only frame, command, x, y, z)."""
    problem = None
    if int(item.frame) not in (Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT):
        problem = Problem(
            f"frame {int(item.frame)} is not supported for rally points (frame 3 or 6)",
            MissionResult.UNSUPPORTED_FRAME,
        )
    elif abs(item.wire_x) > 900000000:
        problem = Problem(
            f"x (latitude) {item.x:.7f} is outside -90..90 (INVALID_PARAM5_X)",
            MissionResult.INVALID_PARAM5_X,
        )
    elif abs(item.wire_y) > 1800000000:
        problem = Problem(
            f"y (longitude) {item.y:.7f} is outside -180..180 (INVALID_PARAM6_Y)",
            MissionResult.INVALID_PARAM6_Y,
        )
    elif not -32768 <= item.z <= 32767:
        problem = Problem(
            f"z {item.z:g} m is outside -32768..32767 (MAV_MISSION_INVALID_PARAM7)",
            MissionResult.INVALID_PARAM7,
        )
    out = replace(
        item,
        frame=Frame.GLOBAL_RELATIVE_ALT,
        autocontinue=0,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        z=float(int(item.z)) if -32768 <= item.z <= 32767 else item.z,  # RallyLocation::alt int16
    )
    return problem, out


def _ardupilot_rules(plane: bool) -> dict[tuple[int, int], Rule]:
    rules: dict[tuple[int, int], Rule] = {
        (MissionType.MISSION, cmd): rule for cmd, rule in _ap_mission_rules(plane).items()
    }
    for cmd in (*_POLYGON, *_CIRCLE, Command.NAV_FENCE_RETURN_POINT):
        rules[(MissionType.FENCE, cmd)] = _ap_fence_rule
    rules[(MissionType.RALLY, Command.NAV_RALLY_POINT)] = _ap_rally_rule
    return rules


# -- PX4 --------------------------------------------------------------------------------

# parse_mavlink_mission_item: global frames (the _INT ones in int mode, which
# MISSION_ITEM_INT is); terrain frames are UNSUPPORTED_FRAME.
_PX4_GLOBAL = frozenset(
    {Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT}
)
_PX4_FRAME_MISSION_COMMANDS = frozenset(
    {Command.NAV_RETURN_TO_LAUNCH, DO_JUMP, DO_CHANGE_SPEED, Command.DO_LAND_START}
)
# ... of which these are sent without the position other autopilots store with them: in
# MAV_FRAME_MISSION x/y are not a position (parse_mavlink_mission_item copies them into
# params[4..5]), and PX4 locates DO_LAND_START by the landing after it.
_PX4_DROP_POSITION = frozenset({Command.DO_LAND_START})


def _deg_wrap(value: float) -> float:
    """param4 (yaw, deg) after ``wrap_2pi(math::radians(p4))`` and ``math::degrees`` in float."""
    if math.isnan(value):
        return value
    rad = f32(f32(value) * f32(math.pi / 180.0))
    two_pi = f32(2 * math.pi)
    wrapped = f32(rad - two_pi * math.floor(rad / two_pi)) if not 0 <= rad < two_pi else rad
    return f32(wrapped * f32(180.0 / math.pi))


def _px4_located(params: Callable[[MissionItem], dict[str, float]]) -> Rule:
    """A command PX4 takes in a global frame. format_mavlink_mission_item returns it in
    GLOBAL_INT (5) or GLOBAL_RELATIVE_ALT_INT (6) when asked with MISSION_REQUEST_INT,
    params not kept as 0, altitude as float32, autocontinue as the bool it stored."""

    def rule(item: MissionItem) -> tuple[Problem | None, MissionItem]:
        problem = None
        if int(item.frame) not in _PX4_GLOBAL:
            problem = Problem(
                f"frame {int(item.frame)} is not supported by PX4 for command "
                f"{int(item.command)} (MAV_MISSION_UNSUPPORTED_FRAME)",
                MissionResult.UNSUPPORTED_FRAME
                if item.frame != Frame.MISSION
                else MissionResult.UNSUPPORTED,
            )
        relative = int(item.frame) in (Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT)
        back = {name: 0.0 for name in _PARAMS}
        back.update({k: f32(v) for k, v in params(item).items()})
        out = replace(
            item,
            frame=Frame.GLOBAL_RELATIVE_ALT_INT if relative else Frame.GLOBAL_INT,
            autocontinue=int(bool(item.autocontinue)),
            **back,
        )
        return problem, out

    return rule


def _px4_frame_mission(params: Callable[[MissionItem], dict[str, float]] | None = None) -> Rule:
    """A command PX4 takes only in MAV_FRAME_MISSION: params[0..6] copied, x/y back
    as round(params[4/5]) (int mode), frame 2."""

    def rule(item: MissionItem) -> tuple[Problem | None, MissionItem]:
        problem = None
        if int(item.frame) != Frame.MISSION:
            # in a global frame the command is not in parse_mavlink_mission_item's list
            problem = Problem(
                f"frame {int(item.frame)} is not supported by PX4 for command "
                f"{int(item.command)}: it takes frame 2 (MAV_FRAME_MISSION)",
                MissionResult.UNSUPPORTED
                if int(item.frame) in _PX4_GLOBAL
                else MissionResult.UNSUPPORTED_FRAME,
            )
        extra = {k: f32(v) for k, v in params(item).items()} if params else {}
        out = replace(item, autocontinue=int(bool(item.autocontinue)), **extra)
        return problem, out

    return rule


def _px4_rules() -> dict[tuple[int, int], Rule]:
    m, f, r = MissionType.MISSION, MissionType.FENCE, MissionType.RALLY
    bool_ = lambda v: 1.0 if v > 0 else 0.0  # noqa: E731 - PX4 stores these as bool
    rules: dict[tuple[int, int], Rule] = {
        # NAV_WAYPOINT: time_inside (param1), acceptance_radius (param2), yaw (param4);
        # pass-by (param3) is not kept.
        (m, Command.NAV_WAYPOINT): _px4_located(
            lambda it: {"param1": it.param1, "param2": it.param2, "param4": _deg_wrap(it.param4)}
        ),
        # NAV_LOITER_UNLIM: loiter_radius (param3), yaw (param4).
        (m, Command.NAV_LOITER_UNLIM): _px4_located(
            lambda it: {"param3": it.param3, "param4": _deg_wrap(it.param4)}
        ),
        # NAV_LOITER_TIME: time_inside, force_heading (param2 > 0), radius, exit xtrack.
        (m, NAV_LOITER_TIME): _px4_located(
            lambda it: {
                "param1": it.param1,
                "param2": bool_(it.param2),
                "param3": it.param3,
                "param4": bool_(it.param4),
            }
        ),
        # NAV_LAND: land_precision (param2), yaw (param4); abort altitude not kept.
        (m, Command.NAV_LAND): _px4_located(
            lambda it: {"param2": it.param2, "param4": _deg_wrap(it.param4)}
        ),
        # NAV_TAKEOFF: only yaw (param4); the minimum pitch (param1) is not kept.
        (m, Command.NAV_TAKEOFF): _px4_located(lambda it: {"param4": _deg_wrap(it.param4)}),
        # NAV_LOITER_TO_ALT: force_heading (param1 > 0), radius (param2), xtrack (param4 > 0).
        (m, NAV_LOITER_TO_ALT): _px4_located(
            lambda it: {
                "param1": bool_(it.param1),
                "param2": it.param2,
                "param4": bool_(it.param4),
            }
        ),
        # MAV_FRAME_MISSION commands: everything kept; DO_JUMP's index and repeat count
        # as integers.
        (m, Command.NAV_RETURN_TO_LAUNCH): _px4_frame_mission(),
        (m, DO_CHANGE_SPEED): _px4_frame_mission(),
        # DO_LAND_START: MAV_FRAME_MISSION only; FeasibilityChecker::checkFixedWingLanding
        # wants at most one, before the item before NAV_LAND.
        (m, Command.DO_LAND_START): _px4_frame_mission(),
        (m, DO_JUMP): _px4_frame_mission(
            lambda it: {"param1": float(int(it.param1)), "param2": float(int(it.param2))}
        ),
    }
    # Fence items: their own rule (stored as mission_fence_point_s, see _px4_fence).
    for cmd in (*_POLYGON, *_CIRCLE, Command.NAV_FENCE_RETURN_POINT):
        rules[(f, cmd)] = _px4_fence
    # Rally point: stored as the whole mission_item_s
    # (MavlinkMissionManager::handle_mission_item_both, MAV_MISSION_TYPE_RALLY), so it comes
    # back through format_mavlink_mission_item like a mission item: frame 5 or 6 as sent,
    # autocontinue as sent, no params (PX4 SITL: frame 6 autocontinue 1 and frame 5
    # autocontinue 0 come back as sent).
    rules[(r, Command.NAV_RALLY_POINT)] = _px4_located(lambda it: {})
    return rules


def _px4_fence(item: MissionItem) -> tuple[Problem | None, MissionItem]:
    """A fence item on PX4. In: parse_mavlink_mission_item (global frames only;
    vertex_count = (uint16_t)(param1 + 0.5f), circle_radius = param1), then
    MavlinkMissionManager::handle_mission_item_both keeps only nav_cmd, lat, lon, alt,
    frame and vertex_count or circle_radius in a mission_fence_point_s, and answers a
    polygon vertex with vertex_count < 3 MAV_MISSION_ERROR ("Fence: too few vertices").
    Out: MavlinkMissionManager::send_mission_item fills a zeroed mission_item_s from it, so
    format_mavlink_mission_item hands back frame GLOBAL_INT (5) whatever was sent
    (altitude_is_relative is 0), the altitude as sent, autocontinue 0, param1 the vertex
    count or circle radius (0 for a return point), other params 0. PX4 SITL (v1.17, SIH)
    hands back exactly this; ``autocontinue 1`` sent comes back 0."""
    problem, _ = _px4_located(lambda it: {})(item)
    if problem is None and item.command in _POLYGON:
        count = _trunc_u(f32(item.param1 + 0.5)) if math.isfinite(item.param1) else 0
        if count < 3:
            problem = Problem(
                f"param1 (vertex count) {item.param1:g} is below 3: PX4 answers "
                "MAV_MISSION_ERROR (Fence: too few vertices)",
                MissionResult.ERROR,
            )
    if item.command in _POLYGON:
        p1 = float(_trunc_u(f32(item.param1 + 0.5))) if math.isfinite(item.param1) else 0.0
    elif item.command in _CIRCLE:
        p1 = f32(item.param1)
    else:
        p1 = 0.0  # the return point: format_mavlink_mission_item sets no param
    out = replace(
        item,
        frame=Frame.GLOBAL_INT,
        autocontinue=0,
        param1=p1,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        z=f32(item.z),
    )
    return problem, out


# -- the profiles -----------------------------------------------------------------------

# ArduPilot capacities depend on the board's storage: AP_Mission::num_commands_max is
# (mission storage - 4) / 15 bytes (724 is the figure usually quoted for 16 KiB boards;
# not re-derived here), AC_PolyFence_loader::max_items says "84 items on PixHawk", and
# 30 rally points. Small values make the simulator's NO_SPACE no kinder than a real board.
_AP_CAPACITY = MappingProxyType(
    {MissionType.MISSION: 724, MissionType.FENCE: 84, MissionType.RALLY: 30}
)
# PX4 MavlinkMissionManager MAX_COUNT: DM_KEY_WAYPOINTS_OFFBOARD_0_MAX (NUM_MISSIONS_SUPPORTED,
# 2000), DM_KEY_FENCE_POINTS_MAX - 1 = 63, DM_KEY_SAFE_POINTS_MAX - 1 = 7 (dataman.h).
_PX4_CAPACITY = MappingProxyType(
    {MissionType.MISSION: 2000, MissionType.FENCE: 63, MissionType.RALLY: 7}
)

_ARDUPILOT_TIMING = {
    # MissionItemProtocol::queued_request_send asks with MISSION_REQUEST; update()
    # re-requests after 1 s (plus stream slowdown) and cancels the upload after 8 s
    # without an item (upload_timeout_ms) with OPERATION_CANCELLED.
    "request_message": "MISSION_REQUEST",
    "resend_interval_s": 1.0,
    "upload_timeout_s": 8.0,
}

ARDUPILOT_PLANE = AutopilotProfile(
    name="ardupilot-plane",
    home_at_seq0=True,
    capacity=_AP_CAPACITY,
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type=1,  # MAV_TYPE_FIXED_WING
    rules=MappingProxyType(_ardupilot_rules(plane=True)),
    label="ArduPlane",
    auto_custom_mode=PLANE_MODES["auto"],
    **_ARDUPILOT_TIMING,
)
ARDUPILOT_COPTER = AutopilotProfile(
    name="ardupilot-copter",
    home_at_seq0=True,
    capacity=_AP_CAPACITY,
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type=2,  # MAV_TYPE_QUADROTOR
    rules=MappingProxyType(_ardupilot_rules(plane=False)),
    label="ArduCopter",
    auto_custom_mode=COPTER_MODES["auto"],
    **_ARDUPILOT_TIMING,
)
PX4 = AutopilotProfile(
    name="px4",
    home_at_seq0=False,
    # MavlinkMissionManager::send_mission_request: MISSION_REQUEST_INT in int mode;
    # MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT 250 ms, MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT 5 s.
    request_message="MISSION_REQUEST_INT",
    resend_interval_s=0.25,
    upload_timeout_s=5.0,
    capacity=_PX4_CAPACITY,
    autopilot=MAV_AUTOPILOT_PX4,
    vehicle_type=1,
    rules=MappingProxyType(_px4_rules()),
    label="PX4",
    auto_custom_mode=PX4_AUTO_MISSION,
)
# Anything else (MAVSDK's MissionRawServer, MAV_AUTOPILOT_GENERIC): an item store that
# keeps what the wire carried; seq 0 is the first real item.
GENERIC = AutopilotProfile(
    name="generic",
    home_at_seq0=False,
    request_message="MISSION_REQUEST_INT",
    resend_interval_s=0.5,  # MAVSDK's MissionRawServer re-requests every 0.5 s
    upload_timeout_s=2.0,  # ... 4 times, then gives up without an ACK
    capacity=MappingProxyType(
        {MissionType.MISSION: 65535, MissionType.FENCE: 65535, MissionType.RALLY: 65535}
    ),
    autopilot=MAV_AUTOPILOT_GENERIC,
    vehicle_type=0,
    faithful=True,
    label="generic autopilot",
)

PROFILES: dict[str, AutopilotProfile] = {
    p.name: p for p in (ARDUPILOT_PLANE, ARDUPILOT_COPTER, PX4, GENERIC)
}


def get_profile(name: str) -> AutopilotProfile:
    """The profile called ``name``; ValueError naming the valid names otherwise."""
    try:
        return PROFILES[name]
    except KeyError:
        valid = ", ".join(PROFILES)
        raise ValueError(f"unknown autopilot {name!r}; valid: {valid}") from None


def profile_for_heartbeat(autopilot: int, vehicle_type: int) -> AutopilotProfile:
    """The profile for a vehicle heartbeating MAV_AUTOPILOT ``autopilot`` and MAV_TYPE
    ``vehicle_type``: ArduPilot fixed wing/VTOL -> ardupilot-plane, other ArduPilot ->
    ardupilot-copter (the non-Plane build), PX4 -> px4, anything else -> generic."""
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPILOT_PLANE if vehicle_type in _PLANE_TYPES else ARDUPILOT_COPTER
    if autopilot == MAV_AUTOPILOT_PX4:
        return PX4
    return GENERIC


__all__ = [
    "ARDUPILOT_COPTER",
    "ARDUPILOT_PLANE",
    "GENERIC",
    "GLOBAL_FRAMES",
    "PROFILES",
    "PX4",
    "AutopilotProfile",
    "Problem",
    "encoding_refusal",
    "f32",
    "get_profile",
    "on_wire",
    "profile_for_heartbeat",
]
