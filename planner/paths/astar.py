"""A* over the visibility graph, the paper's improved A* (Qi et al. 2016, section 2, eq. (1)).

From the current path point d the search expands the zone vertices directly visible from it and
ranks them by

    f(d) = g(d) + lambda * h(d)                                            (1)

g(d) the true length flown from the start to d, h(d) the straight-line distance from d to the goal.
With lambda = 1 (the default) h is admissible and consistent, so A* returns the exact shortest path
(tests check it equals Dijkstra). lambda > 1 makes the search greedier: it expands fewer vertices,
and the path it returns is at most lambda times longer than the shortest (weighted A*, no
re-expansions); the paper's lambda is this weight.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np


def astar(
    indptr: Sequence[int],
    indices: Sequence[int],
    weights: Sequence[float],
    xy: np.ndarray,
    start: dict[int, float],
    goal: dict[int, float],
    goal_xy: np.ndarray,
    lam: float = 1.0,
) -> tuple[list[int], float, int] | None:
    """Shortest start-to-goal path through the graph (CSR ``indptr, indices, weights``).

    The CSR parts may be arrays or (faster here) Python lists.

    The start and goal are free points: ``start`` maps the nodes visible from the start to their
    distance, ``goal`` the nodes visible from the goal. Returns ``(nodes, length, expansions)``
    (the node sequence between start and goal) or None when the goal cannot be reached.
    """
    if lam < 1 or not math.isfinite(lam):
        raise ValueError(f"lambda must be finite and >= 1, got {lam}")
    h = (lam * np.hypot(xy[:, 0] - goal_xy[0], xy[:, 1] - goal_xy[1])).tolist()
    goal_id = -1
    g, parent, heap = _seed(start, h)
    closed: set[int] = set()
    best_goal = math.inf
    expansions = 0
    while heap:
        _, gv, v = heapq.heappop(heap)
        if v == goal_id:
            break
        if v in closed or gv > g.get(v, math.inf):
            continue
        closed.add(v)
        expansions += 1
        if v in goal:
            total = gv + goal[v]
            if total < best_goal:
                best_goal = total
                parent[goal_id] = v
                heapq.heappush(heap, (total, total, goal_id))
        for k in range(indptr[v], indptr[v + 1]):
            w = indices[k]
            if w in closed:
                continue
            gw = gv + weights[k]
            if gw < g.get(w, math.inf):
                g[w] = gw
                parent[w] = v
                heapq.heappush(heap, (gw + h[w], gw, w))
    if not math.isfinite(best_goal):
        return None
    return _walk_back(parent, goal_id), best_goal, expansions


def _walk_back(parent: dict[int, int], goal_id: int) -> list[int]:
    """The nodes from the start to the goal, following ``parent`` back from the goal."""
    path = []
    v = parent[goal_id]
    while v >= 0:
        path.append(v)
        v = parent[v]
    path.reverse()
    return path


def _seed(
    start: dict[int, float], h: list[float]
) -> tuple[dict[int, float], dict[int, int], list[tuple[float, float, int]]]:
    """The search's costs, parents and open heap with the nodes the start sees."""
    g: dict[int, float] = {}
    parent: dict[int, int] = {}
    heap: list[tuple[float, float, int]] = []
    for v, dist in start.items():
        if dist < g.get(v, math.inf):
            g[v] = dist
            parent[v] = -2  # reached straight from the start
            heapq.heappush(heap, (dist + h[v], dist, v))
    return g, parent, heap
