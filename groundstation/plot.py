"""plan.png: a map of the plan a person reads at a glance.

No-fly zones filled, their safety margins as dashed outlines, each vehicle in
its own colour: predicted route dashed, smoothed track solid with arrows in the
direction of flight, the way home (after the last task, when the mission ends
at home) dashed and thinner, labelled "way home (RTL)" when the autopilot's RTL
flies it; waypoints as small dots; tasks labelled with their id and
``v<vehicle>#<order>``, an unassigned one with the reason in a few words;
legend, a scale bar placed where it covers no label, equal aspect, axes in km
of the scenario's local frame.

:func:`draw_plan` draws the map on any axes so that other figures (the demo's
flown tracks) can draw over the same base; :func:`plan_figure` returns the whole
figure (no pyplot: a plain Agg canvas, drawn once when saved).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.patches import Polygon as PolygonPatch
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from planner.plan_result import PlanResult, VehiclePlan
from planner.scenario import Scenario

KM = 1000.0
ZONE_FACE = "#c0392b"
ZONE_EDGE = "#7b241c"
UNASSIGNED = "#7f8c8d"
MISS = "#d62728"
#: Above this many tasks the map is drawn larger with small, unboxed labels.
CROWDED_TASKS = 40
#: Line styles, shared by the map and its legend.
ROUTE_STYLE = {"linestyle": (0, (5, 3)), "linewidth": 1.0, "alpha": 0.8}
TRACK_STYLE = {"linestyle": "-", "linewidth": 1.8}
HOME_STYLE = {"linestyle": (0, (7, 2, 1.5, 2)), "linewidth": 1.3}
FLOWN_STYLE = {"linestyle": ":", "linewidth": 0.8, "alpha": 0.9}
#: Where the scale bar may go, in order of preference.
SCALE_BAR_PLACES = (
    "lower right",
    "lower left",
    "upper right",
    "upper left",
    "lower center",
    "upper center",
    "center right",
    "center left",
)


def vehicle_colours(scenario: Scenario) -> dict[str, str]:
    """One distinct colour per vehicle id (tab10, then tab20 for larger fleets)."""
    cmap = colormaps["tab10" if len(scenario.vehicles) <= 10 else "tab20"]
    return {v.id: to_hex(cmap(k % cmap.N)) for k, v in enumerate(scenario.vehicles)}


def home_label(scenario: Scenario) -> str:
    """What the leg after the last task is called: the autopilot's RTL flies it, or the plan."""
    return {"rtl": "way home (RTL)", "land": "way home (land)"}.get(
        scenario.mission.end, "way home"
    )


def draw_plan(ax: Axes, scenario: Scenario, result: PlanResult | None = None) -> dict[str, str]:
    """Draw zones, margins and (when ``result`` is given) routes, tracks, waypoints and tasks.

    Coordinates are the scenario's local frame in km. Returns the vehicle colours
    used, so that a caller drawing over the map (flown tracks) can match them.
    """
    colours = vehicle_colours(scenario)
    _draw_zones(ax, scenario)
    if result is not None:
        plans = [p for p in result.vehicles if p.has_tasks]
        _draw_tracks(ax, scenario, plans, colours)
        for plan in plans:
            _draw_misses(ax, scenario, plan)
    _draw_starts(ax, scenario, colours)
    _draw_tasks(ax, scenario, result, colours)
    ax.set_aspect("equal", adjustable="datalim")
    origin = scenario.origin
    ax.set_xlabel(f"x east (km from origin {origin.lat:.5f}, {origin.lon:.5f})")
    ax.set_ylabel("y north (km)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    ax.autoscale_view()
    return colours


def _draw_zones(ax: Axes, scenario: Scenario) -> None:
    """Each zone filled, its safety margin dashed, its id deep inside it."""
    from shapely.geometry import Polygon
    from shapely.ops import polylabel

    for zone in scenario.zones:
        poly = Polygon(zone.polygon)
        margin = poly.buffer(scenario.safety_distance, quad_segs=16)
        ax.add_patch(
            PolygonPatch(
                np.asarray(margin.exterior.coords) / KM,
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
            zone.id, (cx / KM, cy / KM), ha="center", va="center", fontsize=8, color="white"
        ).set(weight="bold", zorder=3)


def split_track(scenario: Scenario, plan: VehiclePlan) -> tuple[np.ndarray, np.ndarray]:
    """The smoothed track (km) cut at the last task: the way out, and the way home (empty
    unless the mission ends at home)."""
    points = np.asarray(plan.track.points) / KM
    if not scenario.mission.flies_home or not plan.track.task_indices:
        return points, points[:0]
    last = plan.track.task_indices[-1]
    return points[: last + 1], points[last:]


def _draw_tracks(ax: Axes, scenario: Scenario, plans: Sequence[VehiclePlan], colours) -> None:
    """Predicted routes, tracks (out and home), arrows, waypoints and the flown paths: one
    collection each for the whole fleet, so that a large fleet draws as fast as a small one."""
    tracked = [p for p in plans if p.track is not None]
    col = [colours[p.vehicle.id] for p in plans]
    tcol = [colours[p.vehicle.id] for p in tracked]
    routes = [np.asarray(p.route_points) / KM for p in plans]
    ax.add_collection(LineCollection(routes, colors=col, zorder=4, **ROUTE_STYLE))
    parts = [split_track(scenario, p) for p in tracked]
    out, home = [o for o, _ in parts], [h for _, h in parts]
    ax.add_collection(LineCollection(out, colors=tcol, zorder=5, **TRACK_STYLE))
    with_home = [(h, c) for h, c in zip(home, tcol, strict=True) if len(h) > 1]
    if with_home:
        lines, cs = zip(*with_home, strict=True)
        ax.add_collection(
            LineCollection(lines, colors=cs, zorder=5, label=home_label(scenario), **HOME_STYLE)
        )
    _draw_arrows(ax, [*out, *(h for h, _ in with_home)], [*tcol, *(c for _, c in with_home)])
    if len(scenario.tasks) <= CROWDED_TASKS:  # a crowded map has the legend only
        for line, colour in with_home:
            _label_home(ax, line, colour, home_label(scenario))
    flown = [_thinned(np.asarray(p.flight.path.positions) / KM) for p in plans if p.flight]
    fcol = [colours[p.vehicle.id] for p in plans if p.flight]
    ax.add_collection(LineCollection(flown, colors=fcol, zorder=6, **FLOWN_STYLE))
    wps = [np.asarray(p.waypoints) / KM for p in plans]
    ax.scatter(
        np.concatenate([w[:, 0] for w in wps]) if wps else [],
        np.concatenate([w[:, 1] for w in wps]) if wps else [],
        s=6.0,
        facecolors="white",
        edgecolors=np.repeat(col, [len(w) for w in wps]) if wps else [],
        linewidths=0.8,
        zorder=6,
    )


def _label_home(ax: Axes, line: np.ndarray, colour: str, text: str) -> None:
    """``text`` at the middle of a way home, along it."""
    (x, y), (dx, dy) = (a[0] for a in arrow_points(line, every=math.inf))
    angle = math.degrees(math.atan2(dy, dx))
    angle = angle - 180 if angle > 90 else angle + 180 if angle < -90 else angle
    ax.annotate(
        text, (x, y), xytext=(0, 4), textcoords="offset points", ha="center", va="bottom"
    ).set(fontsize=6.5, color=colour, rotation=angle, rotation_mode="anchor", zorder=9)


def _thinned(path: np.ndarray, most: int = 4000) -> np.ndarray:
    """Every few samples of a smooth path (and its end): a plot need not carry 10^4 points."""
    step = max(1, len(path) // most)
    return np.vstack([path[::step], path[-1:]])


def arrow_points(line: np.ndarray, every: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and unit directions of arrows along a polyline: one every ``every`` of its
    length, at least one (at the middle), never on its ends."""
    seg = np.hypot(*np.diff(line, axis=0).T)
    length = float(seg.sum())
    if len(line) < 2 or length <= 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    n = max(1, int(length / every))
    at = (np.arange(n) + 0.5) * length / n
    s = np.concatenate([[0.0], np.cumsum(seg)])
    k = np.clip(np.searchsorted(s, at) - 1, 0, len(seg) - 1)
    k = np.minimum(k, np.nonzero(seg > 0)[0][-1]) if np.any(seg > 0) else k
    frac = np.clip((at - s[k]) / np.where(seg[k] > 0, seg[k], 1.0), 0.0, 1.0)
    direction = line[k + 1] - line[k]
    pos = line[k] + frac[:, None] * direction
    norm = np.hypot(*direction.T)
    return pos, direction / np.where(norm > 0, norm, 1.0)[:, None]


def _draw_arrows(ax: Axes, lines: Sequence[np.ndarray], colours: Sequence[str]) -> None:
    """Arrow heads in the direction of flight along every line, one quiver for them all."""
    if not lines:
        return
    extent = max(float(np.ptp(np.vstack(lines), axis=0).max()), 1e-3)
    pos, dirs, cs = [], [], []
    for line, colour in zip(lines, colours, strict=True):
        p, d = arrow_points(line, every=extent / 4)
        pos.append(p)
        dirs.append(d)
        cs += [colour] * len(p)
    pos, dirs = np.vstack(pos), np.vstack(dirs)
    if not len(pos):
        return
    # Sized on the page, not in data units: a head of a tenth of an inch on any map.
    ax.quiver(
        pos[:, 0],
        pos[:, 1],
        dirs[:, 0],
        dirs[:, 1],
        color=cs,
        angles="xy",
        units="inches",
        scale_units="inches",
        scale=1 / 0.13,  # unit vectors: arrows 0.13 in long
        pivot="middle",
        width=0.022,
        headwidth=4.5,
        headlength=4.5,
        headaxislength=4.0,
        zorder=7,
    )


def _draw_misses(ax: Axes, scenario: Scenario, plan: VehiclePlan) -> None:
    """A red ring on each task the flight check passed outside its radius, with the miss."""
    for task in plan.flight.misses if plan.flight is not None else ():
        x, y = np.asarray(scenario.task(task.task_id).position) / KM
        ax.plot(x, y, marker="o", markersize=13, linestyle="none", zorder=10)[0].set(
            markerfacecolor="none", markeredgecolor=MISS, markeredgewidth=1.6
        )
        miss = f"{task.miss_m:.0f} m" if np.isfinite(task.miss_m) else "not flown"
        ax.annotate(
            f"missed {miss}", (x, y), xytext=(6, -11), textcoords="offset points", fontsize=6.5
        ).set(color=MISS, weight="bold", zorder=10)


def _draw_starts(ax: Axes, scenario: Scenario, colours: dict[str, str]) -> None:
    """Each vehicle's start (a dot), its heading (an arrow) and its id."""
    arrow = 0.06 * _extent_km(scenario)
    for vehicle in scenario.vehicles:
        x, y = np.asarray(vehicle.position) / KM
        colour = colours[vehicle.id]
        ax.plot(x, y, marker="o", markersize=8, color=colour, linestyle="none", zorder=8)[0].set(
            markeredgecolor="black", markeredgewidth=0.6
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
            f"V{vehicle.id}", (x, y), xytext=(0, -13), textcoords="offset points", ha="center"
        ).set(fontsize=8, weight="bold", color=colour, zorder=9)


def task_labels(scenario: Scenario, result: PlanResult | None) -> list[tuple[str, str]]:
    """(label, colour) per task in scenario order: ``id v<vehicle>#<order>``, or ``id
    unassigned: <why>`` (the why only when there is a plan)."""
    colours = vehicle_colours(scenario)
    sep = " " if len(scenario.tasks) > CROWDED_TASKS else "\n"
    assigned: dict[int, tuple[str, int]] = {}
    why: dict[str, str] = {}
    if result is not None:
        from groundstation.unassigned import short_unassigned

        why = short_unassigned(result, scenario)
        for plan in result.vehicles:
            for order, j in enumerate(plan.task_indices, start=1):
                assigned[j] = (plan.vehicle.id, order)
    out = []
    for j, task in enumerate(scenario.tasks):
        if j in assigned:
            vid, order = assigned[j]
            out.append((f"{task.id}{sep}v{vid}#{order}", colours[vid]))
        else:
            reason = f": {why[task.id]}" if task.id in why else ""
            out.append((f"{task.id}{sep}unassigned{reason}", UNASSIGNED))
    return out


def _draw_tasks(ax: Axes, scenario: Scenario, result: PlanResult | None, colours) -> None:
    """Every task a square in its vehicle's colour (grey: unassigned), one scatter, and its
    label. Many tasks: smaller labels on one line, without boxes, so that they overlap less."""
    if not scenario.tasks:
        return
    crowded = len(scenario.tasks) > CROWDED_TASKS
    labels = task_labels(scenario, result)
    xy = np.asarray([t.position for t in scenario.tasks], dtype=float) / KM
    size = 16 if crowded else 36
    ax.scatter(xy[:, 0], xy[:, 1], s=size, marker="s", c=[c for _, c in labels], zorder=8).set(
        edgecolors="black", linewidths=0.6
    )
    for (x, y), (label, colour) in zip(xy, labels, strict=True):
        box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": colour, "lw": 0.6, "alpha": 0.85}
        ax.annotate(
            label,
            (x, y),
            xytext=(3, 3) if crowded else (5, 4),
            textcoords="offset points",
            fontsize=4.5 if crowded else 7,
            bbox=None if crowded else box,
        ).set(color="black", zorder=9)


def _extent_km(scenario: Scenario) -> float:
    """The larger side of the box holding every start, task and zone vertex, km."""
    pts = [*scenario.points, *(p for z in scenario.zones for p in z.polygon)]
    xy = np.asarray(pts, dtype=float) / KM
    return float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]), 1e-3))


def _line(label: str, **style) -> Line2D:
    return Line2D([], [], label=label, **style)


def _marker(label: str, marker: str, size: float, face: str, edge: str = "black", **kw) -> Line2D:
    return Line2D(
        [],
        [],
        linestyle="none",
        marker=marker,
        markersize=size,
        markerfacecolor=face,
        markeredgecolor=edge,
        label=label,
        **kw,
    )


def legend_handles(scenario: Scenario, result: PlanResult | None) -> list:
    """One entry per vehicle (with its task count), then one per kind of mark on the map."""
    colours = vehicle_colours(scenario)
    handles: list = []
    for vehicle in scenario.vehicles:
        plan = result.vehicle(vehicle.id) if result is not None else None
        n = len(plan.task_indices) if plan is not None else None
        tasks = "" if n is None else f": {n} task" + ("" if n == 1 else "s")
        handles.append(_line(f"vehicle {vehicle.id}{tasks}", color=colours[vehicle.id], lw=2.5))
    handles += [
        _line("smoothed track (arrows: direction of flight)", color="black", **TRACK_STYLE),
        _line(home_label(scenario), color="black", **HOME_STYLE),
        _line("flown by guidance model", color="black", **FLOWN_STYLE),
        _line("predicted route", color="black", **ROUTE_STYLE),
        _marker("waypoint", "o", 4, "white"),
        _marker("task (id, v<vehicle>#<order>)", "s", 6, "white"),
        _marker("vehicle start (arrow: heading)", "o", 7, "white"),
        Patch(facecolor=ZONE_FACE, edgecolor=ZONE_EDGE, alpha=0.45, label="no-fly zone"),
        Patch(
            fill=False,
            edgecolor=ZONE_EDGE,
            linestyle="--",
            label=f"safety margin ({scenario.safety_distance / KM:g} km)",
        ),
    ]
    if not scenario.mission.flies_home:
        handles = [h for h in handles if h.get_label() != home_label(scenario)]
    if result is not None and result.misses:
        handles.append(
            _marker("task passed outside its acceptance radius", "o", 9, "none", MISS, mew=1.6)
        )
    if result is not None and result.unassigned:
        handles.append(_marker("unassigned task (why)", "s", 6, UNASSIGNED))
    return handles


def scale_length(ax: Axes) -> tuple[float, str]:
    """A round length (1, 2 or 5 x 10^k km) about a fifth of the axes' width, and its label."""
    x0, x1 = ax.get_xlim()
    target = (x1 - x0) / 5
    exponent = math.floor(math.log10(target))
    length = max(m * 10**exponent for m in (1, 2, 5) if m * 10**exponent <= target)
    return length, (f"{length:g} km" if length >= 1 else f"{length * KM:g} m")


def add_scale_bar(ax: Axes) -> AnchoredSizeBar:
    """A scale bar in the first corner (or edge) of the axes where it covers no label and
    the fewest marks; if every place inside covers a label, beside the axes in the legend's
    column, as low as it covers neither a label nor the legend."""
    renderer = ax.figure.canvas.get_renderer()
    ax.apply_aspect()  # the limits as drawn (equal aspect moves them)
    length, label = scale_length(ax)
    places = [(place, None) for place in SCALE_BAR_PLACES]
    places += [("lower left", (1.01, k / 10)) for k in range(10)]  # beside the axes
    labels = _Labels(ax, renderer)
    marks = _mark_positions(ax)
    free: list[tuple[int, int]] = []  # (marks covered, preference)
    for rank, (place, anchor) in enumerate(places):
        box = _size_bar_box(ax, renderer, length, label, place, anchor)
        if labels.overlap(box):
            continue
        covered = (marks >= [box.x0, box.y0]) & (marks <= [box.x1, box.y1])
        free.append((int(covered.all(axis=1).sum()) if anchor is None else 0, rank))
        if anchor is not None or free[-1][0] == 0:
            break  # the best place there is (inside and free, or beside, lowest first)
    place, anchor = places[min(free)[1] if free else -1]
    bar = _size_bar(ax, length, label, place, anchor)
    bar.set_clip_on(anchor is None)  # beside the axes, which would clip it away
    ax.add_artist(bar)
    return bar


class _Labels:
    """The axes' labels and the legend as display boxes, each label measured only when it
    is anchored near enough to a box asked about (a label's layout is what costs)."""

    #: How far (px) a label can reach from its anchor: left-aligned text runs right.
    REACH_LEFT, REACH_RIGHT, REACH_Y = 350.0, 60.0, 60.0

    def __init__(self, ax: Axes, renderer) -> None:
        self.renderer = renderer
        self.texts = [t for t in ax.texts if t.get_text()]
        xy = [getattr(t, "xy", t.get_position()) for t in self.texts]
        self.anchors = ax.transData.transform(xy) if xy else np.zeros((0, 2))
        self.boxes: dict[int, object] = {}
        legend = ax.get_legend()
        self.legend = legend.get_window_extent(renderer) if legend is not None else None

    def overlap(self, box) -> bool:
        """Whether ``box`` overlaps a label or the legend."""
        if self.legend is not None and box.overlaps(self.legend):
            return True
        x, y = self.anchors[:, 0], self.anchors[:, 1]
        near = (x >= box.x0 - self.REACH_LEFT) & (x <= box.x1 + self.REACH_RIGHT)
        near &= (y >= box.y0 - self.REACH_Y) & (y <= box.y1 + self.REACH_Y)
        for k in np.nonzero(near)[0]:
            if k not in self.boxes:
                self.boxes[k] = self.texts[k].get_window_extent(self.renderer).padded(2)
            if box.overlaps(self.boxes[k]):
                return True
        return False


def _size_bar_box(ax: Axes, renderer, length: float, label: str, place: str, anchor):
    """Where a scale bar at ``place`` would be drawn, in display pixels."""
    bar = _size_bar(ax, length, label, place, anchor)
    ax.add_artist(bar)
    box = bar.get_window_extent(renderer)
    bar.remove()
    return box


def _size_bar(ax: Axes, length: float, label: str, loc: str, anchor=None) -> AnchoredSizeBar:
    kw = {"bbox_to_anchor": anchor, "bbox_transform": ax.transAxes} if anchor else {}
    return AnchoredSizeBar(
        ax.transData, length, label, loc=loc, pad=0.6, borderpad=0.8, sep=4, size_vertical=0, **kw
    )


def _mark_positions(ax: Axes) -> np.ndarray:
    """Display positions of the points drawn on the map (vertices of lines and markers)."""
    pts = [line.get_xydata() for line in ax.lines]
    pts += [np.asarray(c.get_offsets()) for c in ax.collections if len(c.get_offsets()) > 1]
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    pts += [p.vertices for c in lines for p in c.get_paths()]  # not get_segments: 10x slower
    pts = [np.asarray(p, dtype=float).reshape(-1, 2) for p in pts if len(p)]
    return ax.transData.transform(np.vstack(pts)) if pts else np.zeros((0, 2))


def plan_figure(scenario: Scenario, result: PlanResult | None = None) -> Figure:
    """A figure with the plan map, legend, scale bar and a title (name and objective)."""
    # Fixed margins (legend on the right): a layout engine would double the render time.
    size = (16, 12.4) if len(scenario.tasks) > CROWDED_TASKS else (11, 8.5)
    fig = Figure(figsize=size, dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    fig.subplots_adjust(left=0.07, right=0.72, bottom=0.07, top=0.92)
    draw_plan(ax, scenario, result)
    ax.set_title(_title(scenario, result), fontsize=11)
    ax.legend(
        handles=legend_handles(scenario, result),
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        frameon=False,
    )
    add_scale_bar(ax)
    return fig


def _title(scenario: Scenario, result: PlanResult | None) -> str:
    title = scenario.name
    if result is not None:
        title += (
            f": objective {result.predicted_objective:.2f} predicted, "
            f"{result.flown_objective:.2f} along the waypoints"
        )
        assigned = sum(len(p.task_indices) for p in result.vehicles)
        title += f"\n{assigned} of {len(scenario.tasks)} tasks assigned"
        title += f", solver {result.assignment.solver} (seed {result.assignment.seed})"
    return title


def write_plan_png(path: str | os.PathLike[str], scenario: Scenario, result: PlanResult) -> Path:
    """Render the plan map to ``path`` (PNG)."""
    # zlib level 3: a tenth of the encoding time of the default 6 for a few % more bytes
    plan_figure(scenario, result).savefig(path, format="png", pil_kwargs={"compress_level": 3})
    return Path(path)
