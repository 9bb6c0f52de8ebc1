"""A predicted route: the obstacle-avoiding polyline between two points and its length."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Route:
    """Polyline from start to goal in local metres.

    ``points`` is (k, 2) with k >= 2 (start == goal gives two equal points); ``length`` is its
    length in metres, always finite (an unreachable goal raises
    :class:`planner.errors.UnreachableError` instead).
    """

    points: np.ndarray
    length: float

    @property
    def start(self) -> tuple[float, float]:
        return (float(self.points[0, 0]), float(self.points[0, 1]))

    @property
    def goal(self) -> tuple[float, float]:
        return (float(self.points[-1, 0]), float(self.points[-1, 1]))

    def reversed(self) -> Route:
        """The same route flown from goal to start."""
        return Route(self.points[::-1].copy(), self.length)
