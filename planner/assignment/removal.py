"""The destroy operators of the adaptive LNS (:mod:`.lns`): which assigned tasks to take out.

Each takes the current routes, a count q and the generator, and returns task indices (at most
q, except *route*, which empties whole routes):

- ``random``: q assigned tasks uniformly;
- ``related`` (Shaw 1998): a random seed task and the q - 1 most related to it, relatedness
  being the distance plus the difference in arrival time (both normalised), with a
  randomised rank (Ropke and Pisinger 2006, determinism parameter 6);
- ``worst``: the tasks whose removal loses least value (randomised rank, parameter 3);
- ``route``: every task of one or two random routes (the nearest to each other);
- ``string`` (SISR, Christiaens and Vanden Berghe 2020): strings of consecutive tasks
  from the routes that pass nearest to a random seed task, each containing that route's
  task nearest to the seed.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planner.assignment.insertion import RouteEval, removal_losses
from planner.assignment.problem import Problem

Operator = Callable[[Problem, list[RouteEval], int, np.random.Generator], np.ndarray]


def _assigned(routes: list[RouteEval]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tasks, vehicle, arrival time) of every assigned task."""
    tasks = np.concatenate([r.tasks for r in routes]).astype(np.intp)
    vehicle = np.concatenate([np.full(len(r.tasks), i) for i, r in enumerate(routes)])
    t = np.concatenate([r.t for r in routes])
    return tasks, vehicle.astype(np.intp), t


def _rank_pick(order: np.ndarray, q: int, power: float, rng: np.random.Generator) -> np.ndarray:
    """q distinct entries of ``order`` (best first), biased to the front by ``y ** power``."""
    rest = list(order)
    out = []
    while rest and len(out) < q:
        out.append(rest.pop(int(rng.random() ** power * len(rest))))
    return np.array(out, dtype=np.intp)


def random_removal(problem, routes, q, rng) -> np.ndarray:
    tasks, _, _ = _assigned(routes)
    return rng.choice(tasks, min(q, len(tasks)), replace=False) if len(tasks) else tasks


def related_removal(problem, routes, q, rng) -> np.ndarray:
    tasks, _, t = _assigned(routes)
    if len(tasks) == 0:
        return tasks
    s = int(rng.integers(len(tasks)))
    d = problem.task_dist[tasks[s], tasks]
    dt = np.abs(t - t[s])
    rel = d / max(float(np.max(d[np.isfinite(d)], initial=1.0)), 1e-9) + dt / max(
        float(np.max(dt, initial=1.0)), 1e-9
    )
    order = np.argsort(rel, kind="stable")
    return tasks[_rank_pick(order, min(q, len(tasks)), 6.0, rng)]


def worst_removal(problem, routes, q, rng) -> np.ndarray:
    tasks, _, _ = _assigned(routes)
    if len(tasks) == 0:
        return tasks
    loss = np.concatenate([removal_losses(problem, i, r) for i, r in enumerate(routes)])
    order = np.argsort(loss, kind="stable")
    return tasks[_rank_pick(order, min(q, len(tasks)), 3.0, rng)]


def route_removal(problem, routes, q, rng) -> np.ndarray:
    busy = [i for i, r in enumerate(routes) if len(r.tasks)]
    if not busy:
        return np.zeros(0, dtype=np.intp)
    a = busy[int(rng.integers(len(busy)))]
    picked = [a]
    if len(busy) > 1 and rng.random() < 0.5:  # and the route passing nearest to it
        others = [i for i in busy if i != a]
        gap = [float(problem.task_dist[routes[a].tasks][:, routes[i].tasks].min()) for i in others]
        picked.append(others[int(np.argmin(gap))])
    return np.concatenate([routes[i].tasks for i in picked]).astype(np.intp)


def string_removal(problem, routes, q, rng, max_string: int = 10) -> np.ndarray:
    tasks, vehicle, _ = _assigned(routes)
    if len(tasks) == 0:
        return tasks
    lengths = [len(r.tasks) for r in routes]
    busy = [n for n in lengths if n]
    l_max = min(max_string, int(np.mean(busy)))
    k_strings = int(rng.integers(1, max(1, 4 * q // (1 + l_max) - 1) + 1))
    seed = tasks[int(rng.integers(len(tasks)))]
    out: list[int] = []
    ruined: set[int] = set()
    for k in np.argsort(problem.task_dist[seed, tasks], kind="stable"):
        v = int(vehicle[k])
        if v in ruined:
            continue
        r = routes[v].tasks
        length = int(rng.integers(1, min(l_max, len(r)) + 1))
        at = int(np.flatnonzero(r == tasks[k])[0])
        first = int(rng.integers(max(0, at - length + 1), min(at, len(r) - length) + 1))
        out.extend(int(j) for j in r[first : first + length])
        ruined.add(v)
        if len(ruined) >= k_strings:
            break
    return np.array(out, dtype=np.intp)


#: The operators, in the order the adaptive weights are kept.
OPERATORS: dict[str, Operator] = {
    "random": random_removal,
    "related": related_removal,
    "worst": worst_removal,
    "route": route_removal,
    "string": string_removal,
}
