"""Synthetic mission item lists for tests and benchmarks (not for operators).

Shared by tests/ and benchmarks/ through the package, so neither imports the other.
"""

from __future__ import annotations

from mavproto.items import Command, Frame, MissionItem


def file_items(n: int, lat: float = 45.75, lon: float = 126.63) -> list[MissionItem]:
    """A .waypoints-like list: line 0 home (frame 0), then ``n`` waypoints.

    The waypoints step north-west from home with 7-decimal coordinates, acceptance
    radius 100 m and altitudes of thirds of a metre above 1000 m (so an autopilot that
    stores altitude in centimetres, as ArduPilot does, changes them).
    """
    home = MissionItem(
        seq=0, command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL, current=1, x=lat, y=lon, z=120.0
    )
    wps = [
        MissionItem(
            seq=i + 1,
            command=Command.NAV_WAYPOINT,
            frame=Frame.GLOBAL_RELATIVE_ALT,
            param2=100.0,
            x=lat + 1.234567e-4 * (i + 1),
            y=lon - 7.654321e-5 * (i + 1),
            z=1000.0 + (i % 7) / 3,
        )
        for i in range(n)
    ]
    return [home, *wps]
