"""plan.png: a map of the plan a person reads at a glance.

No-fly zones filled, their safety margins as dashed outlines, each vehicle in
its own colour: predicted route dashed, smoothed track solid, waypoints as
small dots, tasks labelled with their id and ``v<vehicle>#<order>``; legend,
scale bar, equal aspect, axes in km of the scenario's local frame.

:func:`draw_plan` draws the map on any axes so that other figures (the demo's
flown tracks) can draw over the same base.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never open a window

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.patches import Polygon as PolygonPatch
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from shapely.geometry import Polygon
from shapely.ops import polylabel

from planner.plan_result import PlanResult
from planner.scenario import Scenario

KM = 1000.0
ZONE_FACE = "#c0392b"
ZONE_EDGE = "#7b241c"
UNASSIGNED = "#7f8c8d"
#: Above this many tasks the map is drawn larger with small, unboxed labels.
CROWDED_TASKS = 40


def vehicle_colours(scenario: Scenario) -> dict[str, str]:
    """One distinct colour per vehicle id (tab10, then tab20 for larger fleets)."""
    cmap = plt.get_cmap("tab10" if len(scenario.vehicles) <= 10 else "tab20")
    n = cmap.N
    return {v.id: matplotlib.colors.to_hex(cmap(k % n)) for k, v in enumerate(scenario.vehicles)}


def draw_plan(ax: Axes, scenario: Scenario, result: PlanResult | None = None) -> dict[str, str]:
    """Draw zones, margins and (when ``result`` is given) routes, tracks, waypoints and tasks.

    Coordinates are the scenario's local frame in km. Returns the vehicle colours
    used, so that a caller drawing over the map (flown tracks) can match them.
    """
    colours = vehicle_colours(scenario)
    for zone in scenario.zones:
        poly = Polygon(zone.polygon)
        margin = poly.buffer(scenario.safety_distance, quad_segs=16)
        ax.add_patch(
            PolygonPatch(
                np.asarray(margin.exterior.coords) / KM,
                closed=True,
                fill=False,
                edgecolor=ZONE_EDGE,
                linestyle=(0, (4, 3)),
                linewidth=0.8,
                zorder=1,
            )
        )
        ax.add_patch(
            PolygonPatch(
                np.asarray(poly.exterior.coords) / KM,
                closed=True,
                facecolor=ZONE_FACE,
                edgecolor=ZONE_EDGE,
                alpha=0.45,
                linewidth=1.0,
                zorder=2,
            )
        )
        # The pole of inaccessibility: the label sits as deep inside the zone as it can.
        cx, cy = polylabel(poly, tolerance=poly.length / 200).coords[0]
        ax.annotate(
            zone.id,
            (cx / KM, cy / KM),
            ha="center",
            va="center",
            fontsize=8,
            color="white",
            weight="bold",
            zorder=3,
        )

    assigned: dict[int, tuple[str, int]] = {}
    if result is not None:
        for plan in result.vehicles:
            vid, colour = plan.vehicle.id, colours[plan.vehicle.id]
            for order, j in enumerate(plan.task_indices, start=1):
                assigned[j] = (vid, order)
            if not plan.has_tasks:
                continue
            route = np.asarray(plan.route_points) / KM
            ax.plot(
                route[:, 0],
                route[:, 1],
                color=colour,
                linestyle=(0, (5, 3)),
                linewidth=1.0,
                alpha=0.8,
                zorder=4,
            )
            if plan.track is not None:
                track = np.asarray(plan.track.points) / KM
                ax.plot(track[:, 0], track[:, 1], color=colour, linewidth=1.8, zorder=5)
            wps = np.asarray(plan.waypoints) / KM
            ax.plot(
                wps[:, 0],
                wps[:, 1],
                linestyle="none",
                marker="o",
                markersize=2.5,
                markerfacecolor="white",
                markeredgecolor=colour,
                markeredgewidth=0.8,
                zorder=6,
            )
            _draw_flight(ax, scenario, plan, colour)

    arrow = 0.06 * _extent_km(scenario)
    for vehicle in scenario.vehicles:
        x, y = np.asarray(vehicle.position) / KM
        colour = colours[vehicle.id]
        ax.plot(
            x,
            y,
            marker="o",
            markersize=8,
            color=colour,
            markeredgecolor="black",
            markeredgewidth=0.6,
            linestyle="none",
            zorder=8,
        )
        if vehicle.heading_vector is not None:
            hx, hy = vehicle.heading_vector
            ax.annotate(
                "",
                xy=(x + arrow * hx, y + arrow * hy),
                xytext=(x, y),
                arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.6},
                zorder=8,
            )
        ax.annotate(
            f"V{vehicle.id}",
            (x, y),
            xytext=(0, -13),
            textcoords="offset points",
            ha="center",
            fontsize=8,
            weight="bold",
            color=colour,
            zorder=9,
        )

    # Many tasks: smaller labels on one line, without boxes, so that they overlap less.
    crowded = len(scenario.tasks) > CROWDED_TASKS
    for j, task in enumerate(scenario.tasks):
        x, y = np.asarray(task.position) / KM
        sep = " " if crowded else "\n"
        if j in assigned:
            vid, order = assigned[j]
            colour, label = colours[vid], f"{task.id}{sep}v{vid}#{order}"
        else:
            colour, label = UNASSIGNED, f"{task.id}{sep}unassigned"
        ax.plot(
            x,
            y,
            marker="s",
            markersize=4 if crowded else 6,
            color=colour,
            markeredgecolor="black",
            markeredgewidth=0.6,
            linestyle="none",
            zorder=8,
        )
        box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": colour, "lw": 0.6, "alpha": 0.85}
        ax.annotate(
            label,
            (x, y),
            xytext=(3, 3) if crowded else (5, 4),
            textcoords="offset points",
            fontsize=4.5 if crowded else 7,
            color="black",
            zorder=9,
            bbox=None if crowded else box,
        )

    ax.set_aspect("equal", adjustable="datalim")
    origin = scenario.origin
    ax.set_xlabel(f"x east (km from origin {origin.lat:.5f}, {origin.lon:.5f})")
    ax.set_ylabel("y north (km)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    ax.autoscale_view()
    return colours


MISS = "#d62728"


def _draw_flight(ax: Axes, scenario: Scenario, plan, colour: str) -> None:
    """The plan-time flown path (thin dotted) and a red ring on each task passed outside
    its acceptance radius, labelled with the miss."""
    flight = plan.flight
    if flight is None:
        return
    flown = np.asarray(flight.path.positions) / KM
    # Thin every few samples: the path is smooth, the plot need not carry 10^4 points.
    step = max(1, len(flown) // 4000)
    flown = np.vstack([flown[::step], flown[-1:]])
    ax.plot(
        flown[:, 0], flown[:, 1], color=colour, linewidth=0.8, linestyle=":", alpha=0.9, zorder=6
    )
    for task in flight.misses:
        x, y = np.asarray(scenario.task(task.task_id).position) / KM
        ax.plot(
            x,
            y,
            marker="o",
            markersize=13,
            markerfacecolor="none",
            markeredgecolor=MISS,
            markeredgewidth=1.6,
            linestyle="none",
            zorder=10,
        )
        miss = f"{task.miss_m:.0f} m" if np.isfinite(task.miss_m) else "not flown"
        ax.annotate(
            f"missed {miss}",
            (x, y),
            xytext=(6, -11),
            textcoords="offset points",
            fontsize=6.5,
            color=MISS,
            weight="bold",
            zorder=10,
        )


def _extent_km(scenario: Scenario) -> float:
    """The larger side of the box holding every start, task and zone vertex, km."""
    pts = [*scenario.points, *(p for z in scenario.zones for p in z.polygon)]
    xy = np.asarray(pts, dtype=float) / KM
    return float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]), 1e-3))


def legend_handles(scenario: Scenario, result: PlanResult | None) -> list:
    colours = vehicle_colours(scenario)
    handles: list = []
    for vehicle in scenario.vehicles:
        plan = result.vehicle(vehicle.id) if result is not None else None
        n = len(plan.task_indices) if plan is not None else None
        tasks = "" if n is None else f": {n} task" + ("" if n == 1 else "s")
        handles.append(
            Line2D(
                [],
                [],
                color=colours[vehicle.id],
                linewidth=2.5,
                label=f"vehicle {vehicle.id}{tasks}",
            )
        )
    handles += [
        Line2D([], [], color="black", linewidth=1.8, label="smoothed track"),
        Line2D(
            [], [], color="black", linestyle=":", linewidth=0.8, label="flown by guidance model"
        ),
        Line2D(
            [], [], color="black", linestyle=(0, (5, 3)), linewidth=1.0, label="predicted route"
        ),
        Line2D(
            [],
            [],
            linestyle="none",
            marker="o",
            markersize=4,
            markerfacecolor="white",
            markeredgecolor="black",
            label="waypoint",
        ),
        Line2D(
            [],
            [],
            linestyle="none",
            marker="s",
            markersize=6,
            color="white",
            markeredgecolor="black",
            label="task (id, v<vehicle>#<order>)",
        ),
        Line2D(
            [],
            [],
            linestyle="none",
            marker="o",
            markersize=7,
            color="white",
            markeredgecolor="black",
            label="vehicle start (arrow: heading)",
        ),
        Patch(facecolor=ZONE_FACE, edgecolor=ZONE_EDGE, alpha=0.45, label="no-fly zone"),
        Patch(
            fill=False,
            edgecolor=ZONE_EDGE,
            linestyle="--",
            label=f"safety margin ({scenario.safety_distance / KM:g} km)",
        ),
    ]
    if result is not None and result.misses:
        handles.append(
            Line2D(
                [],
                [],
                linestyle="none",
                marker="o",
                markersize=9,
                markerfacecolor="none",
                markeredgecolor=MISS,
                markeredgewidth=1.6,
                label="task passed outside its acceptance radius",
            )
        )
    if result is not None and result.unassigned:
        handles.append(
            Line2D(
                [],
                [],
                linestyle="none",
                marker="s",
                markersize=6,
                color=UNASSIGNED,
                markeredgecolor="black",
                label="unassigned task",
            )
        )
    return handles


def add_scale_bar(ax: Axes) -> None:
    """A scale bar of a round length (1, 2 or 5 x 10^k km) about a fifth of the width."""
    x0, x1 = ax.get_xlim()
    target = (x1 - x0) / 5
    exponent = math.floor(math.log10(target))
    length = max(m * 10**exponent for m in (1, 2, 5) if m * 10**exponent <= target)
    label = f"{length:g} km" if length >= 1 else f"{length * KM:g} m"
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            length,
            label,
            loc="lower right",
            pad=0.6,
            borderpad=0.8,
            sep=4,
            frameon=True,
            size_vertical=0,
        )
    )


def plan_figure(scenario: Scenario, result: PlanResult | None = None):
    """A figure with the plan map, legend, scale bar and a title (name and objective)."""
    # Fixed margins (legend on the right): a layout engine would double the render time.
    size = (16, 12.4) if len(scenario.tasks) > CROWDED_TASKS else (11, 8.5)
    fig, ax = plt.subplots(figsize=size, dpi=120)
    fig.subplots_adjust(left=0.07, right=0.72, bottom=0.07, top=0.92)
    draw_plan(ax, scenario, result)
    title = scenario.name
    if result is not None:
        title += (
            f": objective {result.predicted_objective:.2f} predicted, "
            f"{result.flown_objective:.2f} flown"
        )
        assigned = sum(len(p.task_indices) for p in result.vehicles)
        title += f"\n{assigned} of {len(scenario.tasks)} tasks assigned"
        title += f", solver {result.assignment.solver} (seed {result.assignment.seed})"
    ax.set_title(title, fontsize=11)
    ax.legend(
        handles=legend_handles(scenario, result),
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        frameon=False,
    )
    add_scale_bar(ax)
    return fig


def write_plan_png(path: str | os.PathLike[str], scenario: Scenario, result: PlanResult) -> Path:
    """Render the plan map to ``path`` (PNG)."""
    fig = plan_figure(scenario, result)
    try:
        fig.savefig(path, format="png")
    finally:
        plt.close(fig)
    return Path(path)
