"""QGroundControl ``.plan`` files (JSON): mission, geofence and rally points.

Layout as QGC's "Plan File Format" documents it: ``fileType "Plan"``, ``version
1``, ``groundStation``; ``mission`` (version 2) with ``firmwareType`` (MAV_AUTOPILOT),
``vehicleType`` (MAV_TYPE), ``cruiseSpeed``, ``hoverSpeed``, ``plannedHomePosition``
``[lat, lon, alt]`` and ``items``: each a ``SimpleItem`` with ``command``,
``frame``, ``params`` (7 values: param1-4, lat, lon, alt; QGC writes NaN as
``null``), ``autoContinue`` and ``doJumpId``; ``geoFence`` (version 2) with
``polygons`` (``{"inclusion", "polygon": [[lat, lon], ...], "version": 1}``) and
``circles`` (``{"inclusion", "circle": {"center": [lat, lon], "radius"}, "version": 1}``);
``rallyPoints`` (version 2) with ``points`` ``[[lat, lon, alt], ...]``.

A mission list in mavplan always has home at index 0, as a ``.waypoints`` file
does; a ``.plan`` keeps home apart in ``plannedHomePosition``, so the writer moves
item 0 there and the reader puts it back.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.formats.atomic_file import write_text_atomic
from groundstation.formats.waypoints import MissionFileError, clip, read_text
from mavproto.items import Command, Frame, MissionItem

LatLon = tuple[float, float]

GROUND_STATION = "mavplan"
FIRMWARE_ARDUPILOT = 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
VEHICLE_FIXED_WING = 1  # MAV_TYPE_FIXED_WING


@dataclass(frozen=True)
class FencePolygon:
    vertices: tuple[LatLon, ...]  # (lat, lon) degrees, not closed
    inclusion: bool = False


@dataclass(frozen=True)
class FenceCircle:
    center: LatLon
    radius: float  # m
    inclusion: bool = False


@dataclass(frozen=True)
class PlanFile:
    """What a ``.plan`` holds. ``items[0]`` is home, as in a ``.waypoints`` file."""

    items: tuple[MissionItem, ...]
    home: tuple[float, float, float]  # lat, lon, alt AMSL
    fence_polygons: tuple[FencePolygon, ...] = ()
    fence_circles: tuple[FenceCircle, ...] = ()
    rally_points: tuple[tuple[float, float, float], ...] = ()
    cruise_speed: float | None = None
    hover_speed: float | None = None
    firmware_type: int = FIRMWARE_ARDUPILOT
    vehicle_type: int = VEHICLE_FIXED_WING

    @property
    def exclusion_polygons(self) -> list[tuple[LatLon, ...]]:
        return [p.vertices for p in self.fence_polygons if not p.inclusion]


def home_item(lat: float, lon: float, alt: float) -> MissionItem:
    """Line 0 of a ``.waypoints`` file: home, frame 0 (altitude AMSL), current 1."""
    return MissionItem(
        seq=0, command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL, current=1, x=lat, y=lon, z=alt
    )


def plan_document(
    items: Sequence[MissionItem],
    fence_polygons: Sequence[FencePolygon | Sequence[LatLon]] = (),
    home: tuple[float, float, float] | None = None,
    *,
    fence_circles: Sequence[FenceCircle] = (),
    rally_points: Sequence[tuple[float, float, float]] = (),
    cruise_speed: float | None = None,
    hover_speed: float | None = None,
    firmware_type: int = FIRMWARE_ARDUPILOT,
    vehicle_type: int = VEHICLE_FIXED_WING,
) -> dict[str, Any]:
    """The JSON document of a ``.plan`` (see :func:`write_plan`)."""
    if home is None:
        if not items:
            raise MissionFileError("a .plan needs a home position: no items and no home given")
        home = (items[0].x, items[0].y, items[0].z)
    polygons = [
        p if isinstance(p, FencePolygon) else FencePolygon(tuple(p)) for p in fence_polygons
    ]
    mission: dict[str, Any] = {
        "cruiseSpeed": cruise_speed if cruise_speed is not None else 15,
        "firmwareType": int(firmware_type),
        "hoverSpeed": hover_speed if hover_speed is not None else 5,
        "items": [_simple_item(item, jump_id) for jump_id, item in enumerate(items[1:], start=1)],
        "plannedHomePosition": [float(home[0]), float(home[1]), float(home[2])],
        "vehicleType": int(vehicle_type),
        "version": 2,
    }
    return {
        "fileType": "Plan",
        "geoFence": _geofence_document(polygons, fence_circles),
        "groundStation": GROUND_STATION,
        "mission": mission,
        "rallyPoints": {
            "points": [[float(a), float(b), float(c)] for a, b, c in rally_points],
            "version": 2,
        },
        "version": 1,
    }


def _simple_item(item: MissionItem, jump_id: int) -> dict[str, Any]:
    """One mission item as QGroundControl's SimpleItem (params 5..7 are x, y, z)."""
    params = (item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z)
    return {
        "autoContinue": bool(item.autocontinue),
        "command": int(item.command),
        "doJumpId": jump_id,
        "frame": int(item.frame),
        "params": [_json_num(v) for v in params],
        "type": "SimpleItem",
    }


def _geofence_document(
    polygons: Sequence[FencePolygon], circles: Sequence[FenceCircle]
) -> dict[str, Any]:
    return {
        "circles": [
            {
                "circle": {"center": [c.center[0], c.center[1]], "radius": float(c.radius)},
                "inclusion": bool(c.inclusion),
                "version": 1,
            }
            for c in circles
        ],
        "polygons": [
            {
                "inclusion": bool(p.inclusion),
                "polygon": [[float(lat), float(lon)] for lat, lon in p.vertices],
                "version": 1,
            }
            for p in polygons
        ],
        "version": 2,
    }


def write_plan(
    path: str | os.PathLike[str],
    items: Sequence[MissionItem],
    fence_polygons: Sequence[FencePolygon | Sequence[LatLon]] = (),
    home: tuple[float, float, float] | None = None,
    **options: Any,
) -> Path:
    """Write a QGroundControl ``.plan`` atomically.

    ``items`` is a mavplan mission (home at index 0); home goes to
    ``plannedHomePosition`` (or ``home`` = (lat, lon, alt AMSL) when given) and
    ``items[1:]`` become SimpleItems. ``fence_polygons`` are exclusion polygons
    of (lat, lon) vertices, or :class:`FencePolygon` values. ``options`` are the
    keyword arguments of :func:`plan_document` (cruise_speed, firmware_type, ...).
    """
    return write_text_atomic(path, format_plan(items, fence_polygons, home, **options))


def format_plan(
    items: Sequence[MissionItem],
    fence_polygons: Sequence[FencePolygon | Sequence[LatLon]] = (),
    home: tuple[float, float, float] | None = None,
    **options: Any,
) -> str:
    """The text of the ``.plan`` :func:`write_plan` writes; :class:`MissionFileError` if a
    value is one JSON cannot hold (infinite; NaN params are written as null)."""
    document = plan_document(items, fence_polygons, home, **options)
    try:
        return json.dumps(document, indent=4, allow_nan=False) + "\n"
    except ValueError:
        raise MissionFileError(
            "a value is infinite (or NaN where null is not allowed): a .plan (JSON) cannot hold it"
        ) from None


def read_plan(path: str | os.PathLike[str]) -> PlanFile:
    """Read a ``.plan``; :class:`MissionFileError` names the file and the key that is wrong."""
    source = Path(path)
    text = read_text(source)
    if not text.strip():
        raise MissionFileError(f"{source}: empty file (expected QGroundControl plan JSON)")
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{source}, line {exc.lineno}: not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise MissionFileError(f"{source}: JSON nested too deeply to read") from None
    except ValueError as exc:  # an integer of thousands of digits
        raise MissionFileError(f"{source}: unreadable JSON value ({exc})") from None
    try:
        return parse_plan(document)
    except _PlanKeyError as exc:
        raise MissionFileError(f"{source}: {exc}") from None


class _PlanKeyError(ValueError):
    pass


def parse_plan(document: Any) -> PlanFile:
    """Interpret a parsed ``.plan`` document (raises ``ValueError`` naming the key)."""
    doc = _obj(document, "top level")
    if doc.get("fileType") != "Plan":
        raise _PlanKeyError(f"fileType is {clip(doc.get('fileType'))}, expected 'Plan'")
    if doc.get("version") != 1:
        raise _PlanKeyError(f"version is {clip(doc.get('version'))}, only version 1 is supported")
    mission = _obj(_need(doc, "mission", "top level"), "mission")
    home_raw = _need(mission, "plannedHomePosition", "mission")
    home = tuple(_numbers(home_raw, "mission.plannedHomePosition", 3))
    raw_items = _list(_need(mission, "items", "mission"), "mission.items")
    items = [home_item(*home)]
    items += [_parse_item(raw, f"mission.items[{i}]", i + 1) for i, raw in enumerate(raw_items)]
    fence = _obj(doc.get("geoFence", {}), "geoFence")
    polygons, circles = _parse_polygons(fence), _parse_circles(fence)
    rally = _obj(doc.get("rallyPoints", {}), "rallyPoints")
    points = tuple(
        tuple(_numbers(p, f"rallyPoints.points[{i}]", 3))
        for i, p in enumerate(_list(rally.get("points", []), "rallyPoints.points"))
    )
    return PlanFile(
        items=tuple(items),
        home=home,
        fence_polygons=polygons,
        fence_circles=circles,
        rally_points=points,
        cruise_speed=_optional_number(mission.get("cruiseSpeed"), "mission.cruiseSpeed"),
        hover_speed=_optional_number(mission.get("hoverSpeed"), "mission.hoverSpeed"),
        firmware_type=_integer(mission.get("firmwareType", FIRMWARE_ARDUPILOT), "firmwareType"),
        vehicle_type=_integer(mission.get("vehicleType", VEHICLE_FIXED_WING), "vehicleType"),
    )


def _parse_item(raw: Any, where: str, seq: int) -> MissionItem:
    """One SimpleItem of ``mission.items`` as mission item ``seq``."""
    entry = _obj(raw, where)
    if entry.get("type") != "SimpleItem":
        raise _PlanKeyError(
            f"{where}: type {clip(entry.get('type'))} is not supported (only SimpleItem)"
        )
    params = _numbers(_need(entry, "params", where), f"{where}.params", 7, allow_null=True)
    return MissionItem.from_params(
        seq,
        _integer(_need(entry, "command", where), f"{where}.command"),
        _integer(_need(entry, "frame", where), f"{where}.frame"),
        params,
        autocontinue=int(bool(entry.get("autoContinue", True))),
    )


def _parse_polygons(fence: dict[str, Any]) -> tuple[FencePolygon, ...]:
    polygons = []
    for i, raw in enumerate(_list(fence.get("polygons", []), "geoFence.polygons")):
        where = f"geoFence.polygons[{i}]"
        entry = _obj(raw, where)
        vertices = _list(_need(entry, "polygon", where), f"{where}.polygon")
        if len(vertices) < 3:
            raise _PlanKeyError(f"{where}.polygon: {len(vertices)} vertices, need at least 3")
        points = tuple(
            tuple(_numbers(v, f"{where}.polygon[{k}]", 2)) for k, v in enumerate(vertices)
        )
        polygons.append(FencePolygon(points, inclusion=bool(entry.get("inclusion", True))))
    return tuple(polygons)


def _parse_circles(fence: dict[str, Any]) -> tuple[FenceCircle, ...]:
    circles = []
    for i, raw in enumerate(_list(fence.get("circles", []), "geoFence.circles")):
        where = f"geoFence.circles[{i}]"
        entry = _obj(raw, where)
        circle = _obj(_need(entry, "circle", where), f"{where}.circle")
        center = tuple(_numbers(_need(circle, "center", where), f"{where}.circle.center", 2))
        radius = _numbers([_need(circle, "radius", where)], f"{where}.circle.radius", 1)[0]
        circles.append(FenceCircle(center, radius, inclusion=bool(entry.get("inclusion", True))))
    return tuple(circles)


def _json_num(value: float) -> float | int | None:
    value = float(value)
    if math.isnan(value):
        return None  # JSON has no NaN; QGC writes null for "unset" params
    return int(value) if value.is_integer() and abs(value) < 2**53 else value


def _obj(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _PlanKeyError(f"{where}: expected an object, got {type(value).__name__}")
    return value


def _list(value: Any, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise _PlanKeyError(f"{where}: expected a list, got {type(value).__name__}")
    return value


def _need(obj: dict[str, Any], key: str, where: str) -> Any:
    if key not in obj:
        raise _PlanKeyError(f"{where}: missing key {key!r}")
    return obj[key]


def _numbers(value: Any, where: str, count: int, *, allow_null: bool = False) -> list[float]:
    values = _list(value, where)
    if len(values) != count:
        raise _PlanKeyError(f"{where}: {len(values)} values, expected {count}")
    out = []
    for v in values:
        if v is None and allow_null:
            out.append(math.nan)
        elif isinstance(v, bool) or not isinstance(v, int | float):
            raise _PlanKeyError(f"{where}: {clip(v)} is not a number")
        else:
            try:
                out.append(float(v))
            except OverflowError:  # an integer beyond any float
                raise _PlanKeyError(f"{where}: {clip(v)} is too large") from None
    return out


def _integer(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _PlanKeyError(f"{where}: {clip(value)} is not an integer")
    return value


def _optional_number(value: Any, where: str) -> float | None:
    if value is None:
        return None
    return _numbers([value], where, 1)[0]
