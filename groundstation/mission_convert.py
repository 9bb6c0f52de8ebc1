"""Convert a mission between ``.waypoints`` (QGC WPL 110) and ``.plan`` (QGroundControl JSON).

The format is chosen by the file extension. A ``.waypoints`` file carries the
mission only; converting a ``.plan`` to it drops the geofence and rally points
(the result says so), converting the other way gives a plan without them.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from groundstation.atomic_file import check_output_file, write_text_atomic
from groundstation.plan_file import format_plan, parse_plan, read_plan
from groundstation.waypoints_file import (
    MissionFileError,
    format_waypoints,
    parse_waypoints,
    read_waypoints,
)

FORMATS = {".waypoints": "waypoints", ".plan": "plan"}


@dataclass(frozen=True)
class Conversion:
    source: Path
    target: Path
    items: int  # mission items written, home included
    dropped: tuple[str, ...] = ()  # what the target format cannot hold


def mission_format(path: str | os.PathLike[str]) -> str:
    """``"waypoints"`` or ``"plan"`` from the extension; :class:`MissionFileError` otherwise."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise MissionFileError(
            f"{path}: unknown mission file type {suffix or '(no extension)'!r} "
            "(expected .waypoints or .plan)"
        )
    return FORMATS[suffix]


def convert_mission(source: str | os.PathLike[str], target: str | os.PathLike[str]) -> Conversion:
    """Read ``source`` and write the same mission to ``target`` (atomically)."""
    src, dst = Path(source), Path(target)
    src_format, dst_format = mission_format(src), mission_format(dst)
    if src.resolve() == dst.resolve():
        raise MissionFileError(f"{src}: input and output are the same file")
    dropped: list[str] = []
    if src_format == "waypoints":
        items = read_waypoints(src)
        if not items:
            raise MissionFileError(f"{src}: no items (not even home): nothing to convert")
        fence, home, options = (), None, {}
    else:
        plan = read_plan(src)
        items = list(plan.items)
        fence, home = plan.fence_polygons, plan.home
        options = {
            "fence_circles": plan.fence_circles,
            "rally_points": plan.rally_points,
            "cruise_speed": plan.cruise_speed,
            "hover_speed": plan.hover_speed,
            "firmware_type": plan.firmware_type,
            "vehicle_type": plan.vehicle_type,
        }
        if dst_format == "waypoints":
            if plan.fence_polygons:
                dropped.append(f"{len(plan.fence_polygons)} geofence polygon(s)")
            if plan.fence_circles:
                dropped.append(f"{len(plan.fence_circles)} geofence circle(s)")
            if plan.rally_points:
                dropped.append(f"{len(plan.rally_points)} rally point(s)")
    check_output_file(dst)  # a missing directory or a special file: refused, nothing written
    if dst_format == "waypoints":
        text = format_waypoints(items)
    else:
        text = format_plan(items, fence, home, **options)
    _check_readable(text, dst_format, dst)
    write_text_atomic(dst, text)
    return Conversion(src, dst, len(items), tuple(dropped))


def _check_readable(text: str, dst_format: str, dst: Path) -> None:
    """Refuse to write what mavplan's own reader of that format would reject."""
    try:
        if dst_format == "waypoints":
            parse_waypoints(text, source=str(dst))
        else:
            parse_plan(json.loads(text))
    except (MissionFileError, ValueError) as exc:
        why = str(exc).removeprefix(f"{dst}, ").removeprefix(f"{dst}: ")
        raise MissionFileError(
            f"{dst}: not written: the mission holds a value a {dst.suffix} file cannot: {why}"
        ) from None
