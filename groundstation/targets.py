"""What `mavplan upload` sends where: targets from a plan directory or one mission file.

A :class:`UploadTarget` is one vehicle's items and connection; :class:`UploadOptions`
how to upload. :func:`targets_from_path` reads them from a ``mavplan plan`` output
directory (its plan.json, :mod:`groundstation.formats.plan_json`) or from one
``.waypoints``/``.plan`` file; :func:`parse_to` reads ``--to ID=CONNECTION``.
Both the upload (:mod:`groundstation.upload`) and the MAVSDK backend take these values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from groundstation.protocol.timing import Timeouts
from mavproto.items import MissionItem
from planner.errors import MavplanError


class UploadInputError(MavplanError):
    """The upload's input (plan directory, file, --to) is unusable."""


@dataclass(frozen=True)
class UploadTarget:
    """One vehicle to upload: its file's items (line 0 home) and where to reach it."""

    vehicle: str
    connection: str
    items: tuple[MissionItem, ...]
    system_id: int | None = None
    fence: tuple[MissionItem, ...] | None = None  # FENCE items to upload too (None: none)
    source: str = ""


@dataclass
class UploadOptions:
    backend: str = "ours"  # "ours" | "mavsdk"
    signing_key: bytes | None = None
    timeouts: Timeouts = field(default_factory=Timeouts)
    start: bool = False
    heartbeat_timeout: float = 10.0
    restore: bool = True  # read each list first and put it back if the new one fails
    autopilot: str | None = None  # --autopilot: a profile name instead of the HEARTBEAT's


def targets_from_path(
    path: str | Path, to: Mapping[str, str], *, fence: bool = False
) -> list[UploadTarget]:
    """Targets from a ``mavplan plan`` output directory or one mission file.

    A directory's ``plan.json`` lists the vehicles and their files; a
    vehicle's connection comes from ``to`` (``--to ID=CONNECTION``), else
    from plan.json (``connection``, ``system_id`` if recorded). With ``fence``
    the exclusion polygons of the ``.plan`` beside each file become FENCE
    items. A single ``.waypoints``/``.plan`` file needs one ``--to`` (``""``
    as the id accepts a bare CONNECTION).
    """
    path = Path(path)
    if path.is_dir():
        return _targets_from_dir(path, to, fence)
    if not path.exists():
        raise UploadInputError(f"{path}: no such file or directory")
    if len(to) != 1:
        raise UploadInputError(f"{path}: one file needs exactly one --to ID=CONNECTION")
    ((vid, conn),) = to.items()
    items, zones = _load_mission_file(path, fence)
    sysid = planned_system_id(path)
    return [UploadTarget(vid or path.stem, conn, items, sysid, zones, path.name)]


def _targets_from_dir(directory: Path, to: Mapping[str, str], fence: bool) -> list[UploadTarget]:
    """One target per vehicle with a file in the directory's plan.json."""
    from groundstation.formats.plan_json import read_plan_index

    plan_json = directory / "plan.json"
    entries = read_plan_index(plan_json)  # checked: ids, plain file names, system ids
    unknown = sorted(set(to) - {e.id for e in entries})
    if unknown:
        raise UploadInputError(
            f"--to names vehicle {unknown[0]}, not in {plan_json} "
            f"(vehicles: {', '.join(e.id for e in entries)})"
        )
    with_files = [(e, e.file) for e in entries if e.file]  # vehicles without tasks fly nothing
    if not with_files:
        raise UploadInputError(f"{plan_json}: nothing to upload, no vehicle has a mission")
    targets = []
    for e, file in with_files:
        conn = to.get(e.id) or e.connection
        if not conn:
            raise UploadInputError(
                f"vehicle {e.id} has no connection: pass --to {e.id}=CONNECTION "
                "(e.g. udpout:127.0.0.1:14550)"
            )
        items, zones = _load_mission_file(directory / file, fence)
        targets.append(UploadTarget(e.id, conn, items, e.system_id, zones, file))
    _shared_links_need_ids(targets)
    return targets


def _load_mission_file(
    file: Path, fence: bool
) -> tuple[tuple[MissionItem, ...], tuple[MissionItem, ...] | None]:
    """A file's items (line 0 home) and, with ``fence``, its exclusion zones as FENCE items.

    A ``.waypoints`` file takes its zones from the ``.plan`` beside it. Refuses an unknown
    extension and a mission with nothing after home.
    """
    from groundstation.fence import fence_items
    from groundstation.formats.qgc_plan import read_plan
    from groundstation.formats.registry import format_for
    from groundstation.formats.waypoints import read_waypoints

    if format_for(file).extension == ".plan":  # an unknown extension: refused here
        plan = read_plan(file)
        items = tuple(plan.items)
        zones = plan.exclusion_polygons
    else:
        items = tuple(read_waypoints(file))
        beside = file.with_suffix(".plan")
        zones = read_plan(beside).exclusion_polygons if fence and beside.exists() else None
        if fence and zones is None:
            raise UploadInputError(f"{file}: --fence needs {beside.name} beside it")
    if len(items) <= 1:  # line 0 is home: without another line there is no mission
        what = "no items" if not items else "only the home line"
        raise UploadInputError(
            f"{file}: the mission is empty ({what}), nothing to upload; "
            "use `mavplan clear` to clear a vehicle"
        )
    return items, (tuple(fence_items(zones)) if fence and zones is not None else None)


def planned_system_id(file: Path) -> int | None:
    """The system id a single mission file was planned for, if it says.

    The ``plan.json`` beside it (its entry's ``system_id``, else a numeric ``id``),
    else a ``vehicle-<N>`` file name. The upload then talks only to that system,
    so a wrong port fails naming who answered instead of loading the wrong vehicle.
    """
    from groundstation.formats.plan_json import PlanIndexError, read_plan_index

    plan_json = file.parent / "plan.json"
    if plan_json.exists():
        try:
            entries = read_plan_index(plan_json)
        except PlanIndexError:
            entries = ()
        for e in entries:
            if e.file == file.name:
                if e.system_id is not None:
                    return e.system_id
                if e.id.isdigit():
                    return int(e.id)
    stem = file.stem
    if stem.startswith("vehicle-") and stem[len("vehicle-") :].isdigit():
        return int(stem[len("vehicle-") :])
    return None


def _shared_links_need_ids(targets: list[UploadTarget]) -> None:
    """Vehicles behind one connection are told apart by system id (the vehicle id if numeric)."""
    by_conn: dict[str, int] = {}
    for t in targets:
        by_conn[t.connection] = by_conn.get(t.connection, 0) + 1
    for i, t in enumerate(targets):
        if by_conn[t.connection] > 1 and t.system_id is None:
            if not t.vehicle.isdigit():
                raise UploadInputError(
                    f"vehicles share {t.connection}: vehicle {t.vehicle} needs a numeric "
                    "system id (system_id in the scenario)"
                )
            targets[i] = UploadTarget(
                t.vehicle, t.connection, t.items, int(t.vehicle), t.fence, t.source
            )


def parse_to(values: Sequence[str]) -> dict[str, str]:
    """``ID=CONNECTION`` options as a dict (a bare CONNECTION gets the id ``""``)."""
    out: dict[str, str] = {}
    for v in values:
        vid, sep, conn = v.partition("=")
        if not sep or ":" in vid or "/" in vid:
            vid, conn = "", v
        if not conn:
            raise UploadInputError(f"--to {v!r}: expected ID=CONNECTION")
        out[vid] = conn
    return out
