"""Mission items: one value type mirroring MAVLink's MISSION_ITEM_INT.

Latitude and longitude are kept as float degrees (``x``, ``y``) for files and
reports; on the wire MISSION_ITEM_INT carries them as int32 degE7, which
:meth:`MissionItem.wire_x` / :meth:`MissionItem.wire_y` give and
:meth:`MissionItem.same_on_wire` compares with.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum


class MissionType(IntEnum):
    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255  # only for MISSION_CLEAR_ALL


class Frame(IntEnum):
    GLOBAL = 0  # AMSL altitude (home line of .waypoints)
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


class Command(IntEnum):
    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_LAND_START = 189
    NAV_FENCE_RETURN_POINT = 5000
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


# Frames whose x/y are latitude/longitude (sent as degE7 in MISSION_ITEM_INT).
GLOBAL_FRAMES = frozenset(
    {
        Frame.GLOBAL,
        Frame.GLOBAL_RELATIVE_ALT,
        Frame.GLOBAL_INT,
        Frame.GLOBAL_RELATIVE_ALT_INT,
        Frame.GLOBAL_TERRAIN_ALT,
        Frame.GLOBAL_TERRAIN_ALT_INT,
    }
)


@dataclass(frozen=True)
class MissionItem:
    """One mission item (MISSION_ITEM_INT fields; x/y in degrees for global frames)."""

    seq: int
    command: int
    frame: int = Frame.GLOBAL_RELATIVE_ALT
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0  # latitude, deg (global frames) or local x, m
    y: float = 0.0  # longitude, deg (global frames) or local y, m
    z: float = 0.0  # altitude, m
    mission_type: int = MissionType.MISSION

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    @property
    def wire_x(self) -> int:
        """x as MISSION_ITEM_INT carries it (degE7 for global frames, else m * 1e4)."""
        return round(self.x * 1e7) if self.is_global else round(self.x * 1e4)

    @property
    def wire_y(self) -> int:
        return round(self.y * 1e7) if self.is_global else round(self.y * 1e4)

    @classmethod
    def from_params(
        cls, seq: int, command: int, frame: int, params: Sequence[float], **fields: int
    ) -> MissionItem:
        """Build from the seven numbers the mission files list in order: param1-4, x, y, z."""
        p1, p2, p3, p4, x, y, z = params
        return cls(
            seq=seq,
            command=command,
            frame=frame,
            param1=p1,
            param2=p2,
            param3=p3,
            param4=p4,
            x=x,
            y=y,
            z=z,
            **fields,
        )

    @classmethod
    def from_wire(
        cls,
        *,
        seq: int,
        command: int,
        frame: int,
        current: int,
        autocontinue: int,
        param1: float,
        param2: float,
        param3: float,
        param4: float,
        x: int,
        y: int,
        z: float,
        mission_type: int = 0,
    ) -> MissionItem:
        """Build from MISSION_ITEM_INT field values (x, y as int32)."""
        scale = 1e7 if frame in GLOBAL_FRAMES else 1e4
        return cls(
            seq=seq,
            command=command,
            frame=frame,
            current=current,
            autocontinue=autocontinue,
            param1=param1,
            param2=param2,
            param3=param3,
            param4=param4,
            x=x / scale,
            y=y / scale,
            z=z,
            mission_type=mission_type,
        )

    @classmethod
    def from_message(cls, msg) -> MissionItem:
        """Build from a received pymavlink MISSION_ITEM_INT (or legacy float MISSION_ITEM)."""
        fields = {
            "seq": msg.seq,
            "command": msg.command,
            "frame": msg.frame,
            "current": msg.current,
            "autocontinue": msg.autocontinue,
            "param1": msg.param1,
            "param2": msg.param2,
            "param3": msg.param3,
            "param4": msg.param4,
            "z": msg.z,
            "mission_type": getattr(msg, "mission_type", 0),
        }
        if msg.get_type() == "MISSION_ITEM":
            return cls(x=msg.x, y=msg.y, **fields)
        return cls.from_wire(x=msg.x, y=msg.y, **fields)

    def same_on_wire(self, other: MissionItem) -> bool:
        """Equal as MISSION_ITEM_INT would carry both (float32 params, int32 x/y).

        The seq and the current flag are not compared: autopilots renumber and
        set current themselves.
        """
        return self.wire_difference(other) is None

    def wire_difference(self, other: MissionItem) -> tuple[str, object, object] | None:
        """The first field where the two differ on the wire: (name, ours, theirs); None if none.

        The fields of :meth:`same_on_wire`, in this order: command, frame, autocontinue,
        mission_type (as integers), x, y (degrees, compared as int32), param1..4, z
        (compared as float32, NaN equal to NaN).
        """
        for name in _WIRE_INTS:
            mine, theirs = int(getattr(self, name)), int(getattr(other, name))
            if mine != theirs:
                return name, mine, theirs
        if self.wire_x != other.wire_x:
            return "x", self.x, other.x
        if self.wire_y != other.wire_y:
            return "y", self.y, other.y
        for name in _WIRE_FLOATS:
            if not same_f32(getattr(self, name), getattr(other, name)):
                return name, getattr(self, name), getattr(other, name)
        return None


_WIRE_INTS = ("command", "frame", "autocontinue", "mission_type")
_WIRE_FLOATS = ("param1", "param2", "param3", "param4", "z")


def f32(value: float) -> float:
    """``value`` as a float32 holds it (what MISSION_ITEM_INT carries for params and z)."""
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)


def same_f32(a: float, b: float) -> bool:
    """Equal after a round trip through float32 (NaN equals NaN)."""
    fa, fb = f32(a), f32(b)
    return fa == fb or (math.isnan(fa) and math.isnan(fb))
