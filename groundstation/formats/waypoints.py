"""QGC WPL 110 ``.waypoints`` files: the plain-text mission format (QGC, MAVProxy, Mission Planner).

One header line ``QGC WPL 110``, then one tab-separated line per item::

    seq current frame command param1 param2 param3 param4 lat lon alt autocontinue

Line 0 (seq 0) is home: frame 0 (global, altitude AMSL), current 1. Latitude and
longitude are written with 8 decimals (about 1 mm; pymavlink's own writer keeps
only 6). Reading accepts what pymavlink's ``mavwp.MAVWPLoader`` accepts (tabs or
spaces, blank lines, ``#`` comments, the older ``QGC WPL 100`` layout) and rejects
anything else with the file name and the line number.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from groundstation.formats.atomic_file import write_text_atomic
from mavproto.items import Command, MissionItem, MissionType
from planner.errors import MavplanError
from planner.files import FileReadError, read_bounded

HEADER_110 = "QGC WPL 110"
HEADER_100 = "QGC WPL 100"
LATLON_DECIMALS = 8

# QGC WPL 100 used its own action numbers; pymavlink maps them like this.
_V100_COMMANDS = {
    2: Command.NAV_TAKEOFF,
    3: Command.NAV_RETURN_TO_LAUNCH,
    4: Command.NAV_LAND,
    24: Command.NAV_TAKEOFF,
    26: Command.NAV_LAND,
    25: Command.NAV_WAYPOINT,
    27: Command.NAV_LOITER_UNLIM,
}


class MissionFileError(MavplanError):
    """A mission file (``.waypoints`` or ``.plan``) is unreadable or malformed."""


def format_waypoints(items: Iterable[MissionItem]) -> str:
    """The text of a QGC WPL 110 file holding ``items`` in order (seq renumbered from 0)."""
    lines = [HEADER_110]
    for seq, item in enumerate(items):
        fields = [
            str(seq),
            str(int(item.current)),
            str(int(item.frame)),
            str(int(item.command)),
            _num(item.param1),
            _num(item.param2),
            _num(item.param3),
            _num(item.param4),
            _coord(item.x) if item.is_global else _num(item.x),
            _coord(item.y) if item.is_global else _num(item.y),
            _num(item.z),
            str(int(item.autocontinue)),
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def write_waypoints(path: str | os.PathLike[str], items: Iterable[MissionItem]) -> Path:
    """Write ``items`` as a QGC WPL 110 file, atomically (no half-written file on failure)."""
    return write_text_atomic(path, format_waypoints(items))


def read_waypoints(
    path: str | os.PathLike[str], mission_type: int = MissionType.MISSION
) -> list[MissionItem]:
    """The items of a QGC WPL 110 (or 100) file, in order.

    Raises :class:`MissionFileError` naming the file and line for an unreadable
    or empty file, a bad header, a line with the wrong number of columns, a
    field that is not a number (or not an integer where one is due), a
    sequence number out of order, or a current/autocontinue flag other than 0/1.
    A file holding only the header is an empty mission (``[]``).
    """
    return parse_waypoints(read_text(path), source=str(path), mission_type=mission_type)


def read_text(path: str | os.PathLike[str]) -> str:
    """A mission file's text; :class:`MissionFileError` if it is unreadable or not UTF-8.

    Regular files of at most :data:`planner.files.MAX_FILE_BYTES` only (see
    :func:`planner.files.read_bounded`).
    """
    source = Path(path)
    try:
        return read_bounded(source).decode("utf-8-sig")
    except FileReadError as exc:
        raise MissionFileError(f"{source}: cannot read: {exc}") from None
    except UnicodeDecodeError as exc:
        raise MissionFileError(f"{source}: not a text file ({exc.reason})") from None


def parse_waypoints(
    text: str, *, source: str = "<text>", mission_type: int = MissionType.MISSION
) -> list[MissionItem]:
    """Parse the text of a ``.waypoints`` file (see :func:`read_waypoints`)."""
    lines = text.splitlines()
    if not text.strip():
        raise MissionFileError(f"{source}: empty file (expected a '{HEADER_110}' header)")
    header = lines[0].strip()
    if header == HEADER_110:
        parse_line = _parse_v110
    elif header == HEADER_100:
        parse_line = _parse_v100
    else:
        raise MissionFileError(
            f"{source}, line 1: not a QGC WPL 110 file (header {header[:40]!r}, "
            f"expected '{HEADER_110}')"
        )
    items: list[MissionItem] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        try:
            item = parse_line(line.split(), mission_type)
        except ValueError as exc:
            raise MissionFileError(f"{source}, line {lineno}: {exc}") from None
        if item.seq != len(items):
            raise MissionFileError(
                f"{source}, line {lineno}: sequence number {item.seq} out of order "
                f"(expected {len(items)})"
            )
        items.append(item)
    return items


def _parse_v110(cols: list[str], mission_type: int) -> MissionItem:
    if len(cols) != 12:
        raise ValueError(f"{len(cols)} columns, expected 12")
    seq, current, frame, command = (_int(cols[i], name) for i, name in enumerate(_V110_INTS))
    params = [_float(cols[i], name) for i, name in zip(range(4, 11), _V110_FLOATS, strict=True)]
    autocontinue = _int(cols[11], "autocontinue")
    return _item(seq, current, frame, command, params, autocontinue, mission_type)


def _parse_v100(cols: list[str], mission_type: int) -> MissionItem:
    # Column layout of the 2009 format, as pymavlink's loader reads it.
    if len(cols) != 13:
        raise ValueError(f"{len(cols)} columns, expected 13 (QGC WPL 100)")
    seq, frame, action = _int(cols[0], "seq"), _int(cols[1], "frame"), _int(cols[2], "action")
    current, autocontinue = _int(cols[7], "current"), _int(cols[12], "autocontinue")
    f = {name: _float(cols[i], name) for i, name in _V100_FLOATS}
    params = [f["param1"], f["param2"], f["param3"], f["param4"], f["lat"], f["lon"], f["alt"]]
    command = int(_V100_COMMANDS.get(action, action))
    return _item(seq, current, frame, command, params, autocontinue, mission_type)


_V110_INTS = ("seq", "current", "frame", "command")
_V110_FLOATS = ("param1", "param2", "param3", "param4", "latitude/x", "longitude/y", "altitude")
_V100_FLOATS = (
    (3, "param3"),
    (4, "param4"),
    (5, "param1"),
    (6, "param2"),
    (8, "lon"),
    (9, "lat"),
    (10, "alt"),
)


def _item(
    seq: int,
    current: int,
    frame: int,
    command: int,
    params: list[float],
    autocontinue: int,
    mission_type: int,
) -> MissionItem:
    for name, flag in (("current", current), ("autocontinue", autocontinue)):
        if flag not in (0, 1):
            raise ValueError(f"{name} is {flag}, expected 0 or 1")
    if seq < 0 or frame < 0 or command < 0:
        raise ValueError("seq, frame and command must not be negative")
    item = MissionItem.from_params(
        seq,
        command,
        frame,
        params,
        current=current,
        autocontinue=autocontinue,
        mission_type=mission_type,
    )
    # MISSION_ITEM_INT carries x/y as integers: a NaN or infinite position cannot be sent.
    if not (math.isfinite(item.x) and math.isfinite(item.y)):
        raise ValueError("latitude/longitude (x/y) must be finite")
    return item


def _int(text: str, name: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{name} {clip(text)} is not an integer") from None


def _float(text: str, name: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{name} {clip(text)} is not a number") from None


def clip(value: Any, limit: int = 30) -> str:
    """``repr(value)``, cut so an error stays one short line whatever a file holds.

    The one way every reader of :mod:`groundstation.formats` quotes a bad value.
    """
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**limit:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} chars)"


def _num(value: float) -> str:
    """Shortest text that reads back as the same float (``repr``); NaN as ``nan``."""
    value = float(value)
    if math.isnan(value):
        return "nan"
    if value.is_integer() and abs(value) < 1e15:
        return f"{value:.1f}"
    return repr(value)


def _coord(value: float) -> str:
    return f"{float(value):.{LATLON_DECIMALS}f}"
