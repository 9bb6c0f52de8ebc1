"""The scenario: vehicles, tasks and no-fly zones, as small frozen values.

Every position here is in the scenario's local frame (metres, x east, y north,
see :mod:`planner.frame`), whatever frame the file used; :mod:`planner.load`
converts geodetic input on the way in. Ids are strings (the file may write them
as numbers; plan.json writes them as strings).

These dataclasses are the one declaration of the scenario: each field's type carries the
bounds a scenario file must keep (``Annotated`` markers of :mod:`planner.bounds`, with the limits
below),
and :mod:`planner.load` derives the file's schema from them (:func:`planner.load.file_model`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

from planner.bounds import Check, Exact, Number, Size
from planner.frame import LocalFrame
from planner.guidance import Guidance

# -- limits ---------------------------------------------------------------------
# Every number and string is bounded, so nothing downstream sees a value that breaks file
# names, overflows an array or makes the work unbounded. Each limit is said in the message.

#: Longest id (vehicle, task, zone) and capability: ids become file names.
MAX_ID_CHARS = 64
#: Longest scenario name and connection string.
MAX_NAME_CHARS = 200
#: Largest |x|, |y| in local metres (and largest distance of a geodetic point from the origin).
MAX_COORD_M = 1_000_000.0
#: Largest sizes planned in reasonable time and memory on a small machine (2 000 tasks plan in
#: about 25 s and 0.5 GB with `mavplan plan` on this 2-core machine; 5 000 took over 2 min).
MAX_VEHICLES = 100
MAX_TASKS = 2_000
MAX_ZONES = 2_000
MAX_ZONE_VERTICES = 10_000  # per zone
MAX_TOTAL_ZONE_VERTICES = 50_000
MAX_CAPABILITIES = 64  # per vehicle
#: Bounds of the physical quantities (generous; they only keep arrays and floats sane).
MAX_DISTANCE_M = 1.0e6  # safety distance, deviation, acceptance radius
MAX_RANGE_M = 1.0e8
MAX_SPEED = 400.0  # m/s
MIN_SPEED = 0.1  # m/s: below it turn radii vanish and the turn model's numbers overflow
MIN_TURN_RATE, MAX_TURN_RATE = 0.5, 360.0  # deg/s: a turn radius of at most speed / 0.5 deg/s
MAX_ALTITUDE_M = 100_000.0
MAX_SECONDS = 1.0e7  # time windows, service times
MAX_SCORE = 1.0e9
MAX_WEIGHT = 1.0e6  # cost weight, discount
MAX_INT_ID = 10**18  # integer ids (their text is an id, so also at most MAX_ID_CHARS)


def id_problem(text: str) -> str | None:
    """Why ``text`` cannot be an id (they become file names and table cells), or None.

    Printable, at most MAX_ID_CHARS characters, no path separator, not '.' or '..'.
    """
    if len(text) > MAX_ID_CHARS:
        return f"must be at most {MAX_ID_CHARS} characters"
    if any(not ch.isprintable() for ch in text):
        return "must not contain control characters (NUL, newline, ...)"
    if "/" in text or "\\" in text:
        return "must not contain '/' or '\\' (ids name files)"
    if text.strip(".") == "":
        return "must not be '.' or '..' (ids name files)"
    return None


def check_id(v: Any) -> Any:
    """An id as a file writes it (an integer or a string), or ValueError saying why not."""
    if isinstance(v, bool):
        raise ValueError("must be an integer or a string")
    if isinstance(v, str) and v and len(v) <= MAX_ID_CHARS and (why := id_problem(v)):
        raise ValueError(why)  # (too long or empty: the schema's own message)
    return v


def check_text(v: Any) -> Any:
    """Printable text (or any other value), or ValueError."""
    if isinstance(v, str) and any(not ch.isprintable() for ch in v):
        raise ValueError("must not contain control characters (NUL, newline, ...)")
    return v


Distance = Annotated[float, Number(ge=0, le=MAX_DISTANCE_M)]
Coordinate = Annotated[float, Number(ge=-MAX_COORD_M, le=MAX_COORD_M)]
Altitude = Annotated[float, Number(ge=-MAX_ALTITUDE_M, le=MAX_ALTITUDE_M)]
Seconds = Annotated[float, Number(ge=0, le=MAX_SECONDS)]
Weight = Annotated[float, Number(ge=0, le=MAX_WEIGHT)]
#: Text of at most MAX_NAME_CHARS printable characters (a name, a connection string).
NameText = Annotated[str, Size(max=MAX_NAME_CHARS), Check(check_text)]
#: An id's or a capability's text.
IdText = Annotated[str, Size(min=1, max=MAX_ID_CHARS), Check(check_text)]
Position = tuple[Coordinate, Coordinate]
Point = tuple[float, float]
EndAction = Literal["none", "rtl", "loiter", "land"]


@dataclass(frozen=True)
class Origin:
    lat: Annotated[float, Number(ge=-90, le=90)]
    lon: Annotated[float, Number(ge=-180, le=180)]
    alt: Altitude = 0.0  # home altitude AMSL, m


@dataclass(frozen=True)
class MissionSettings:
    altitude: Altitude = 100.0  # m, relative to home, for every item
    max_deviation: Annotated[float, Number(gt=0, le=MAX_DISTANCE_M)] = 50.0  # m, sampling
    acceptance_radius: Distance = 100.0  # m, param2 of items placed on tasks
    end: EndAction = "none"
    return_home: Annotated[bool, Exact()] = False
    takeoff: Annotated[bool, Exact()] = False  # emit NAV_TAKEOFF after home
    land_start: Annotated[bool, Exact()] = False  # end: land: DO_LAND_START before the approach

    @property
    def flies_home(self) -> bool:
        """Whether each vehicle ends at its start: asked for, or implied by ``end: rtl`` or
        ``end: land``.

        An autopilot's RTL flies straight home, across any zone in the way, so
        mavplan plans that leg around the zones like any other and counts it
        against the vehicle's range. A landing flies home through its approach
        waypoint (:mod:`planner.landing`), planned the same way.
        """
        return self.return_home or self.end in ("rtl", "land")


@dataclass(frozen=True)
class Vehicle:
    id: str
    position: Position
    speed: Annotated[float, Number(ge=MIN_SPEED, le=MAX_SPEED)]  # m/s
    max_turn_rate: Annotated[float, Number(ge=MIN_TURN_RATE, le=MAX_TURN_RATE)]  # deg/s
    cost_weight: Weight = 0.0  # mu_i, objective cost per second
    # deg, compass (0 north, 90 east); a file may write any turn within +-10 turns
    heading: Annotated[float, Number(ge=-3600, le=3600)] | None = None
    range: Annotated[float, Number(gt=0, le=MAX_RANGE_M)] = math.inf  # m (file: null = inf)
    capabilities: frozenset[str] = frozenset()
    connection: NameText | None = None
    system_id: Annotated[int, Number(ge=1, le=255)] | None = None
    guidance: Guidance = field(default_factory=Guidance)  # its autopilot's (ArduPlane L1)

    @property
    def r_min(self) -> float:
        """Minimum turn radius, m (paper eq. r_min = V / u_max, u in rad/s)."""
        return self.speed / math.radians(self.max_turn_rate)

    @property
    def heading_vector(self) -> Point | None:
        """Unit vector (east, north) of the initial heading, if given."""
        if self.heading is None:
            return None
        rad = math.radians(self.heading)
        return (math.sin(rad), math.cos(rad))


@dataclass(frozen=True)
class Task:
    id: str
    position: Position
    score: Annotated[float, Number(ge=-MAX_SCORE, le=MAX_SCORE)]  # G_j
    discount: Weight = 0.0  # eps_j, per second
    time_window: tuple[Seconds, Seconds] | None = None  # s
    requires: IdText | None = None  # capability
    service_time: Seconds = 0.0  # s


@dataclass(frozen=True)
class NoFlyZone:
    id: str
    polygon: tuple[Point, ...]  # vertices, local frame, not closed


@dataclass(frozen=True)
class Scenario:
    name: NameText
    origin: Origin
    safety_distance: Distance
    mission: MissionSettings
    vehicles: tuple[Vehicle, ...]
    tasks: tuple[Task, ...]
    zones: tuple[NoFlyZone, ...] = ()
    frame_kind: Literal["local", "geodetic"] = "local"  # the frame the file used
    source: Path | None = field(default=None, compare=False)

    @cached_property
    def frame(self) -> LocalFrame:
        """The local tangent frame centred on the origin."""
        return LocalFrame(self.origin.lat, self.origin.lon)

    @property
    def points(self) -> tuple[Point, ...]:
        """Vehicle starts, then tasks: the index order of every cost matrix."""
        return tuple(v.position for v in self.vehicles) + tuple(t.position for t in self.tasks)

    def vehicle(self, vehicle_id: str) -> Vehicle:
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise KeyError(f"no vehicle {vehicle_id!r} in scenario {self.name!r}")

    def task(self, task_id: str) -> Task:
        for t in self.tasks:
            if t.id == task_id:
                return t
        raise KeyError(f"no task {task_id!r} in scenario {self.name!r}")
