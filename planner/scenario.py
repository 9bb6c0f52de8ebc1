"""The scenario: vehicles, tasks and no-fly zones, as small frozen values.

Every position here is in the scenario's local frame (metres, x east, y north,
see :mod:`planner.frame`), whatever frame the file used; :mod:`planner.load`
converts geodetic input on the way in. Ids are strings (the file may write them
as numbers; plan.json writes them as strings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Literal

from planner.frame import LocalFrame
from planner.tracks.flight import Guidance

Point = tuple[float, float]
EndAction = Literal["none", "rtl", "loiter"]


@dataclass(frozen=True)
class Origin:
    lat: float
    lon: float
    alt: float = 0.0  # home altitude AMSL, m


@dataclass(frozen=True)
class MissionSettings:
    altitude: float = 100.0  # m, relative to home, for every item
    max_deviation: float = 50.0  # m, sampling tolerance
    acceptance_radius: float = 100.0  # m, param2 of items placed on tasks
    end: EndAction = "none"
    return_home: bool = False
    takeoff: bool = False  # emit NAV_TAKEOFF after home

    @property
    def flies_home(self) -> bool:
        """Whether each vehicle ends at its start: asked for, or implied by ``end: rtl``.

        An autopilot's RTL flies straight home, across any zone in the way, so
        mavplan plans that leg around the zones like any other and counts it
        against the vehicle's range.
        """
        return self.return_home or self.end == "rtl"


@dataclass(frozen=True)
class Vehicle:
    id: str
    position: Point
    speed: float  # m/s
    max_turn_rate: float  # deg/s
    cost_weight: float = 0.0  # mu_i, objective cost per second
    heading: float | None = None  # deg, compass (0 north, 90 east)
    range: float = math.inf  # m
    capabilities: frozenset[str] = frozenset()
    connection: str | None = None
    system_id: int | None = None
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
    position: Point
    score: float  # G_j
    discount: float = 0.0  # eps_j, per second
    time_window: tuple[float, float] | None = None  # s
    requires: str | None = None  # capability
    service_time: float = 0.0  # s


@dataclass(frozen=True)
class NoFlyZone:
    id: str
    polygon: tuple[Point, ...]  # vertices, local frame, not closed


@dataclass(frozen=True)
class Scenario:
    name: str
    origin: Origin
    safety_distance: float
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
