"""flown.png: what the simulated vehicles flew, against what was planned.

The map is plan.png's (:func:`groundstation.plot.draw_plan`: planned tracks in each
vehicle's colour) with every flown path over it as a thin dark line and, at each task, the
flown miss distance. Where the two differ most (the flown sample farthest from its
vehicle's planned track) a zoom panel shows both at a scale where the difference is
visible, with the distance drawn and labelled; its window is outlined on the map. Beside
them each vehicle's turn rate over time against its limit, as the paper's Fig. 7.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from groundstation.plot import KM, add_scale_bar, draw_plan
from planner.plan_result import PlanResult
from planner.scenario import Scenario

FLOWN = "#222222"
WITHIN = "#1e7b34"
MISSED = "#d62728"


@dataclass(frozen=True)
class Difference:
    """Where a flown path is farthest from its vehicle's planned track."""

    vehicle: str
    flown: np.ndarray  # (2,) the flown sample, m
    planned: np.ndarray  # (2,) the nearest point of the planned track, m
    distance_m: float


def largest_difference(result: PlanResult, tracks: Sequence) -> Difference | None:
    """The flown sample farthest from its own vehicle's planned (smoothed) track, over every
    vehicle; None when nothing was flown."""
    best: Difference | None = None
    for flown in tracks:
        plan = result.vehicle(flown.vehicle)
        xy = flown.xy
        if plan.track is None or len(xy) == 0:
            continue
        line = shapely.LineString(plan.track.points)
        d = shapely.distance(shapely.points(xy), line)
        k = int(np.argmax(d))
        if best is None or d[k] > best.distance_m:
            nearest = line.interpolate(line.project(shapely.Point(xy[k])))
            best = Difference(flown.vehicle, xy[k], np.asarray(nearest.coords[0]), float(d[k]))
    return best


def flown_figure(
    scenario: Scenario,
    result: PlanResult,
    reports: Sequence,
    tracks: Sequence,
    *,
    flown_by: str = "simulated autopilot",
):
    """The whole flown.png figure (see the module docstring)."""
    n = len(tracks)
    fig = Figure(figsize=(16, 9), dpi=100)
    FigureCanvasAgg(fig)
    outer = fig.add_gridspec(1, 2, width_ratios=[1.3, 1.0], left=0.05, right=0.97, wspace=0.15)
    right = outer[0, 1].subgridspec(2, 1, height_ratios=[1.1, 1.0], hspace=0.25)
    rates = right[1, 0].subgridspec(max(n, 1), 1, hspace=1.0)
    ax = fig.add_subplot(outer[0, 0])
    colours = draw_plan(ax, scenario, result)
    _draw_flown(ax, tracks, label=flown_by)
    _draw_misses(ax, scenario, reports)
    ax.set_title(f"{scenario.name}: flown (dark) over the planned tracks", fontsize=11)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.05, 0.0), fontsize=8)
    diff = largest_difference(result, tracks)
    zoom = fig.add_subplot(right[0, 0])
    if diff is not None:
        _draw_zoom(zoom, ax, scenario, result, tracks, diff, colours)
    add_scale_bar(ax)
    for k, flown in enumerate(tracks):
        _draw_turn_rate(fig.add_subplot(rates[k, 0]), result, flown, colours, last=k == n - 1)
    return fig


def write_flown_png(
    path: Path, scenario, result, reports, tracks, *, flown_by: str = "simulated autopilot"
) -> Path:
    """Render :func:`flown_figure` to ``path`` (PNG); ``flown_by`` names who flew."""
    flown_figure(scenario, result, reports, tracks, flown_by=flown_by).savefig(path, format="png")
    return Path(path)


def _draw_flown(ax: Axes, tracks: Sequence, *, label: str | None = None) -> None:
    """Every flown path, mission part solid and RTL dotted, one collection each."""
    ax.add_collection(
        LineCollection(
            [t.mission_xy / KM for t in tracks],
            colors=FLOWN,
            linewidths=0.9,
            zorder=7,
            label=f"flown ({label})" if label else None,
        )
    )
    rtl = [t.rtl_xy / KM for t in tracks if len(t.rtl_xy) > 1]
    if rtl:
        ax.add_collection(
            LineCollection(
                rtl,
                colors=FLOWN,
                linewidths=0.8,
                linestyles=":",
                zorder=7,
                label="flown RTL (autopilot)" if label else None,
            )
        )


def _draw_misses(ax: Axes, scenario: Scenario, reports: Sequence) -> None:
    """Each task's flown miss distance below its label, green within the radius, red not."""
    for report in reports:
        for visit in report.visits:
            x, y = np.asarray(scenario.task(visit.task).position) / KM
            within = visit.reached and visit.closest_m <= visit.radius_m
            ax.annotate(
                f"miss {visit.closest_m:.0f} m",
                (x, y),
                xytext=(5, -11),
                textcoords="offset points",
                fontsize=6.5,
            ).set(color=WITHIN if within else MISSED, weight="bold", zorder=10)


def _draw_zoom(zoom: Axes, ax: Axes, scenario, result, tracks, diff: Difference, colours):
    """Planned tracks, waypoints and flown paths around ``diff``, the gap drawn and labelled;
    its window outlined on the map ``ax``."""
    half = max(4 * diff.distance_m, 8 * scenario.mission.acceptance_radius, 200.0) / KM
    cx, cy = (diff.flown + diff.planned) / 2 / KM
    for plan in result.vehicles:
        if plan.track is None:
            continue
        colour = colours[plan.vehicle.id]
        zoom.plot(*(np.asarray(plan.track.points).T / KM), color=colour, lw=2.0)
        zoom.plot(*(np.asarray(plan.waypoints).T / KM), "o", ms=3, mfc="white", mec=colour)
    _draw_flown(zoom, tracks)
    for task in scenario.tasks:
        zoom.plot(*(np.asarray(task.position) / KM), "s", ms=6, color="white", mec="black")
    gap = np.vstack([diff.flown, diff.planned]) / KM
    zoom.plot(gap[:, 0], gap[:, 1], color=MISSED, lw=1.4, marker="o", ms=3)
    zoom.annotate(
        f"{diff.distance_m:.0f} m", gap.mean(axis=0), xytext=(6, 6), textcoords="offset points"
    ).set(color=MISSED, weight="bold", fontsize=9)
    zoom.set_xlim(cx - half, cx + half)
    zoom.set_ylim(cy - half, cy + half)
    zoom.set_aspect("equal", adjustable="box")
    zoom.tick_params(labelsize=7)
    zoom.set_title(
        f"zoom: largest difference, vehicle {diff.vehicle} flown {diff.distance_m:.0f} m "
        "from its planned track",
        fontsize=9,
    )
    ax.add_patch(
        Rectangle(
            (cx - half, cy - half), 2 * half, 2 * half, fill=False, ec=MISSED, lw=1.0, zorder=11
        )
    )


def _draw_turn_rate(sub: Axes, result: PlanResult, flown, colours, *, last: bool) -> None:
    """One vehicle's turn rate over simulated time against its limit; dotted: RTL starts."""
    limit = result.vehicle(flown.vehicle).vehicle.max_turn_rate
    sub.plot(flown.t, flown.turn_rate, color=colours[flown.vehicle], linewidth=1.0)
    for sign in (1, -1):
        sub.axhline(sign * limit, color="black", linestyle="--", linewidth=0.8)
    sub.axvline(flown.t_split, color="grey", linestyle=":", linewidth=0.8)
    sub.set_ylim(-1.3 * limit, 1.3 * limit)
    sub.set_ylabel("deg/s", fontsize=7)
    sub.set_title(
        f"vehicle {flown.vehicle}: turn rate, limit ±{limit:g} deg/s (dotted: RTL)", fontsize=8
    )
    sub.tick_params(labelsize=6)
    if last:
        sub.set_xlabel("simulated time, s", fontsize=7)
