"""The assignment problem as plain arrays: what every assignment solver reads.

A :class:`Problem` is the numeric form of a scenario plus its cost matrix
(paper section 1.3 / 3.1): N vehicles, M tasks, the per-vehicle speed, cost
weight and range, the per-task score, discount, time window and service time,
the capability match, and the leg lengths. Index order is the scenario's
(vehicles, then tasks, each in file order), so task ``j`` of the problem is
``scenario.tasks[j]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.errors import MavplanError
from planner.scenario import Scenario


class ProblemError(MavplanError):
    """The arrays handed to :class:`Problem` do not describe one consistent problem."""


@dataclass(frozen=True, eq=False)
class Problem:
    speed: np.ndarray  # (N,) m/s
    cost_weight: np.ndarray  # (N,) mu_i, per second
    range: np.ndarray  # (N,) m, inf when unlimited
    capable: np.ndarray  # (N, M) bool: vehicle i has what task j requires (or j requires nothing)
    score: np.ndarray  # (M,) G_j
    discount: np.ndarray  # (M,) eps_j, per second
    window: np.ndarray  # (M, 2) [start, end] s; [0, inf] when none
    service: np.ndarray  # (M,) s
    start_dist: np.ndarray  # (N, M) m, vehicle start -> task (inf if unreachable)
    task_dist: np.ndarray  # (M, M) m, task -> task
    home_dist: np.ndarray  # (M, N) m, task -> vehicle i's start (return_home and range)
    return_home: bool

    def __post_init__(self) -> None:
        n, m = self.n_vehicles, self.n_tasks
        shapes = {
            "speed": (n,),
            "cost_weight": (n,),
            "range": (n,),
            "capable": (n, m),
            "score": (m,),
            "discount": (m,),
            "window": (m, 2),
            "service": (m,),
            "start_dist": (n, m),
            "task_dist": (m, m),
            "home_dist": (m, n),
        }
        for name, shape in shapes.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ProblemError(f"Problem.{name} has shape {got}, expected {shape}")
        if np.any(~(self.speed > 0)):
            raise ProblemError("Problem.speed must be > 0 for every vehicle")
        for name in ("start_dist", "task_dist", "home_dist"):
            a = getattr(self, name)
            if np.any(np.isnan(a)) or np.any(a < 0):
                raise ProblemError(f"Problem.{name} must be >= 0 (inf for unreachable), not NaN")

    @property
    def n_vehicles(self) -> int:
        return len(self.speed)

    @property
    def n_tasks(self) -> int:
        return len(self.score)

    @classmethod
    def from_scenario(cls, scenario: Scenario, lengths: np.ndarray) -> Problem:
        """The problem of ``scenario`` with leg lengths ``lengths``.

        ``lengths`` is the (P, P) cost matrix in ``scenario.points`` order
        (vehicle starts, then tasks), ``inf`` where no safe path exists.
        """
        n, m = len(scenario.vehicles), len(scenario.tasks)
        lengths = np.asarray(lengths, dtype=float)
        if lengths.shape != (n + m, n + m):
            raise ProblemError(
                f"cost matrix of scenario {scenario.name!r} has shape {lengths.shape}, "
                f"expected {(n + m, n + m)} ({n} vehicles + {m} tasks)"
            )
        vehicles, tasks = scenario.vehicles, scenario.tasks
        capable = np.array(
            [[t.requires is None or t.requires in v.capabilities for t in tasks] for v in vehicles],
            dtype=bool,
        ).reshape(n, m)
        window = np.array(
            [t.time_window if t.time_window is not None else (0.0, math.inf) for t in tasks],
            dtype=float,
        ).reshape(m, 2)
        return cls(
            speed=np.array([v.speed for v in vehicles], dtype=float),
            cost_weight=np.array([v.cost_weight for v in vehicles], dtype=float),
            range=np.array([v.range for v in vehicles], dtype=float),
            capable=capable,
            score=np.array([t.score for t in tasks], dtype=float),
            discount=np.array([t.discount for t in tasks], dtype=float),
            window=window,
            service=np.array([t.service_time for t in tasks], dtype=float),
            start_dist=lengths[:n, n:].copy(),
            task_dist=lengths[n:, n:].copy(),
            home_dist=lengths[n:, :n].copy(),
            return_home=bool(scenario.mission.return_home),
        )

    def value_at(self, vehicle: int, tasks: np.ndarray, t: np.ndarray) -> np.ndarray:
        """SPEC value of doing ``tasks`` (array) at times ``t`` (broadcast), ignoring the route.

        ``Theta * (G exp(-eps t) - mu t)`` with Theta from capability and window.
        """
        tasks = np.asarray(tasks)
        t = np.asarray(t, dtype=float)
        win = self.window[tasks]
        theta = self.capable[vehicle, tasks] & (t >= win[..., 0]) & (t <= win[..., 1])
        with np.errstate(invalid="ignore", over="ignore"):
            raw = self.score[tasks] * np.exp(-self.discount[tasks] * t) - self.cost_weight[vehicle] * t
        return np.where(theta, raw, 0.0)
