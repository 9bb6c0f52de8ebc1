"""Step 6's parts: a vehicle's legs as smoothed (zero-length legs are not flown), the legs
re-planned at a wider clearance, and a build's track finished (its notes, the skipped legs'
stops) and checked. Which builds to try, in which order, is :mod:`planner.tracks.retry`'s."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from planner.errors import MavplanError
from planner.tracks.retry import Build
from planner.tracks.smooth.spline import Smoothed
from planner.tracks.smooth.state import Failure, leg_points
from planner.tracks.track import Track, check_track, polyline_clearance


@dataclass(frozen=True, eq=False)
class Legs:
    """A vehicle's legs as smoothed. A leg of zero length (a task where the previous stop is)
    is not flown: its stop shares the previous one's sample. Stop k (k >= 1) ends leg k - 1;
    ``kept[k]`` is its stop among the flown legs'."""

    all: list[np.ndarray]
    flown: list[int]  # the legs with a length
    kept: list[int]
    n_tasks: int
    home: bool  # the flown legs end at home
    task_ids: list[str]  # of the flown legs' tasks

    @property
    def flown_legs(self) -> list[np.ndarray]:
        return [self.all[m] for m in self.flown]

    @property
    def task_points(self) -> list[np.ndarray]:
        return [p[-1] for p in self.all[: self.n_tasks]]


def prepare(legs: Sequence, return_home: bool | None, task_ids: Sequence[str] | None) -> Legs:
    """The legs as smoothed (``return_home`` None: inferred from the last leg ending at the
    start)."""
    pts = [leg_points(leg) for leg in legs]
    if return_home is None:
        return_home = bool(np.allclose(pts[-1][-1], pts[0][0], atol=1e-6))
    n_tasks = len(pts) - int(return_home)
    ids = list(task_ids) if task_ids is not None else [f"#{m + 1}" for m in range(n_tasks)]
    flown = [m for m, p in enumerate(pts) if len(p) >= 2]
    kept = [0] + [len([f for f in flown if f <= m]) for m in range(len(pts))]
    home = bool(flown) and return_home and flown[-1] == len(pts) - 1
    return Legs(pts, flown, kept, n_tasks, home, [ids[m] for m in flown if m < n_tasks])


def replanned(
    legs: list[np.ndarray], zones: list[shapely.Polygon], clearance: float
) -> list[np.ndarray] | None:
    """The legs re-planned to keep ``clearance`` from the zones (a leg whose ends are closer
    than that stays as it was), or None when none changes."""
    from planner.paths import PathPlanner  # path prediction, one layer down

    if not zones:
        return None
    union = shapely.union_all(zones)
    stops = [leg[0] for leg in legs] + [legs[-1][-1]]
    free = shapely.distance(shapely.points(np.array(stops)), union) >= clearance
    if not free.any():
        return None
    planner = PathPlanner([list(z.exterior.coords)[:-1] for z in zones], clearance=clearance)
    out, changed = [], False
    for m, leg in enumerate(legs):
        if free[m] and free[m + 1]:
            try:
                new = np.asarray(planner.route(tuple(leg[0]), tuple(leg[-1])).points, dtype=float)
            except MavplanError:
                new = leg
            changed = changed or len(new) != len(leg) or not np.allclose(new, leg)
            out.append(leg_points(new))
        else:
            out.append(leg)
    return out if changed else None


def standing_track(vehicle_id: str, route: Legs, zones: list[shapely.Polygon]) -> Track:
    """The track of a vehicle whose every task is where it starts: its start alone."""
    start = route.all[0][:1].copy()
    n = route.n_tasks
    clearance = polyline_clearance(start, zones)
    return Track(vehicle_id, start, (0,) * n, 0.0, (0.0,) * len(route.all), 0.0, clearance, (), 0.0)


def finish(
    built: Smoothed | Failure,
    notes: list[str],
    route: Legs,
    build: Build,
    zones: list[shapely.Polygon],
    start_heading: tuple[float, float] | None,
    r_min: float,
) -> Track | Failure:
    """The smoothed track with the rounds' ``notes`` and the build's, and the skipped legs'
    stops, re-checked (:func:`planner.tracks.track.check_track`)."""
    if isinstance(built, Failure):
        return built
    predicted = float(sum(np.hypot(*np.diff(p, axis=0).T).sum() for p in route.flown_legs))
    track = dataclasses.replace(
        built.track,
        notes=tuple(dict.fromkeys([*notes, *build.notes])),
        predicted_length=predicted,
    )
    if len(route.flown) != len(route.all):
        at = built.stop_samples
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(track.points, axis=0).T))])
        stop_at = [at[route.kept[k]] for k in range(len(route.all) + 1)]
        track = dataclasses.replace(
            track,
            task_indices=tuple(stop_at[1 : 1 + route.n_tasks]),
            leg_lengths=tuple(float(x) for x in np.diff(cum[stop_at])),
        )
    problems = check_track(
        track,
        r_min=r_min,
        safety_distance=build.safety,
        zones=zones,
        task_points=route.task_points,
        start_heading=start_heading,
    )
    return Failure("; ".join(problems)) if problems else track
