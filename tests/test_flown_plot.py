"""flown.png shows what differs from the plan: flown paths over the planned tracks, a zoom
where they differ most, and each task's miss distance (issue 13)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.patches import Rectangle

from groundstation.demo import FlownTrack, TaskVisit, VehicleReport
from groundstation.flown_plot import KM, flown_figure, largest_difference
from planner.pipeline import plan_scenario

BUMP_M = 700.0  # how far the "flown" path of one vehicle strays from its planned track


@pytest.fixture(scope="module")
def paper_result(paper_scenario):
    return plan_scenario(paper_scenario)


def _flown(result, bump_vehicle: str):
    """Flown tracks from the plan's own flight check, one vehicle pushed BUMP_M north in the
    middle of its flight (so the largest difference is known), and their reports."""
    tracks, reports = [], []
    for plan in result.vehicles:
        if not plan.has_tasks:
            continue
        xy = np.array(plan.flight.path.positions, dtype=float)
        if plan.vehicle.id == bump_vehicle:
            mid = len(xy) // 2
            xy[mid - 3 : mid + 4, 1] += BUMP_M
        t = np.asarray(plan.flight.path.times)
        tracks.append(FlownTrack(plan.vehicle.id, xy, xy[:0], float(t[-1]), t, t * 0.0))
        visits = tuple(
            TaskVisit(f.task_id, k + 1, True, f.miss_m + 1.0, f.radius_m, f.time_s, f.miss_m)
            for k, f in enumerate(plan.flight.tasks)
        )
        reports.append(
            VehicleReport(
                plan.vehicle.id,
                1,
                plan.task_ids,
                visits,
                True,
                True,
                0.0,
                0.0,
                0.0,
                {},
                (),
                0.0,
                plan.vehicle.max_turn_rate,
            )
        )
    return tracks, reports


def test_largest_difference_finds_the_stray(paper_result) -> None:
    tracks, _ = _flown(paper_result, bump_vehicle="3")
    diff = largest_difference(paper_result, tracks)
    assert diff.vehicle == "3"
    assert BUMP_M - 150 < diff.distance_m <= BUMP_M + 150  # the bump, less the plan's own miss
    assert math.isclose(np.hypot(*(diff.flown - diff.planned)), diff.distance_m, rel_tol=1e-6)


def test_flown_png_zooms_where_flown_and_planned_differ_most(paper_scenario, paper_result):
    tracks, reports = _flown(paper_result, bump_vehicle="3")
    fig = flown_figure(paper_scenario, paper_result, reports, tracks)
    main, zoom = fig.axes[0], fig.axes[1]
    diff = largest_difference(paper_result, tracks)
    x0, x1 = zoom.get_xlim()
    y0, y1 = zoom.get_ylim()
    fx, fy = diff.flown / KM
    assert x0 < fx < x1 and y0 < fy < y1  # the zoom holds the difference ...
    mx0, mx1 = main.get_xlim()
    assert (x1 - x0) < (mx1 - mx0) / 10  # ... at a scale where it shows
    assert f"{diff.distance_m:.0f} m" in [t.get_text() for t in zoom.texts]
    assert "vehicle 3" in zoom.get_title()
    outlined = [p for p in main.patches if isinstance(p, Rectangle)]
    assert len(outlined) == 1 and math.isclose(outlined[0].get_width(), x1 - x0, rel_tol=0.3)


def test_flown_png_draws_the_flown_path_not_a_copy_of_the_plan(paper_scenario, paper_result):
    tracks, reports = _flown(paper_result, bump_vehicle="3")
    fig = flown_figure(paper_scenario, paper_result, reports, tracks)
    main = fig.axes[0]
    (flown,) = [c for c in main.collections if c.get_label() == "flown (simulated autopilot)"]
    segments = flown.get_segments()
    assert len(segments) == len(tracks)
    for seg, track in zip(segments, tracks, strict=True):
        assert np.allclose(seg, track.mission_xy / KM)
    # beneath it, the planned tracks in the vehicles' colours (plan.png's map)
    planned = [c for c in main.collections if isinstance(c, LineCollection)]
    assert any(len(c.get_segments()) == len(tracks) and c is not flown for c in planned)


def test_each_task_has_its_miss_distance(paper_scenario, paper_result) -> None:
    tracks, reports = _flown(paper_result, bump_vehicle="1")
    fig = flown_figure(paper_scenario, paper_result, reports, tracks)
    texts = [t.get_text() for t in fig.axes[0].texts]
    for report in reports:
        for visit in report.visits:
            assert f"miss {visit.closest_m:.0f} m" in texts
    assert sum(1 for t in texts if t.startswith("miss ")) == len(paper_scenario.tasks)
