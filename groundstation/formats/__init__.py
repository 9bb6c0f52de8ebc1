"""Every file format mavplan reads or writes, one module each.

Mission files, chosen by extension in one registry (:mod:`.registry`, ``FORMATS``):

- ``.waypoints``: QGC WPL 110 text, mission only (:mod:`.waypoints`);
- ``.plan``: QGroundControl plan JSON, mission, geofence and rally points (:mod:`.qgc_plan`).

A new mission format is one module with a reader and a writer and one entry in
``registry.FORMATS``; ``convert``, ``upload FILE`` and ``download -o`` find it
there. Entry points: :func:`read_mission`, :func:`write_mission`,
:func:`format_for` and :func:`convert_mission`.

The plan's own documents, written by ``mavplan plan`` (not chosen by extension):

- ``plan.json``: :mod:`.plan_json` (one typed schema that writes and reads it);
- ``plan.geojson``: :mod:`.geojson`.

Every writer goes through :mod:`.atomic_file` (a reader never sees half a file).
"""

from groundstation.formats.convert import Conversion, convert_mission
from groundstation.formats.registry import (
    FORMATS,
    MissionDocument,
    MissionFormat,
    dropped_by,
    format_for,
    known_extensions,
    read_mission,
    write_mission,
)
from groundstation.formats.waypoints import MissionFileError

__all__ = [
    "FORMATS",
    "Conversion",
    "MissionDocument",
    "MissionFileError",
    "MissionFormat",
    "convert_mission",
    "dropped_by",
    "format_for",
    "known_extensions",
    "read_mission",
    "write_mission",
]
