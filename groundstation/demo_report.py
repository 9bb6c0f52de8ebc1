"""The demo's report types, shared by the flight on our simulator (:mod:`groundstation.demo`)
and on real firmware (:mod:`groundstation.demo_firmware`): what a vehicle flew, task by
task, and the upload both start with."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from groundstation.targets import UploadOptions, UploadTarget
from groundstation.upload import VehicleOutcome, upload_all
from planner.plan_result import PlanResult

LANDED_WITHIN_M = 300.0  # a landing ends this close to its NAV_LAND point (rolled out)


class FlightPart(enum.Enum):
    """Which part of a flight: the planned mission, or the autopilot's RTL after it."""

    MISSION = "mission"
    RTL = "rtl"


@dataclass(frozen=True)
class Breach:
    """A no-fly zone entered, from the vehicle's own fence check."""

    zone: str
    part: FlightPart
    time_s: float  # simulated s

    def __str__(self) -> str:
        return f"zone {self.zone} ({self.part.value}, t={self.time_s:.0f} s)"


@dataclass(frozen=True)
class TaskVisit:
    task: str
    seq: int  # mission item on the task
    reached: bool
    closest_m: float  # closest approach of the flown track, m
    radius_m: float  # acceptance radius of the item
    time_s: float = math.nan  # when the closest approach was, simulated s
    planned_miss_m: float = math.nan  # the plan's flight check: closest approach, m
    planned_time_s: float = math.nan  # the plan's flight check: when, s


@dataclass(frozen=True)
class VehicleReport:
    vehicle: str
    system_id: int
    tasks: tuple[str, ...]  # planned order
    visits: tuple[TaskVisit, ...]
    in_order: bool
    finished: bool
    planned_length_m: float  # waypoint polyline, start to last waypoint
    flown_length_m: float  # mission part of the flight
    rtl_length_m: float  # after the last waypoint
    clearance_m: dict[str, float]  # zone id -> min distance of the mission part (0: inside)
    breaches: tuple[Breach, ...]  # from the vehicle's own fence check
    max_turn_rate: float  # deg/s, |flown|
    turn_rate_limit: float  # deg/s
    planned_flown_length_m: float = math.nan  # the plan's flight check, start to last waypoint
    planned_clearance_m: float = math.nan  # the plan's flight check: min over the zones
    # firmware limits bank, not turn rate: the fraction the limit is judged above it
    turn_rate_margin: float = 0.0
    # why the turn rate is not judged (firmware that cannot be limited to it), or ""
    turn_rate_unheld: str = ""
    lands: bool = False  # the mission ends with a landing (mission.end: land)
    landed_m: float = math.nan  # where it came to rest (disarmed): m from its landing point

    @property
    def disagreement_m(self) -> float:
        """Largest |flown - planned| closest approach over the tasks, m."""
        return max(
            (abs(v.closest_m - v.planned_miss_m) for v in self.visits),
            default=0.0,
        )

    @property
    def all_tasks_reached(self) -> bool:
        return all(v.reached and v.closest_m <= v.radius_m for v in self.visits) and self.in_order

    @property
    def mission_breaches(self) -> tuple[Breach, ...]:
        return tuple(b for b in self.breaches if b.part is FlightPart.MISSION)

    @property
    def ok(self) -> bool:
        return (
            self.finished
            and (not self.lands or self.landed_m <= LANDED_WITHIN_M)
            and self.all_tasks_reached
            and not self.mission_breaches
            and (
                bool(self.turn_rate_unheld)
                or self.max_turn_rate <= self.turn_rate_limit * (1 + self.turn_rate_margin) + 1e-6
            )
        )


@dataclass(frozen=True)
class FlownTrack:
    """What one simulated vehicle flew, in the scenario's local frame (m)."""

    vehicle: str
    mission_xy: np.ndarray  # (n, 2) start to the last waypoint
    rtl_xy: np.ndarray  # (m, 2) after it (empty without RTL)
    t_split: float  # simulated s when the mission part ended
    t: np.ndarray  # simulated s of each turn-rate sample
    turn_rate: np.ndarray  # deg/s

    @property
    def xy(self) -> np.ndarray:
        """The whole flight, mission then RTL."""
        return (
            np.vstack([self.mission_xy, self.rtl_xy[1:]]) if len(self.rtl_xy) else self.mission_xy
        )


def _upload(targets: list[UploadTarget], show_progress: bool) -> list[VehicleOutcome]:
    """Upload and start every vehicle, with the upload command's progress display."""
    options = UploadOptions(start=True)
    if not show_progress:
        return upload_all(targets, options)
    from groundstation.console import UploadProgress
    from groundstation.console import console as make_console

    with UploadProgress(make_console(stderr=True), [t.vehicle for t in targets]) as progress:
        return upload_all(targets, options, on_event=progress)


def _flight_seconds(result: PlanResult) -> float:
    """Simulated seconds of the longest flight, the way home included (bounded above)."""
    longest = 0.0
    for p in result.vehicles:
        if p.has_tasks:
            home = float(np.hypot(*(np.asarray(p.waypoints[-1]) - np.asarray(p.waypoints[0]))))
            longest = max(longest, (p.waypoint_length + home) / p.vehicle.speed)
    return longest


def _length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) >= 2 else 0.0
