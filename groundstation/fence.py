"""No-fly zones as a MAVLink FENCE mission: exclusion polygons, vertex by vertex.

Each zone of n vertices becomes n items of MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
(5002) with mission_type FENCE, param1 = n (the vertex count, repeated on every
vertex as the MAVLink spec requires), x/y = lat/lon, frame 0 (global) as
ArduPilot writes them. Items are numbered from 0: a fence has no home line.
"""

from __future__ import annotations

from collections.abc import Sequence

from groundstation.formats.waypoints import MissionFileError
from mavproto.items import Command, Frame, MissionItem, MissionType

LatLon = tuple[float, float]


def fence_items(zones_latlon: Sequence[Sequence[LatLon]]) -> list[MissionItem]:
    """FENCE items for exclusion polygons given as (lat, lon) vertices (not closed)."""
    items: list[MissionItem] = []
    for polygon in zones_latlon:
        vertices = list(polygon)
        if len(vertices) < 3:
            raise ValueError(f"a fence polygon needs at least 3 vertices, got {len(vertices)}")
        for lat, lon in vertices:
            items.append(
                MissionItem(
                    seq=len(items),
                    command=Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                    frame=Frame.GLOBAL,
                    param1=float(len(vertices)),
                    x=float(lat),
                    y=float(lon),
                    mission_type=MissionType.FENCE,
                )
            )
    return items


def zones_from_fence_items(items: Sequence[MissionItem]) -> list[tuple[LatLon, ...]]:
    """The exclusion polygons of a FENCE mission, the inverse of :func:`fence_items`.

    Items of other fence kinds (inclusion polygons, circles, return point) are
    skipped. A polygon whose vertex count (param1) disagrees between its
    vertices, or that the list ends before completing, raises
    :class:`MissionFileError` naming the item.
    """
    polygons: list[tuple[LatLon, ...]] = []
    i = 0
    while i < len(items):
        item = items[i]
        if item.command != Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION:
            i += 1
            continue
        count = item.param1
        if count < 3 or not float(count).is_integer():
            raise MissionFileError(f"fence item {item.seq}: vertex count {count:g} is not valid")
        n = int(count)
        group = items[i : i + n]
        if len(group) < n:
            raise MissionFileError(
                f"fence item {item.seq}: polygon of {n} vertices ends after {len(group)}"
            )
        for vertex in group:
            if vertex.command != item.command or vertex.param1 != count:
                raise MissionFileError(
                    f"fence item {vertex.seq}: expected vertex of the {n}-vertex exclusion "
                    f"polygon starting at item {item.seq}"
                )
        polygons.append(tuple((v.x, v.y) for v in group))
        i += n
    return polygons
