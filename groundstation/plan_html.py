"""plan.html: the plan as an interactive map (Leaflet), one self-contained file.

The page carries everything it needs: Leaflet 1.9.4 (vendored in ``groundstation/data/leaflet``,
its images as data: URLs), the page's own script and style (``plan_map.js``, ``plan_map.html``)
and the plan's data as one JSON document, so it opens from disk with no network. Base-map tiles
are off unless a tile URL template is given (``mavplan plan --tiles URL``); without them the
map has a plain background.

Positions are WGS84 lat/lon in Leaflet's usual Web Mercator view. A ``frame: local`` scenario is
drawn where its missions fly: its local metres placed at its origin, the same conversion as the
``.waypoints`` files and plan.geojson (:mod:`groundstation.formats.geojson`), so a local and a
geodetic scenario read alike and tiles line up with both.

The data reuse what the other outputs use: the map features are plan.geojson's FeatureCollection
(zones, safety margins, predicted routes, tracks, waypoints, tasks, starts), the colours are
plan.png's (:func:`groundstation.plot.vehicle_colours`), the unassigned reasons are those
`mavplan plan` prints (:func:`groundstation.unassigned.explain_unassigned`); this
module adds only what the map shows beyond them: predicted arrival times, the flight check per
task and the flown path.
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import LineString

from groundstation.formats.geojson import DECIMALS, plan_geojson
from planner.assignment.objective import arrival_times
from planner.errors import MavplanError
from planner.plan_result import PlanResult, VehiclePlan
from planner.scenario import Scenario

PLAN_HTML = "plan.html"
#: The flown path is sampled every tenth of a second; the map needs it only to a metre.
FLOWN_TOLERANCE_M = 1.0
#: A tile URL template must name these (Leaflet's L.tileLayer placeholders).
TILE_PLACEHOLDERS = ("{z}", "{x}", "{y}")


class TileUrlError(MavplanError):
    """A ``--tiles`` value that is no Leaflet tile URL template."""


def check_tile_url(url: str) -> str:
    """``url`` if it is an http(s) tile URL template with {z}, {x} and {y}; else TileUrlError."""
    if not re.match(r"https?://[^/\s]+/", url) or any(c.isspace() for c in url):
        raise TileUrlError(
            f"{url!r} is not an http(s) URL (e.g. https://host/{{z}}/{{x}}/{{y}}.png)"
        )
    missing = [p for p in TILE_PLACEHOLDERS if p not in url]
    if missing:
        lacks = ", ".join(missing)
        raise TileUrlError(f"{url!r} lacks {lacks} (a tile URL template names all three)")
    return url


def write_plan_html(
    path: str | os.PathLike[str],
    scenario: Scenario,
    result: PlanResult,
    tiles: str | None = None,
) -> Path:
    """Write the map page of the plan to ``path`` (UTF-8) and return the path."""
    Path(path).write_text(plan_html(scenario, result, tiles), encoding="utf-8")
    return Path(path)


def plan_html(scenario: Scenario, result: PlanResult, tiles: str | None = None) -> str:
    """The whole page: template, Leaflet, the page's script and the plan's data, inlined."""
    parts = {
        "title": _html_text(scenario.name),
        "leaflet_css": _leaflet_css(),
        "leaflet_js": _without_source_map(_data_text("leaflet/leaflet.js")),
        "map_js": _data_text("plan_map.js"),
        "data": script_json(map_data(scenario, result, tiles)),
    }
    # One pass: text substituted in (a scenario name, Leaflet itself) is never scanned again.
    return re.sub(r"\{\{(\w+)\}\}", lambda m: parts[m.group(1)], _data_text("plan_map.html"))


def script_json(document: Any) -> str:
    """``document`` as JSON safe inside a <script> element: no ``<``, ``>`` or ``&`` in it.

    Ids and names may hold markup (``</script><script>...``); escaped as \\u003c etc. they
    stay the same strings to JSON.parse and cannot end the element.
    """
    text = json.dumps(document, allow_nan=False, separators=(",", ":"), ensure_ascii=False)
    for char, escape in (("<", "\\u003c"), (">", "\\u003e"), ("&", "\\u0026")):
        text = text.replace(char, escape)
    # U+2028/2029 are valid in JSON strings but end a line in older JS parsers.
    return text.replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def map_data(scenario: Scenario, result: PlanResult, tiles: str | None = None) -> dict[str, Any]:
    """Everything the page draws: plan.geojson's features plus per-vehicle and per-task facts."""
    from groundstation.plot import vehicle_colours  # matplotlib: imported only when drawn

    colours = vehicle_colours(scenario)
    return {
        "name": scenario.name,
        "summary": _summary(scenario, result),
        "safety_distance_m": float(scenario.safety_distance),
        "acceptance_radius_m": float(scenario.mission.acceptance_radius),
        "tiles": check_tile_url(tiles) if tiles is not None else None,
        "geojson": plan_geojson(scenario, result),
        "vehicles": [
            _vehicle_data(scenario, plan, colours[plan.vehicle.id]) for plan in result.vehicles
        ],
        "tasks": _task_data(scenario, result),
    }


def _summary(scenario: Scenario, result: PlanResult) -> str:
    assigned = sum(len(p.task_indices) for p in result.vehicles)
    return (
        f"objective {result.predicted_objective:.2f} predicted, {result.flown_objective:.2f} "
        f"along the waypoints; {assigned} of {len(scenario.tasks)} tasks assigned; solver "
        f"{result.assignment.solver} (seed {result.assignment.seed})"
    )


def _vehicle_data(scenario: Scenario, plan: VehiclePlan, colour: str) -> dict[str, Any]:
    """One vehicle's layer: its colour, start heading, lengths and flown path (lat/lon)."""
    vehicle = plan.vehicle
    flight = plan.flight
    return {
        "id": vehicle.id,
        "colour": colour,
        "heading_deg": vehicle.heading,
        "tasks": list(plan.task_ids),
        "predicted_km": round(plan.predicted_length / 1000, 3),
        "track_km": round(plan.track_length / 1000, 3),
        "waypoints": max(len(plan.waypoints) - 1, 0),
        "flown": _latlon(scenario, _thinned(flight.path.positions)) if flight else [],
    }


def _task_data(scenario: Scenario, result: PlanResult) -> dict[str, dict[str, Any]]:
    """Task id -> what its popup says: arrival (predicted), flight check, or why unassigned."""
    from groundstation.unassigned import explain_unassigned

    out: dict[str, dict[str, Any]] = {
        t.id: {"x_m": _num(t.position[0]), "y_m": _num(t.position[1])} for t in scenario.tasks
    }
    for i, plan in enumerate(result.vehicles):
        arrivals = _predicted_arrivals(result, i, plan)
        flown = {t.task_id: t for t in plan.flight.tasks} if plan.flight else {}
        for order, tid in enumerate(plan.task_ids, start=1):
            entry = out[tid]
            entry.update(vehicle=plan.vehicle.id, order=order, of=len(plan.task_ids))
            entry["arrival_s"] = _num(arrivals[order - 1]) if arrivals is not None else None
            if tid in flown:
                task = flown[tid]
                entry.update(
                    miss_m=_num(task.miss_m),
                    flown_time_s=_num(task.time_s),
                    radius_m=float(task.radius_m),
                    within=task.within,
                )
    for tid, why in explain_unassigned(result, scenario).items():
        out[tid]["unassigned"] = why
    return out


def _predicted_arrivals(result: PlanResult, i: int, plan: VehiclePlan) -> np.ndarray | None:
    """Arrival times at the vehicle's tasks as the assignment predicted them (s), or None."""
    if result.problem is None or not plan.task_indices:
        return None
    return arrival_times(result.problem, i, plan.task_indices)


def _thinned(points: np.ndarray) -> np.ndarray:
    xy = np.asarray(points, dtype=float)
    if len(xy) < 3:
        return xy
    return np.asarray(LineString(xy).simplify(FLOWN_TOLERANCE_M).coords)


def _latlon(scenario: Scenario, xy: np.ndarray) -> list[list[float]]:
    if len(xy) == 0:
        return []
    lats, lons = scenario.frame.to_geodetic(xy[:, 0], xy[:, 1])
    return np.round(np.column_stack([lats, lons]), DECIMALS).tolist()


def _num(value: float) -> float | None:
    """A number for the page: rounded to the millimetre/millisecond, null when infinite."""
    return round(float(value), 3) if math.isfinite(value) else None


def _html_text(text: str) -> str:
    import html

    return html.escape(text, quote=True)


def _data_text(name: str) -> str:
    return files("groundstation.data").joinpath(name).read_text(encoding="utf-8")


def _leaflet_css() -> str:
    """leaflet.css with the images it names inlined as data: URLs (no file beside the page)."""
    css = _data_text("leaflet/leaflet.css")

    def inline(match: re.Match[str]) -> str:
        png = files("groundstation.data").joinpath("leaflet", match.group(1)).read_bytes()
        return f"url(data:image/png;base64,{base64.b64encode(png).decode('ascii')})"

    return re.sub(r"url\((images/[\w.-]+\.png)\)", inline, css)


def _without_source_map(js: str) -> str:
    """Drop the ``//# sourceMappingURL`` comment: the .map is not shipped (a dev tool would
    look for it beside the page)."""
    return re.sub(r"\n//# sourceMappingURL=\S+\s*$", "\n", js)
