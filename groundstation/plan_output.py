"""The files of `mavplan plan` (SPEC "Outputs"), written all or nothing.

For each vehicle with tasks: ``vehicle-<id>.waypoints`` (QGC WPL 110) and
``vehicle-<id>.plan`` (QGroundControl, no-fly zones as exclusion polygons in the
geoFence); for the whole plan: ``plan.json``, ``plan.geojson`` and ``plan.png``.

Everything is first written into a temporary directory beside the output
directory and only then moved into place, so a failure part-way (a full disk,
a plotting error) leaves the previous output as it was and no half-written
file. Stale ``vehicle-*`` files of an earlier plan in the same directory are
removed, so the directory never offers a mission that is not part of this plan.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from groundstation.geojson import plan_geojson
from groundstation.mission_build import build_mission
from groundstation.plan_file import write_plan
from groundstation.waypoints_file import write_waypoints
from mavproto.items import Command, MissionItem
from planner.errors import MavplanError
from planner.plan_result import PlanResult, VehiclePlan
from planner.scenario import Scenario

PLAN_JSON = "plan.json"
PLAN_GEOJSON = "plan.geojson"
PLAN_PNG = "plan.png"


class OutputError(MavplanError):
    """The plan's files cannot be written where asked."""


def waypoints_name(vehicle_id: str) -> str:
    return f"vehicle-{vehicle_id}.waypoints"


def plan_name(vehicle_id: str) -> str:
    return f"vehicle-{vehicle_id}.plan"


def vehicle_missions(result: PlanResult, scenario: Scenario) -> dict[str, list[MissionItem]]:
    """The mission items of every vehicle that has tasks, by vehicle id (home at index 0)."""
    return {
        plan.vehicle.id: build_mission(
            scenario, plan.vehicle, plan.waypoints, plan.task_waypoint_indices
        )
        for plan in result.vehicles
        if plan.has_tasks
    }


def zones_latlon(scenario: Scenario) -> list[tuple[tuple[float, float], ...]]:
    """The no-fly zones as (lat, lon) vertex lists (the fence of every vehicle)."""
    out = []
    for zone in scenario.zones:
        xs = [p[0] for p in zone.polygon]
        ys = [p[1] for p in zone.polygon]
        lats, lons = scenario.frame.to_geodetic(xs, ys)
        out.append(tuple((float(a), float(b)) for a, b in zip(lats, lons, strict=True)))
    return out


def plan_json(
    result: PlanResult, scenario: Scenario, missions: dict[str, list[MissionItem]]
) -> dict[str, Any]:
    """The plan.json document: SPEC's schema plus a few keys an operator wants.

    SPEC keys: scenario, objective {predicted, flown}, vehicles [{id, tasks,
    predicted_length_m, track_length_m, waypoints, file}], unassigned, solver
    {name, seed}, timings_s {paths, assign, smooth, total}; per vehicle ``flight``, the
    plan-time flight check (null without tasks). Extra: per vehicle plan_file,
    mission_items, waypoint_length_m, r_min_m, objective, notes, connection and system_id
    (null when the scenario gives none); unassigned_reasons; ``flight_check`` (its summary);
    mavplan version. A vehicle without tasks is listed with ``tasks: []`` and ``file: null``.
    """
    vehicles = []
    for plan in result.vehicles:
        vid = plan.vehicle.id
        items = missions.get(vid, [])
        vehicles.append(
            {
                "id": str(vid),
                "tasks": [str(t) for t in plan.task_ids],
                "predicted_length_m": _round(plan.predicted_length),
                "track_length_m": _round(plan.track_length),
                "waypoints": sum(1 for item in items[1:] if item.command == Command.NAV_WAYPOINT),
                "file": waypoints_name(vid) if plan.has_tasks else None,
                "plan_file": plan_name(vid) if plan.has_tasks else None,
                "mission_items": len(items),
                "waypoint_length_m": _round(plan.waypoint_length),
                "r_min_m": _round(plan.vehicle.r_min),
                "objective": {
                    "predicted": plan.predicted_objective,
                    "flown": plan.flown_objective,
                },
                "notes": list(plan.notes),
                # For `mavplan upload DIR`: where the vehicle is reached, when the scenario says.
                "connection": plan.vehicle.connection,
                "system_id": plan.vehicle.system_id,
                "flight": _flight_json(plan),
            }
        )
    return {
        "scenario": scenario.name,
        "objective": {
            "predicted": result.predicted_objective,
            "flown": result.flown_objective,
        },
        "vehicles": vehicles,
        "unassigned": [str(t) for t in result.unassigned],
        "unassigned_reasons": {str(k): v for k, v in result.unassigned_reasons.items()},
        "solver": {"name": result.assignment.solver, "seed": int(result.assignment.seed)},
        "timings_s": {
            k: float(result.timings_s[k]) for k in ("paths", "assign", "smooth", "total")
        },
        "flight_check": _flight_check_json(result),
        "mavplan": _version(),
    }


def write_plan_outputs(
    result: PlanResult, scenario: Scenario, out_dir: str | os.PathLike[str]
) -> list[Path]:
    """Write every output file of the plan into ``out_dir``; return their final paths.

    Creates ``out_dir`` (and its parents) if needed. All or nothing: see the
    module docstring.
    """
    from groundstation.plot import write_plan_png  # matplotlib is slow to import

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"{out}: cannot create output directory: {exc.strerror or exc}") from None
    try:
        missions = vehicle_missions(result, scenario)
        fence = zones_latlon(scenario)
        names: list[str] = []
        for vid, items in missions.items():
            write_waypoints(staging / waypoints_name(vid), items)
            write_plan(
                staging / plan_name(vid),
                items,
                fence,
                cruise_speed=scenario.vehicle(vid).speed,
            )
            names += [waypoints_name(vid), plan_name(vid)]
        _write_json(staging / PLAN_JSON, plan_json(result, scenario, missions))
        _write_json(staging / PLAN_GEOJSON, plan_geojson(scenario, result), indent=None)
        write_plan_png(staging / PLAN_PNG, scenario, result)
        names += [PLAN_JSON, PLAN_GEOJSON, PLAN_PNG]
        _move_into_place(staging, out, names)
    except OSError as exc:
        raise OutputError(f"{out}: cannot write the plan: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out / name for name in names]


def _move_into_place(staging: Path, out: Path, names: list[str]) -> None:
    if not out.exists():
        # mkdtemp makes the directory private (0700); give it the usual permissions.
        umask = os.umask(0)
        os.umask(umask)
        staging.chmod(0o777 & ~umask)
        os.replace(staging, out)  # one rename: the directory appears complete
        return
    keep = set(names)
    for name in names:
        os.replace(staging / name, out / name)
    for stale in (*out.glob("vehicle-*.waypoints"), *out.glob("vehicle-*.plan")):
        if stale.name not in keep and stale.is_file():
            stale.unlink()


def _write_json(path: Path, document: dict[str, Any], indent: int | None = 2) -> None:
    # plan.geojson holds thousands of coordinates: write it compact (no indent, no spaces).
    separators = (",", ": ") if indent else (",", ":")
    text = json.dumps(document, indent=indent, separators=separators, allow_nan=False)
    path.write_text(text + "\n", encoding="utf-8")


def _flight_json(plan: VehiclePlan) -> dict[str, Any] | None:
    """``vehicles[].flight``: the plan-time flight check (null for a vehicle without tasks)."""
    flight = plan.flight
    if flight is None:
        return None
    g = plan.vehicle.guidance
    return {
        "guidance": {
            "law": g.law,
            "period": g.period,
            "damping": g.damping,
            "wp_radius": g.wp_radius,
        },
        "length_m": _round(flight.length_m),
        "duration_s": _round(flight.duration_s),
        "clearance_m": _finite(flight.clearance_m),
        "zone_clearance_m": {str(k): _finite(v) for k, v in flight.zone_clearance_m.items()},
        "objective": flight.objective,
        "completed": flight.completed,
        "misses": len(flight.misses),
        "tasks": [
            {
                "id": str(t.task_id),
                "miss_m": _finite(t.miss_m),
                "time_s": _finite(t.time_s),
                "radius_m": t.radius_m,
                "within": t.within,
                "completed_by": t.completed_by or None,
            }
            for t in flight.tasks
        ],
    }


def _flight_check_json(result: PlanResult) -> dict[str, Any]:
    """Top-level summary of the flight check (its time is part of ``timings_s.total``)."""
    tasks = [t for p in result.vehicles if p.flight is not None for t in p.flight.tasks]
    worst = max((t.miss_m for t in tasks), default=0.0)
    return {
        "tasks": len(tasks),
        "within": sum(1 for t in tasks if t.within),
        "worst_miss_m": _finite(worst),
        "compute_s": float(result.timings_s.get("fly", 0.0)),
    }


def _finite(value: float) -> float | None:
    """A number for JSON: rounded, or null when infinite (never flown to, no zones)."""
    return _round(value) if math.isfinite(value) else None


def _round(value: float) -> float:
    return round(float(value), 3)


def _version() -> str:
    try:
        return version("mavplan")
    except PackageNotFoundError:
        return "0+unknown"
