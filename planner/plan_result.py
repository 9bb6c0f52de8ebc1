"""What the planning pipeline produces: per-vehicle plans and the whole plan, as frozen values.

Everything is in the scenario's local frame (metres); the ground station turns
it into mission items, files and maps (:mod:`groundstation.plan_output`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from planner.scenario import Vehicle
from planner.tracks.flight import FlownPath
from planner.tracks.track import Track

if TYPE_CHECKING:
    from planner.assignment.problem import Problem
    from planner.assignment.solve import Assignment


@dataclass(frozen=True)
class TaskFlight:
    """How the flight model passed one task: closest approach and when."""

    task_id: str
    miss_m: float  # closest approach of the flown path to the task, m (inf: never flown to)
    time_s: float  # when, s after the mission start
    radius_m: float  # the acceptance radius it must be passed within, m
    completed_by: str  # "radius", "finish_line" (Plane::verify_nav_wp) or "" (not reached)

    @property
    def within(self) -> bool:
        return self.miss_m <= self.radius_m


@dataclass(frozen=True, eq=False)
class VehicleFlight:
    """A vehicle's waypoints flown by its guidance model (:mod:`planner.tracks.flight`) at plan
    time."""

    tasks: tuple[TaskFlight, ...]  # visiting order
    length_m: float  # flown distance, m
    duration_s: float
    clearance_m: float  # min distance of the flown path to any zone, m (inf: no zones)
    zone_clearance_m: Mapping[str, float]  # zone id -> min distance of the flown path, m
    objective: float  # the vehicle's objective at the flown arrival times, missed tasks 0
    completed: bool  # every waypoint reached (within its radius or past its finish line)
    path: FlownPath

    @property
    def misses(self) -> tuple[TaskFlight, ...]:
        """Tasks passed outside their acceptance radius (or never reached)."""
        return tuple(t for t in self.tasks if not t.within)


@dataclass(frozen=True, eq=False)
class VehiclePlan:
    """One vehicle's share of the plan: its tasks, predicted route, track and waypoints."""

    vehicle: Vehicle
    task_indices: tuple[int, ...]  # into scenario.tasks, visiting order
    task_ids: tuple[str, ...]  # the same tasks by id
    route_points: np.ndarray  # (k, 2) predicted route: the path-prediction legs joined
    predicted_length: float  # m, sum of the predicted legs (home leg included if return_home)
    predicted_objective: float
    track: Track | None = None  # None when the vehicle has no tasks
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (w, 2), row 0 start
    task_waypoint_indices: tuple[int, ...] = ()  # rows of waypoints on the tasks, in order
    waypoint_length: float = 0.0  # m, length of the waypoint polyline (what is flown)
    flown_leg_lengths: tuple[float, ...] = ()  # m, start->task1, task1->task2, ... on waypoints
    flown_objective: float = 0.0
    notes: tuple[str, ...] = ()  # what smoothing had to do beyond the paper's construction
    flight: VehicleFlight | None = None  # the plan-time flight check (None: no tasks)

    @property
    def has_tasks(self) -> bool:
        return bool(self.task_indices)

    @property
    def track_length(self) -> float:
        return float(self.track.length) if self.track is not None else 0.0


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A complete plan for a scenario (see :func:`planner.pipeline.plan_scenario`)."""

    scenario_name: str
    assignment: Assignment
    vehicles: tuple[VehiclePlan, ...]  # every vehicle, in scenario order
    predicted_objective: float
    flown_objective: float
    unassigned: tuple[str, ...]  # task ids, scenario order
    unassigned_reasons: Mapping[str, str]  # task id -> why
    timings_s: Mapping[str, float]  # paths, assign, smooth, fly, total
    problem: Problem | None = None  # the assignment problem solved (to explain what is unassigned)

    @property
    def misses(self) -> tuple[tuple[str, TaskFlight], ...]:
        """(vehicle id, task) for every task the flight check passed outside its radius."""
        flights = [(p.vehicle.id, p.flight) for p in self.vehicles if p.flight is not None]
        return tuple((vid, t) for vid, flight in flights for t in flight.misses)

    def vehicle(self, vehicle_id: str) -> VehiclePlan:
        for plan in self.vehicles:
            if plan.vehicle.id == vehicle_id:
                return plan
        raise KeyError(f"no vehicle {vehicle_id!r} in the plan of {self.scenario_name!r}")
