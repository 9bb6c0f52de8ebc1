"""Convert a mission between the formats of :mod:`groundstation.formats.registry`.

The format is chosen by the file extension. A ``.waypoints`` file carries the
mission only; converting a ``.plan`` to it drops the geofence and rally points
(the result says so), converting the other way gives a plan without them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from groundstation.formats.registry import dropped_by, format_for, read_mission, write_mission
from groundstation.formats.waypoints import MissionFileError


@dataclass(frozen=True)
class Conversion:
    source: Path
    target: Path
    items: int  # mission items written, home included
    dropped: tuple[str, ...] = ()  # what the target format cannot hold


def convert_mission(source: str | os.PathLike[str], target: str | os.PathLike[str]) -> Conversion:
    """Read ``source`` and write the same mission to ``target`` (atomically)."""
    src, dst = Path(source), Path(target)
    format_for(src), format_for(dst)  # both extensions known, before reading anything
    if src.resolve() == dst.resolve():
        raise MissionFileError(f"{src}: input and output are the same file")
    doc = read_mission(src)
    if not doc.items:
        raise MissionFileError(f"{src}: no items (not even home): nothing to convert")
    write_mission(dst, doc)
    return Conversion(src, dst, len(doc.items), dropped_by(dst, doc))
