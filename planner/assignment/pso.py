"""The paper's improved PSO for task assignment (Qi et al. 2016, section 3.2), vectorised.

A particle is an N x M matrix x_ij, "the fitness of vehicle i doing task j".
The whole swarm (Q particles) is one (Q, N, M) array and each iteration is
eq. (2) and (3) as array expressions:

    v <- omega v + c1 r1 (p_n - x) + c2 r2 (p_g - x)        (2)
    x <- x + v                                              (3)

with r1, r2 uniform on [0, 1] drawn per element, p_n each particle's best
position so far and p_g the swarm's best. Defaults: Q = 40, 150 iterations,
omega = 0.7298, c1 = c2 = 1.49618 (Clerc's constriction values; the paper
gives no numbers). Initial x uniform on [0, 1], v uniform on [-0.1, 0.1].

Decoding (the paper leaves it open; this is ours):

- task j goes to ``argmax_i x_ij`` over the vehicles able to do it
  (capable, reachable); it stays unassigned when that maximum is below
  ``threshold`` (default 0.5, the middle of the initial range), which lets the
  swarm learn to drop tasks;
- each vehicle visits its tasks in descending x_ij;
- *repair*: walking each route in that order, a task is skipped (left
  unassigned) when its value at the arrival time would be <= 0 or when flying
  there (and home, with ``return_home``) would exceed the range. The decoded
  plan is therefore always valid, and the fitness of a particle is the docs/objective.md
  objective of its repaired plan.

The walk is vectorised over particles and vehicles at once (a loop over the
position in the route, at most the longest route).
"""

from __future__ import annotations

import numpy as np

from planner.assignment.objective import value_at
from planner.assignment.problem import Problem
from planner.assignment.registry import Solution, register


def decode(
    problem: Problem, x: np.ndarray, threshold: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Repaired plans of a swarm ``x`` (Q, N, M): (fitness (Q,), routes (Q, N, L), -1 padded)."""
    q, n, m = x.shape
    able = problem.capable & np.isfinite(problem.start_dist)  # (N, M)
    masked = np.where(able[None], x, -np.inf)
    owner = np.argmax(masked, axis=1)  # (Q, M)
    top = np.take_along_axis(masked, owner[:, None, :], axis=1)[:, 0, :]
    assigned = top >= threshold
    # order every particle's tasks by (vehicle, -x): unassigned tasks sort last
    vehicle_key = np.where(assigned, owner, n)
    order = np.lexsort((-top, vehicle_key), axis=-1)  # (Q, M)
    sorted_vehicle = np.take_along_axis(vehicle_key, order, axis=1)
    counts = np.stack([(vehicle_key == i).sum(axis=1) for i in range(n)], axis=1)  # (Q, N)
    first = np.concatenate((np.zeros((q, 1), dtype=int), np.cumsum(counts, axis=1)[:, :-1]), axis=1)
    width = max(int(counts.max(initial=0)), 1)
    rank = np.arange(m)[None, :] - np.take_along_axis(
        first, np.minimum(sorted_vehicle, n - 1), axis=1
    )
    plan = np.full((q, n, width), -1, dtype=np.intp)
    rows = np.repeat(np.arange(q), m)
    keep = sorted_vehicle.ravel() < n
    plan[rows[keep], sorted_vehicle.ravel()[keep], rank.ravel()[keep]] = order.ravel()[keep]
    return _walk(problem, plan)


def _walk(problem: Problem, plan: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fly every route of ``plan`` (Q, N, L) in order, skipping tasks that are unprofitable or
    break the range; returns (objective (Q,), the routes actually flown (Q, N, L))."""
    q, n, width = plan.shape
    veh = np.arange(n)[None, :]
    at = np.full((q, n), -1, dtype=np.intp)  # -1: still at the start
    dist = np.zeros((q, n))
    busy = np.zeros((q, n))  # service time spent so far
    total = np.zeros(q)
    flown = np.full_like(plan, -1)
    count = np.zeros((q, n), dtype=np.intp)
    home = problem.home_dist.T  # (N, M)
    for step in range(width):
        task = plan[:, :, step]
        real = task >= 0
        tk = np.where(real, task, 0)
        leg = np.where(
            at < 0, problem.start_dist[veh, tk], problem.task_dist[np.maximum(at, 0), tk]
        )
        d = dist + leg
        t = d / problem.speed[None, :] + busy
        value = _values(problem, tk, t)
        need = d + (home[veh, tk] if problem.return_home else 0.0)
        take = real & (value > 0) & (need <= problem.range[None, :])
        total += np.where(take, value, 0.0).sum(axis=1)
        dist = np.where(take, d, dist)
        busy = np.where(take, busy + problem.service[tk], busy)
        at = np.where(take, tk, at)
        qi, ni = np.nonzero(take)
        flown[qi, ni, count[qi, ni]] = tk[qi, ni]
        count += take
    return total, flown


def _values(problem: Problem, tasks: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Value (docs/objective.md) of vehicle i (axis 1) doing ``tasks`` (Q, N) at ``t`` (Q, N)."""
    return value_at(problem, np.arange(tasks.shape[1])[None, :], tasks, t)


def step(
    x: np.ndarray,
    v: np.ndarray,
    p_best: np.ndarray,
    g_best: np.ndarray,
    r1: np.ndarray,
    r2: np.ndarray,
    omega: float,
    c1: float,
    c2: float,
) -> tuple[np.ndarray, np.ndarray]:
    """One swarm update: eq. (2) for the velocities, then eq. (3) for the positions."""
    v = omega * v + c1 * r1 * (p_best - x) + c2 * r2 * (g_best - x)  # eq. (2)
    return x + v, v  # eq. (3)


def solve_pso(
    problem: Problem,
    *,
    seed: int = 0,
    particles: int = 40,
    iterations: int = 150,
    omega: float = 0.7298,
    c1: float = 1.49618,
    c2: float = 1.49618,
    threshold: float = 0.5,
) -> list[list[int]]:
    """The best plan the swarm finds (see the module docstring); seeded by ``seed``."""
    rng = np.random.default_rng(seed)
    n, m = problem.n_vehicles, problem.n_tasks
    if n == 0 or m == 0:
        return [[] for _ in range(n)]
    shape = (particles, n, m)
    x = rng.uniform(0.0, 1.0, shape)
    v = rng.uniform(-0.1, 0.1, shape)
    fit, routes = decode(problem, x, threshold)
    p_best, p_fit = x.copy(), fit.copy()
    g = int(np.argmax(fit))
    g_best, g_fit, g_routes = x[g].copy(), float(fit[g]), routes[g].copy()
    for _ in range(iterations):
        r1 = rng.random(shape)
        r2 = rng.random(shape)
        x, v = step(x, v, p_best, g_best[None], r1, r2, omega, c1, c2)
        fit, routes = decode(problem, x, threshold)
        better = fit > p_fit
        p_best[better], p_fit[better] = x[better], fit[better]
        g = int(np.argmax(p_fit))
        if p_fit[g] > g_fit:
            g_best, g_fit = p_best[g].copy(), float(p_fit[g])
            g_routes = routes[g].copy()  # p_fit[g] beat every earlier fitness: improved just now
    return [[int(j) for j in row if j >= 0] for row in g_routes]


@register("pso", "the paper's improved PSO, eq. (2) and (3)", rank=20)
def pso_solver(problem: Problem, *, seed: int = 0, **options) -> Solution:
    return Solution(solve_pso(problem, seed=seed, **options))
