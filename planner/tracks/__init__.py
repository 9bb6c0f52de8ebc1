"""Tracks (the paper's section 4): from a predicted route to waypoints an autopilot flies.

Entry point: :func:`planner.tracks.flyable.flyable_track` (the pipeline's: smooth, sample and fly
one vehicle's route, building again as :mod:`~planner.tracks.retry` decides; not imported here, so
the flight model alone stays light to import); its parts :func:`smooth_route` (a route to a flyable
B-spline track) and :func:`sample_waypoints` (as few waypoints as keep within the allowed
deviation). Modules: :mod:`~planner.tracks.turns` (the turns an autopilot can fly at the stops),
:mod:`~planner.tracks.arcs` (tangent chains of lines and arcs),
:mod:`~planner.tracks.control_points` and :mod:`~planner.tracks.bspline` (the cubic B-spline),
:mod:`~planner.tracks.smooth` (the steps in order), :mod:`~planner.tracks.retry` (the one retry
policy), :mod:`~planner.tracks.flyable` (the closed loop), :mod:`~planner.tracks.track` (the value
and its independent check), :mod:`~planner.tracks.sample` (waypoints), :mod:`~planner.tracks.flight`
(ArduPlane's L1 guidance flying them) and
:mod:`~planner.tracks.flight_check` (the plan's tasks as flown).
"""

from planner.tracks.sample import sample_waypoints
from planner.tracks.smooth import TrackError, smooth_route
from planner.tracks.track import Track, check_track

__all__ = [
    "Track",
    "TrackError",
    "check_track",
    "sample_waypoints",
    "smooth_route",
]
