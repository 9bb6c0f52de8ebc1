"""Path prediction (the paper's section 2): safe shortest routes between the stops.

Entry point: :class:`PathPlanner` (grow the zones by the clearance, one visibility graph,
A* for one route, every pair at once for the cost matrix); for a scenario,
:func:`scenario_planner` and :func:`cost_matrix`. Modules in the paper's order:
:mod:`~planner.paths.obstacles` (zones grown by the safety distance),
:mod:`~planner.paths.visibility` (the visibility graph), :mod:`~planner.paths.astar`
(eq. (1)), :mod:`~planner.paths.path_planner` (routes and the cost matrix),
:mod:`~planner.paths.route` (the value a route query returns).
"""

from planner.paths.path_planner import (
    CostMatrix,
    PathPlanner,
    cost_matrix,
    scenario_planner,
    unreachable_message,
)
from planner.paths.route import Route

__all__ = [
    "CostMatrix",
    "PathPlanner",
    "Route",
    "cost_matrix",
    "scenario_planner",
    "unreachable_message",
]
