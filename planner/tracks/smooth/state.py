"""The bounds of one smoothing's rounds, its error and failure values, and the legs as
polylines."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.errors import PlanningError

#: Largest angle between consecutive control points on an arc.
ARC_STEP_DEG = 5.0
#: Turns are planned this much wider than r_min (relative): the spline's curvature stays
#: below 1 / r_min with room to spare, and a vehicle flying the waypoints keeps some turn rate
#: to correct tracking errors (with none, any lag on a tightest turn drifts outwards).
TURN_MARGIN = 0.05
#: Samples per curved span of the spline (straight spans need only their ends).
SAMPLES_PER_SPAN = 12
#: Check-and-fix rounds before giving up.
MAX_FIXES = 40
#: Leg chains evaluated (over all rounds) before giving up: bounds the time of hopeless cases
#: (about a second) deterministically.
MAX_CHAINS = 5_000


class TrackError(PlanningError):
    """A vehicle's route cannot be smoothed into a track that meets every constraint."""


@dataclass(frozen=True)
class Failure:
    """Why no track was built (the message names the vehicle, the place and why)."""

    message: str


def leg_points(leg: object) -> np.ndarray:
    """The leg's polyline (array or Route) as (k, 2) floats without repeated points."""
    pts = np.asarray(getattr(leg, "points", leg), dtype=float).reshape(-1, 2)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-9 * max(1.0, float(np.abs(pts).max()))
    return pts[keep]
