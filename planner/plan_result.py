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
from planner.track import Track

if TYPE_CHECKING:
    from planner.assign import Assignment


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
    timings_s: Mapping[str, float]  # paths, assign, smooth, total

    def vehicle(self, vehicle_id: str) -> VehiclePlan:
        for plan in self.vehicles:
            if plan.vehicle.id == vehicle_id:
                return plan
        raise KeyError(f"no vehicle {vehicle_id!r} in the plan of {self.scenario_name!r}")
