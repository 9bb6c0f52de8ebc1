"""The files of `mavplan plan` (SPEC "Outputs"), written all or nothing.

For each vehicle with tasks: ``vehicle-<id>.waypoints`` (QGC WPL 110) and
``vehicle-<id>.plan`` (QGroundControl, no-fly zones as exclusion polygons in the
geoFence); for the whole plan: ``plan.json``, ``plan.geojson`` and ``plan.png``.

Everything is first written into a temporary directory beside the output
directory and then swapped in as a whole (one rename, or one atomic exchange
with an existing directory), so a failure part-way (a full disk, a plotting
error) leaves the previous output as it was, no half-written file, and never
one plan's files next to another's. Files in the directory that are not a
plan's (notes, ...) are kept; an earlier plan's ``vehicle-*`` files are not.
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable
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
        "solver": {
            "name": result.assignment.solver,
            "seed": int(result.assignment.seed),
            "time_limit_s": result.assignment.time_limit_s,
            "objective": result.assignment.objective,
            "bound": result.assignment.bound,
            "bound_kind": result.assignment.bound_kind,
        },
        "timings_s": {
            k: float(result.timings_s[k]) for k in ("paths", "assign", "smooth", "total")
        },
        "flight_check": _flight_check_json(result),
        "mavplan": _version(),
    }


class PlanIndexError(MavplanError):
    """A directory's plan.json is missing or not one mavplan wrote."""


def read_plan_index(plan_json: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The ``vehicles`` entries of a plan.json, checked: what `upload DIR` may rely on.

    Each entry is a mapping with an ``id`` (a string or integer), ``file`` (None or a plain
    file name in the directory, no path), ``connection`` (None or a string) and ``system_id``
    (None or 1..255). Raises :class:`PlanIndexError` naming the file and the first problem.
    """
    from planner.files import FileReadError, read_bounded
    from planner.load import id_problem

    source = Path(plan_json)

    def bad(why: str) -> PlanIndexError:
        return PlanIndexError(f"{source}: not a mavplan plan ({why})")

    try:
        doc = json.loads(read_bounded(source).decode("utf-8"))
    except FileReadError as exc:
        raise bad(str(exc)) from None
    except RecursionError:
        raise bad("nested too deeply") from None
    except ValueError as exc:  # JSON syntax, encoding, an integer of thousands of digits
        raise bad(str(exc)[:80]) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("vehicles"), list):
        raise bad("no 'vehicles' list")
    for k, e in enumerate(doc["vehicles"]):
        where = f"vehicles[{k}]"
        if not isinstance(e, dict):
            raise bad(f"{where} is not an object")
        vid = e.get("id")
        if isinstance(vid, bool) or not isinstance(vid, int | str) or len(str(vid)) > 64:
            raise bad(f"{where}.id must be a string or integer of at most 64 characters")
        if why := id_problem(str(vid)):
            raise bad(f"{where}.id {why}")
        file = e.get("file")
        if file is not None and (
            not isinstance(file, str) or Path(file).name != file or file in ("", ".", "..")
        ):
            raise bad(f"{where}.file must be a file name in the plan's directory")
        conn = e.get("connection")
        if conn is not None and not isinstance(conn, str):
            raise bad(f"{where}.connection must be a string")
        sysid = e.get("system_id")
        if sysid is not None and (
            isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255
        ):
            raise bad(f"{where}.system_id must be an integer 1..255")
    return doc["vehicles"]


def check_out_dir(out_dir: str | os.PathLike[str]) -> Path:
    """Refuse, before planning, an ``--out`` that :func:`write_plan_outputs` cannot fill.

    ``out_dir`` must be a non-empty path that is a directory or does not exist yet, whose
    nearest existing ancestor is a writable directory; an existing one may hold regular files
    only (they are kept), not sub-directories, and must not be the current directory or
    one of its parents. Raises :class:`OutputError`.
    """
    text = os.fspath(out_dir)
    if not text.strip():
        raise OutputError("the output directory must not be empty")
    if "\0" in text:
        raise OutputError("the output directory must not contain a NUL character")
    out = Path(text).resolve()
    if out.exists():
        if not out.is_dir():
            raise OutputError(f"{text}: exists and is not a directory")
        if Path.cwd().resolve().is_relative_to(out):
            raise OutputError(f"{text}: is the current directory (or holds it); name a new one")
        if any(entry.is_dir() for entry in out.iterdir()):
            raise OutputError(f"{text}: holds sub-directories; name a plan's own directory")
    ancestor = out if out.exists() else out.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{text}: {ancestor} is not a directory")
    writable_parent = out.parent if out.parent.exists() else ancestor
    if not os.access(writable_parent, os.W_OK | os.X_OK):
        raise OutputError(f"{text}: directory {writable_parent} is not writable")
    return out


def write_plan_outputs(
    result: PlanResult,
    scenario: Scenario,
    out_dir: str | os.PathLike[str],
    *,
    draw_png: Callable[[Path, Scenario, PlanResult], object] | None = None,
) -> list[Path]:
    """Write every output file of the plan into ``out_dir``; return their final paths.

    Creates ``out_dir`` (and its parents) if needed. All or nothing: see the
    module docstring. ``draw_png(path, scenario, result)`` draws plan.png
    (default :func:`groundstation.plot.write_plan_png`; `mavplan plan` passes
    :class:`groundstation.draw_worker.DrawWorker`'s).
    """
    if draw_png is None:
        from groundstation.plot import write_plan_png as draw_png  # matplotlib: slow import

    shown = Path(out_dir)
    out = check_out_dir(out_dir)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    except OSError as exc:
        raise OutputError(
            f"{shown}: cannot create output directory: {exc.strerror or exc}"
        ) from None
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
        draw_png(staging / PLAN_PNG, scenario, result)
        names += [PLAN_JSON, PLAN_GEOJSON, PLAN_PNG]
        _swap_into_place(staging, out, names)
    except OSError as exc:
        raise OutputError(f"{shown}: cannot write the plan: {exc.strerror or exc}") from None
    except ValueError as exc:  # NaN or inf in a document JSON cannot hold
        raise OutputError(f"{shown}: the plan holds a value JSON cannot hold ({exc})") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out / name for name in names]


_PLAN_FILES = ("vehicle-*.waypoints", "vehicle-*.plan", PLAN_JSON, PLAN_GEOJSON, PLAN_PNG)


def _swap_into_place(staging: Path, out: Path, names: list[str]) -> None:
    """Make ``staging`` (the complete new plan) the directory ``out``, in one step.

    A new ``out`` is one rename. An existing one is exchanged with ``staging`` in one
    ``renameat2(RENAME_EXCHANGE)`` (Linux; elsewhere two renames, so ``out`` is missing for an
    instant), after the files that are not a plan's (notes, ...) are linked into ``staging``:
    a reader sees the old plan or the new one, never a mix. The old one ends in ``staging``,
    which the caller removes.
    """
    # mkdtemp makes the directory private (0700); give it the usual permissions.
    umask = os.umask(0)
    os.umask(umask)
    staging.chmod(0o777 & ~umask)
    if not out.exists():
        os.replace(staging, out)  # one rename: the directory appears complete
        return
    ours = {p.name for pattern in _PLAN_FILES for p in out.glob(pattern)} | set(names)
    for entry in out.iterdir():
        if entry.name not in ours and entry.is_file() and not entry.is_symlink():
            try:
                os.link(entry, staging / entry.name)
            except OSError:
                shutil.copy2(entry, staging / entry.name)
        elif entry.is_symlink() and entry.name not in ours:
            os.symlink(os.readlink(entry), staging / entry.name)
    if _exchange(staging, out):
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
    os.replace(out, old / "plan")
    os.replace(staging, out)
    staging.mkdir()
    os.replace(old / "plan", staging / "old")
    old.rmdir()


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two directories (Linux renameat2); False where it is not available."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err))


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
