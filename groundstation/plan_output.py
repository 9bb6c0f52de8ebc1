"""The files of `mavplan plan` (SPEC "Outputs"), written all or nothing.

For each vehicle with tasks: ``vehicle-<id>.waypoints`` (QGC WPL 110) and
``vehicle-<id>.plan`` (QGroundControl, no-fly zones as exclusion polygons in the
geoFence); for the whole plan: ``plan.json``, ``plan.geojson``, ``plan.png`` and ``plan.html``
(the interactive map, :mod:`groundstation.plan_html`).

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
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from groundstation.formats.geojson import plan_geojson
from groundstation.formats.plan_json import (
    build_plan_document,
    plan_json_text,
    plan_name,
    waypoints_name,
)
from groundstation.formats.qgc_plan import write_plan
from groundstation.formats.waypoints import write_waypoints
from groundstation.mission_build import build_mission
from groundstation.plan_html import PLAN_HTML, write_plan_html
from mavproto.items import MissionItem
from planner.errors import MavplanError
from planner.plan_result import PlanResult
from planner.scenario import Scenario

PLAN_JSON = "plan.json"
PLAN_GEOJSON = "plan.geojson"
PLAN_PNG = "plan.png"


class OutputError(MavplanError):
    """The plan's files cannot be written where asked."""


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
    tiles: str | None = None,
) -> list[Path]:
    """Write every output file of the plan into ``out_dir``; return their final paths.

    Creates ``out_dir`` (and its parents) if needed. All or nothing: see the
    module docstring. ``tiles``: a tile URL template for plan.html's base map (none: no tiles).
    """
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
        names = _write_vehicle_files(staging, scenario, missions)
        for name, write in _plan_documents(result, scenario, missions, tiles).items():
            write(staging / name)
            names.append(name)
        _swap_into_place(staging, out, names)
    except OSError as exc:
        raise OutputError(f"{shown}: cannot write the plan: {exc.strerror or exc}") from None
    except ValueError as exc:  # NaN or inf in a document JSON cannot hold
        raise OutputError(f"{shown}: the plan holds a value JSON cannot hold ({exc})") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out / name for name in names]


def _write_vehicle_files(
    directory: Path, scenario: Scenario, missions: dict[str, list[MissionItem]]
) -> list[str]:
    """Each vehicle's ``.waypoints`` and ``.plan`` (the zones as its fence); their names."""
    fence = zones_latlon(scenario)
    names: list[str] = []
    for vid, items in missions.items():
        write_waypoints(directory / waypoints_name(vid), items)
        write_plan(
            directory / plan_name(vid), items, fence, cruise_speed=scenario.vehicle(vid).speed
        )
        names += [waypoints_name(vid), plan_name(vid)]
    return names


def _plan_documents(
    result: PlanResult,
    scenario: Scenario,
    missions: dict[str, list[MissionItem]],
    tiles: str | None = None,
) -> dict[str, Callable[[Path], None]]:
    """The whole plan's files, in writing order: file name -> how to write it there.

    The one list of them: a new output is one entry here.
    """
    from groundstation.plot import write_plan_png  # matplotlib is slow to import

    def plan_json(path: Path) -> None:
        document = build_plan_document(result, scenario, missions)
        path.write_text(plan_json_text(document), encoding="utf-8")

    return {
        PLAN_JSON: plan_json,
        PLAN_GEOJSON: lambda path: _write_json(path, plan_geojson(scenario, result)),
        PLAN_PNG: lambda path: write_plan_png(path, scenario, result),
        PLAN_HTML: lambda path: write_plan_html(path, scenario, result, tiles),
    }


# The files of an earlier plan that a new one replaces (with the new plan's own names).
_VEHICLE_FILES = ("vehicle-*.waypoints", "vehicle-*.plan")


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
    ours = {p.name for pattern in _VEHICLE_FILES for p in out.glob(pattern)} | set(names)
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


def _write_json(path: Path, document: dict[str, Any]) -> None:
    # plan.geojson holds thousands of coordinates: written compact (no indent, no spaces).
    text = json.dumps(document, separators=(",", ":"), allow_nan=False)
    path.write_text(text + "\n", encoding="utf-8")
