"""Load a .waypoints file with pymavlink's own loader (the independent reference reader)."""

from __future__ import annotations

from pathlib import Path

from pymavlink import mavwp

import mavproto.mavlink2  # noqa: F401  (MAVLink 2 classes for mavwp)


def mavwp_items(path: str | Path) -> list:
    """The MISSION_ITEM messages pymavlink's ``MAVWPLoader`` reads from ``path``.

    ``mavproto.mavlink2`` keeps pymavlink's MAVLink 2 classes and ``mavwp`` in step.
    """
    loader = mavwp.MAVWPLoader()
    count = loader.load(str(path))
    return [loader.wp(i) for i in range(count)]


def mavwp_save(items: list, path: str | Path) -> None:
    """Write MISSION_ITEM messages with pymavlink's ``MAVWPLoader.save`` (6 decimals)."""
    loader = mavwp.MAVWPLoader()
    for item in items:
        loader.add(item)
    loader.save(str(path))
