"""Flyable tracks: the paper's B-spline smoothing (section 4), with its constraints guaranteed.

The paper builds the control points of a cubic B-spline from the predicted route: around each
turning vertex B it draws the safety circle of radius R_s, takes the tangents from the
neighbours A and C to that circle (they meet at B'), and adds collinear "extension points" so
the curve passes through the start, the tasks and the end (along the tangent at the start and
end, perpendicular to BB' at a vertex): {A1, A, A2, B1, B', B2, C1, C, C2}. That alone bounds
neither the curvature (a reversal at a task, tasks closer than 2 r_min, r_min > R_s, a start
heading away from the route) nor the clearance (a spline cuts inside its control polygon). So
we build the same kind of path, lines tangent to circles, in a form whose curvature and
clearance we control, turn it into control points, and check the spline itself:

1. **Turns.** The route's turning vertices lie on the zones grown by R_s; consecutive ones around
   the same raw zone point P (the bevels of one grown corner) make one turn, flown on the paper's
   safety circle about P: radius R_s' = R_s plus the spline's inset (see 4). When the planned radius
   r_p exceeds R_s', the circle gets radius r_p and its centre is pushed into the zone so it still
   contains the safety circle of P. Each task (and the start, along the vehicle heading) becomes a
   straight through it, between a turn of radius r_p *into* it and one *out of* it (left or right
   each). r_p is ``turn_radius`` (the pipeline plans 1.5 r_min,
   :func:`planner.tracks.turns.planned_radius`: an autopilot needs turn rate to spare) and at least
   r_min (1 + ``TURN_MARGIN``). The straight reaches c past the stop (the run-out) and
   ``run_in(turn)`` before it (the run-in, :func:`planner.tracks.turns.run_in_length`: leg-by-leg
   guidance settles on the line before the task), at least c; a run-in no zone lets fit is halved
   until it fits (noted), as the last resort after every other heading.
2. **Tangents** (:mod:`planner.tracks.arcs`). Consecutive circles are joined by the tangent line
   that fits both turning directions (Dubins' LSL / RSR / LSR / RSL): "the tangents from A and C to
   the safety circle of B", generalised to chains of circles. A zone circle the taut line would wrap
   by more than pi, while the line without it clears it, is dropped; a pushed circle that overlaps
   its neighbour too much for any tangent is dropped too (step 5 wraps if needed).
3. **Choices.** Each task's heading and turn sides are chosen by dynamic programming over the
   whole route, minimising its length, among: the bisector of the route's turn, the bisector
   rotated by 1/6 and 1/3 of the turn either way, and for turns above 90 deg both
   perpendiculars (a Dubins-style loop around either side); more headings and every side
   combination only when a check rejects these. Tasks closer than 2 r_min get S-bends or
   loops from the same geometry, never a kink. A turn of angle a at a task costs about
   0.08 r_min (60 deg), 0.23 (90), 0.49 (120), 0.91 (150), 1.47 (180) of extra length at
   r_min without run-ins; with the pipeline's geometry (1.5 r_min, run-in 1.5 L1, L1 =
   0.5 r_min as at 200 m/s, 6 deg/s): 0.16 (60), 0.51 (90), 1.07 (120), 1.85 (150), 2.86 (180).
4. **Control points** (:mod:`planner.tracks.control_points`). Each stop gives the paper's extension
   triple ``X - c h, X, X + c h``: the spline passes exactly through X with heading h. Between stops
   the lines and arcs are resampled at one even spacing <= c, i.e. at most ``ARC_STEP_DEG`` apart on
   the tightest circle. A uniform cubic B-spline over points on a circle runs inside it by about r
   (1 - cos step) / 3 and turns correspondingly tighter, so all radii carry that inset: the bounds
   hold on the spline, not only on the circles.
5. **Check and fix.** The spline is sampled (``SAMPLES_PER_SPAN`` per curved span) and
   measured: analytic curvature at the samples, exact distance of the sampled polyline to the
   raw zones. Too much curvature: the turn margin doubles and the track is rebuilt. Too close
   to a zone: on a task's own turns or straight, that choice is banned and the DP re-runs; on a
   line or a zone arc, a *wrap* circle is added about the offending zone point (the taut path
   then goes around it); where a wrap did not help, the choice at the nearer end of that leg is
   banned instead; a dip of a few centimetres inside a safety circle widens every safety circle.
   The rounds end when the choices run out, or after ``MAX_FIXES`` rounds or ``MAX_CHAINS``
   leg evaluations.
6. **Fallbacks.** When the rounds end without a track, :func:`planner.tracks.retry.fallbacks`
   says what to try next, in order: without run-ins, at the minimum radius, the legs
   re-planned with the path predictor at a wider clearance (safety distance + min(r_min,
   safety distance); legs whose ends are closer to a zone than that stay as they are). If
   nothing works, :class:`TrackError` (a PlanningError) names the vehicle, the place and why.

In code, a module per step (this package): :mod:`~planner.tracks.smooth.state` holds the fixed
inputs of one smoothing (:class:`~planner.tracks.smooth.state.Smoothing`) and what its rounds
accumulate (:class:`~planner.tracks.smooth.state.Rounds`: options and bans, wraps, margins,
notes); :mod:`~planner.tracks.smooth.stops` is step 1 (each stop's options and sizes, each
leg's turns), :mod:`~planner.tracks.smooth.choice` steps 2 and 3 (the leg chains, the DP),
:mod:`~planner.tracks.smooth.spline` step 4, :mod:`~planner.tracks.smooth.fix` step 5 and
:mod:`~planner.tracks.smooth.notes` what a finished track notes;
:func:`planner.tracks.smooth.rounds.run` is steps 1 to 5 in rounds (no step raises to steer
another), :func:`smooth_builds` step 6 over the builds of
:func:`planner.tracks.retry.fallbacks` (with :mod:`~planner.tracks.smooth.builds`). Every
track has passed :func:`planner.tracks.track.check_track` before it is returned.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import shapely

from planner.tracks.retry import Build, fallbacks
from planner.tracks.smooth.builds import Legs, finish, prepare, replanned, standing_track
from planner.tracks.smooth.rounds import run
from planner.tracks.smooth.state import (
    ARC_STEP_DEG,
    MAX_CHAINS,
    MAX_FIXES,
    SAMPLES_PER_SPAN,
    TURN_MARGIN,
    Failure,
    TrackError,
    first_round,
    smoothing,
)
from planner.tracks.track import Track, zone_polygons

__all__ = [
    "ARC_STEP_DEG",
    "MAX_CHAINS",
    "MAX_FIXES",
    "SAMPLES_PER_SPAN",
    "TURN_MARGIN",
    "Failure",
    "TrackError",
    "smooth_builds",
    "smooth_route",
]


def smooth_route(
    legs: Sequence,
    *,
    vehicle_id: str,
    r_min: float,
    safety_distance: float,
    zones: Sequence = (),
    start_heading: tuple[float, float] | None = None,
    return_home: bool | None = None,
    task_ids: Sequence[str] | None = None,
    turn_radius: float | None = None,
    run_in: Callable[[float], float] | None = None,
    run_in_scale: Sequence[float] | None = None,
) -> Track:
    """The flyable track of one vehicle along its predicted route.

    Designed for the autopilot (see :mod:`planner.tracks.turns`): the turns at the start and
    the tasks have radius ``turn_radius`` (default r_min (1 + ``TURN_MARGIN``); the pipeline
    passes :func:`planner.tracks.turns.planned_radius`), and each task is entered on a straight
    of ``run_in(turn angle)`` m (default: none; the pipeline passes
    :func:`planner.tracks.turns.run_in_length`) times ``run_in_scale[m]`` for task m (default
    1; the closed loop raises it where a task is flown too far off). Where a zone or a
    neighbouring stop leaves no room, a run-in is shortened (noted); if the track still
    cannot be built, the fallbacks of :func:`planner.tracks.retry.fallbacks` are tried in
    order (without run-ins, at the minimum radius, the legs re-planned with clearance
    ``safety_distance + min(r_min, safety_distance)``; each noted).

    ``legs[m]`` is the polyline (array (k, 2) or a Route with ``.points``) of leg m: start ->
    task 1, task 1 -> task 2, ..., and last task -> home when ``return_home`` (None: inferred
    from the last leg ending at the start). The track leaves the start along ``start_heading``
    (when given), passes exactly through every task and the end, keeps curvature <= 1 / r_min
    and ``safety_distance`` from every raw zone; it has passed :func:`check_track`. Raises
    :class:`TrackError` (a PlanningError) naming the vehicle, the place and why when no such
    track is found.
    """
    built = smooth_builds(
        legs,
        fallbacks([(safety_distance, None)], r_min, turn_radius, run_in),
        vehicle_id=vehicle_id,
        r_min=r_min,
        zones=zones,
        start_heading=start_heading,
        return_home=return_home,
        task_ids=task_ids,
        run_in_scale=run_in_scale,
    )
    if isinstance(built, Failure):
        raise TrackError(built.message)
    return built


def smooth_builds(
    legs: Sequence,
    builds: Sequence[Build],
    *,
    vehicle_id: str,
    r_min: float,
    zones: Sequence = (),
    start_heading: tuple[float, float] | None = None,
    return_home: bool | None = None,
    task_ids: Sequence[str] | None = None,
    run_in_scale: Sequence[float] | None = None,
) -> Track | Failure:
    """Step 6: the track of the first of ``builds`` (:func:`planner.tracks.retry.fallbacks`) that
    meets every bound and passes :func:`planner.tracks.track.check_track`, or the failure of
    the build marked ``reported``. Arguments as :func:`smooth_route`'s."""
    if not legs:
        return Failure(f"vehicle {vehicle_id}: no route to smooth")
    route = prepare(legs, return_home, task_ids)
    zone_list = zone_polygons(zones)
    if not route.flown:
        return standing_track(vehicle_id, route, zone_list)
    scales = None
    if run_in_scale is not None:
        scales = [float(run_in_scale[m]) for m in route.flown if m < route.n_tasks]
    replans: dict[float, list[np.ndarray] | None] = {}
    reported = Failure(f"vehicle {vehicle_id}: nothing to build")
    for build in builds:
        flown_legs = route.flown_legs
        if build.replan is not None:
            if build.replan not in replans:
                replans[build.replan] = replanned(flown_legs, zone_list, build.replan)
            flown_legs = replans[build.replan]
            if flown_legs is None:
                continue  # re-planning changes nothing
        built = _smooth(
            flown_legs, route, build, vehicle_id, r_min, zone_list, start_heading, scales
        )
        if isinstance(built, Track):
            return built
        if build.reported:
            reported = built
    return reported


def _smooth(
    legs: list[np.ndarray],
    route: Legs,
    build: Build,
    vehicle_id: str,
    r_min: float,
    zones: list[shapely.Polygon],
    start_heading: tuple[float, float] | None,
    scales: list[float] | None,
) -> Track | Failure:
    """One build of the flown ``legs``: steps 1 to 5 in rounds, the track finished and
    checked."""
    inp = smoothing(
        legs, vehicle_id, r_min, build.safety, zones, start_heading, route.home, build.turn_radius
    )
    st = first_round(inp, route.home, route.task_ids, build.run_in, scales)
    return finish(run(inp, st), st.notes, route, build, zones, start_heading, r_min)
