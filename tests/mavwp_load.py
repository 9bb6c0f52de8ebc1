"""Load a .waypoints file with pymavlink's own loader (the independent reference reader)."""

from __future__ import annotations

from pathlib import Path

from pymavlink import mavutil, mavwp


def mavwp_items(path: str | Path) -> list:
    """The MISSION_ITEM messages pymavlink's ``MAVWPLoader`` reads from ``path``.

    pymavlink picks its MAVLink 1 or 2 message classes when ``mavutil`` is first imported,
    but ``mavwp`` decides per call from the MAVLINK20 environment variable, which
    ``groundstation.link`` sets at import: realign the two so the loader works whatever
    was imported first in this process.
    """
    if mavutil.mavlink20() != (float(mavutil.mavlink.WIRE_PROTOCOL_VERSION) >= 2):
        mavutil.set_dialect(mavutil.current_dialect)
    loader = mavwp.MAVWPLoader()
    count = loader.load(str(path))
    return [loader.wp(i) for i in range(count)]


def mavwp_save(items: list, path: str | Path) -> None:
    """Write MISSION_ITEM messages with pymavlink's ``MAVWPLoader.save`` (6 decimals)."""
    loader = mavwp.MAVWPLoader()
    for item in items:
        loader.add(item)
    loader.save(str(path))
