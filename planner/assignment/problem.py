"""The assignment problem as plain arrays: what every assignment solver reads.

A :class:`Problem` is the numeric form of a scenario plus its cost matrix
(paper section 1.3 / 3.1): N vehicles, M tasks, the per-vehicle speed, cost
weight and range, the per-task score, discount, time window and service time,
the capability match, and the leg lengths. Index order is the scenario's
(vehicles, then tasks, each in file order), so task ``j`` of the problem is
``scenario.tasks[j]``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from planner.assignment.turn_cost import TurnModel, scenario_turns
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
    # What flying the legs costs beyond their length (turns at the start and at each task,
    # planner.assignment.turn_cost); None: the legs are the route (docs/objective.md's
    # pairwise model).
    turns: TurnModel | None = None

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
        if self.turns is not None and (why := self.turns.check(n, m)) is not None:
            raise ProblemError(why)

    @property
    def n_vehicles(self) -> int:
        return len(self.speed)

    @property
    def n_tasks(self) -> int:
        return len(self.score)

    def pairwise(self) -> Problem:
        """The same problem without the turn model: route length = sum of the legs."""
        return self if self.turns is None else dataclasses.replace(self, turns=None)

    @classmethod
    def from_scenario(cls, scenario: Scenario, lengths) -> Problem:
        """The problem of ``scenario`` with leg lengths ``lengths``.

        ``lengths`` is the (P, P) cost matrix in ``scenario.points`` order
        (vehicle starts, then tasks), ``inf`` where no safe path exists: an array (the
        pairwise model), or a :class:`planner.paths.CostMatrix`, whose routes also give the
        turn model (:mod:`planner.assignment.turn_cost`).
        """
        n, m = len(scenario.vehicles), len(scenario.tasks)
        turns = scenario_turns(scenario, lengths) if hasattr(lengths, "end_directions") else None
        lengths = np.asarray(getattr(lengths, "lengths", lengths), dtype=float)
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
            return_home=scenario.mission.flies_home,
            turns=turns,
        )

    def restrict(self, vehicles: np.ndarray, tasks: np.ndarray) -> Problem:
        """The sub-problem of some vehicles and tasks (indices renumbered in the given order)."""
        v, t = np.asarray(vehicles, dtype=np.intp), np.asarray(tasks, dtype=np.intp)
        return Problem(
            speed=self.speed[v],
            cost_weight=self.cost_weight[v],
            range=self.range[v],
            capable=self.capable[np.ix_(v, t)],
            score=self.score[t],
            discount=self.discount[t],
            window=self.window[t],
            service=self.service[t],
            start_dist=self.start_dist[np.ix_(v, t)],
            task_dist=self.task_dist[np.ix_(t, t)],
            home_dist=self.home_dist[np.ix_(t, v)],
            return_home=self.return_home,
            turns=None if self.turns is None else self.turns.restrict(v, t),
        )


def random_problem(
    rng: np.random.Generator,
    n_vehicles: int,
    n_tasks: int,
    *,
    size: float = 120_000.0,
    windows: bool = False,
    capabilities: bool = False,
    service: bool = False,
    return_home: bool = False,
    range_factor: float | None = None,
) -> Problem:
    """A random paper-like problem (Euclidean legs, 200 m/s, scores 70-150, eps 5e-4, mu 0.01).

    For tests and benchmarks. ``windows``: each task gets a random window of
    15-50 min opening within the first 15 min; ``capabilities``: two kinds,
    half the tasks need one, each vehicle has each kind with probability 0.6;
    ``service``: 0-2 min per task; ``range_factor``: range = factor x the
    square's side.
    """
    starts = rng.uniform(0, size, (n_vehicles, 2))
    tasks = rng.uniform(0, size, (n_tasks, 2))
    start_dist = np.linalg.norm(starts[:, None] - tasks[None], axis=2)
    task_dist = np.linalg.norm(tasks[:, None] - tasks[None], axis=2)
    capable = np.ones((n_vehicles, n_tasks), dtype=bool)
    if capabilities:
        has = rng.random((n_vehicles, 2)) < 0.6
        need = np.where(rng.random(n_tasks) < 0.5, rng.integers(0, 2, n_tasks), -1)
        capable = np.where(need[None] < 0, True, has[:, np.maximum(need, 0)])
    window = np.tile([0.0, np.inf], (n_tasks, 1))
    if windows:
        opens = rng.uniform(0, 900, n_tasks)
        window = np.stack([opens, opens + rng.uniform(900, 3000, n_tasks)], axis=1)
    limit = math.inf if range_factor is None else range_factor * size
    return Problem(
        speed=np.full(n_vehicles, 200.0),
        cost_weight=np.full(n_vehicles, 0.01),
        range=np.full(n_vehicles, limit),
        capable=capable,
        score=rng.uniform(70, 150, n_tasks),
        discount=np.full(n_tasks, 5e-4),
        window=window,
        service=rng.uniform(0, 120, n_tasks) if service else np.zeros(n_tasks),
        start_dist=start_dist,
        task_dist=task_dist,
        home_dist=start_dist.T.copy(),
        return_home=return_home,
    )
