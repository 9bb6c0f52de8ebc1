"""The mission file formats mavplan reads and writes, chosen by extension: one registry.

``convert``, ``upload`` (a single file) and ``download -o`` all pick the format
here, so a ``.plan`` is always QGroundControl JSON and a ``.waypoints`` always
QGC WPL 110, and an extension no format owns is refused before any work.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from groundstation.formats.atomic_file import check_output_file, write_text_atomic
from groundstation.formats.qgc_plan import (
    FenceCircle,
    FencePolygon,
    format_plan,
    parse_plan,
    read_plan,
)
from groundstation.formats.waypoints import (
    MissionFileError,
    format_waypoints,
    parse_waypoints,
    read_waypoints,
)
from mavproto.items import MissionItem


@dataclass(frozen=True)
class MissionDocument:
    """A mission (home at index 0) and what a richer format holds beside it."""

    items: tuple[MissionItem, ...]
    home: tuple[float, float, float] | None = None  # lat, lon, alt AMSL; None: items[0]
    fence_polygons: tuple[FencePolygon, ...] = ()
    fence_circles: tuple[FenceCircle, ...] = ()
    rally_points: tuple[tuple[float, float, float], ...] = ()
    options: dict[str, Any] = field(default_factory=dict)  # plan_document keyword arguments


@dataclass(frozen=True)
class MissionFormat:
    """One file format: how to read it, how to write it, what it cannot hold."""

    extension: str  # ".plan", lower case
    description: str
    read: Callable[[Path], MissionDocument]
    format: Callable[[MissionDocument], str]
    check: Callable[[str, Path], None]  # raises if mavplan's own reader would refuse the text
    holds_fence: bool  # geofence and rally points; otherwise they are dropped on writing


def _read_waypoints(path: Path) -> MissionDocument:
    return MissionDocument(tuple(read_waypoints(path)))


def _read_plan(path: Path) -> MissionDocument:
    plan = read_plan(path)
    return MissionDocument(
        items=tuple(plan.items),
        home=plan.home,
        fence_polygons=plan.fence_polygons,
        fence_circles=plan.fence_circles,
        rally_points=plan.rally_points,
        options={
            "cruise_speed": plan.cruise_speed,
            "hover_speed": plan.hover_speed,
            "firmware_type": plan.firmware_type,
            "vehicle_type": plan.vehicle_type,
        },
    )


def _format_plan(doc: MissionDocument) -> str:
    return format_plan(
        doc.items,
        doc.fence_polygons,
        doc.home,
        fence_circles=doc.fence_circles,
        rally_points=doc.rally_points,
        **doc.options,
    )


FORMATS: dict[str, MissionFormat] = {
    f.extension: f
    for f in (
        MissionFormat(
            ".waypoints",
            "QGC WPL 110 text (mission only)",
            _read_waypoints,
            lambda doc: format_waypoints(doc.items),
            lambda text, path: (parse_waypoints(text, source=str(path)), None)[1],
            holds_fence=False,
        ),
        MissionFormat(
            ".plan",
            "QGroundControl plan JSON (mission, geofence, rally points)",
            _read_plan,
            _format_plan,
            lambda text, path: (parse_plan(json.loads(text)), None)[1],
            holds_fence=True,
        ),
    )
}


def known_extensions() -> str:
    """``".plan, .waypoints"``: for error messages."""
    return ", ".join(sorted(FORMATS))


def format_for(path: str | os.PathLike[str]) -> MissionFormat:
    """The format of ``path`` by its extension; :class:`MissionFileError` (one line, listing
    the known extensions) for any other."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise MissionFileError(
            f"{path}: unknown mission file type {suffix or '(no extension)'!r} "
            f"(known: {known_extensions()})"
        )
    return FORMATS[suffix]


def read_mission(path: str | os.PathLike[str]) -> MissionDocument:
    """Read a mission file in the format its extension names."""
    return format_for(path).read(Path(path))


def dropped_by(path: str | os.PathLike[str], doc: MissionDocument) -> tuple[str, ...]:
    """What of ``doc`` the format of ``path`` cannot hold (to tell the user)."""
    if format_for(path).holds_fence:
        return ()
    dropped = []
    if doc.fence_polygons:
        dropped.append(f"{len(doc.fence_polygons)} geofence polygon(s)")
    if doc.fence_circles:
        dropped.append(f"{len(doc.fence_circles)} geofence circle(s)")
    if doc.rally_points:
        dropped.append(f"{len(doc.rally_points)} rally point(s)")
    return tuple(dropped)


def write_mission(path: str | os.PathLike[str], doc: MissionDocument) -> Path:
    """Write ``doc`` to ``path`` in the format its extension names, atomically.

    Refuses (nothing written) an unknown extension, a path that cannot be written, and a
    mission holding a value mavplan's own reader of that format would reject.
    """
    target = Path(path)
    fmt = format_for(target)
    check_output_file(target)
    text = fmt.format(doc)
    try:
        fmt.check(text, target)
    except (MissionFileError, ValueError) as exc:
        why = str(exc).removeprefix(f"{target}, ").removeprefix(f"{target}: ")
        raise MissionFileError(
            f"{target}: not written: the mission holds a value a {fmt.extension} file cannot: {why}"
        ) from None
    return write_text_atomic(target, text)
