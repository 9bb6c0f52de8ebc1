"""Verified mission transfer with one vehicle: upload, read back, compare.

The functions here run the protocol engines of :mod:`groundstation.protocol`
over a :class:`groundstation.link.Link` and add what an operator needs on
top: the home rule of the autopilot, verification by download, and a report.

Home rule. Line 0 of a ``.waypoints`` file is home. ArduPilot keeps home as
mission seq 0, so it gets every line; PX4 and other autopilots start the
mission at seq 0 with the first real item, so line 0 is dropped and the rest
renumbered. The autopilot comes from the vehicle's HEARTBEAT. On download,
ArduPilot rewrites seq 0 with its own home position, so verification skips
the home item there (it compares the rest item by item).
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

from groundstation.link import Link, ProgressCallback, VehicleInfo
from groundstation.protocol.engine import Clear, Download, Upload, mavlink
from groundstation.protocol.results import VerificationMismatch
from groundstation.protocol.timing import Timeouts
from mavproto.items import MissionItem, MissionType

HOME_KEPT = "home kept as seq 0"
HOME_DROPPED = "home line dropped"
NO_HOME = "no home (not a mission)"


@dataclass(frozen=True)
class TransferReport:
    """The outcome of one verified upload."""

    vehicle: str
    system_id: int
    autopilot: str
    mission_type: int
    items: int  # items sent
    home_rule: str
    verified: bool
    seconds: float  # upload and verification, wall time
    upload_seconds: float
    resent: int  # messages sent again (re-requests and timeouts)


def items_for_autopilot(
    file_items: Sequence[MissionItem], info: VehicleInfo, mission_type: int = MissionType.MISSION
) -> tuple[list[MissionItem], str]:
    """The items to send to this vehicle, numbered from 0, and the home rule applied.

    For a MISSION, ArduPilot gets every line (line 0, home, becomes seq 0);
    other autopilots get everything after line 0. FENCE and RALLY lists have
    no home line and go as they are.
    """
    typed = [replace(it, mission_type=int(mission_type)) for it in file_items]
    if mission_type != MissionType.MISSION:
        rule = NO_HOME
    elif info.is_ardupilot:
        rule = HOME_KEPT
    else:
        typed, rule = typed[1:], HOME_DROPPED
    if mission_type == MissionType.MISSION:
        items = [replace(it, seq=i, current=int(i == 0)) for i, it in enumerate(typed)]
    else:
        items = [replace(it, seq=i) for i, it in enumerate(typed)]
    return items, f"{rule} ({info.autopilot_name})" if rule != NO_HOME else rule


def upload_mission(
    link: Link,
    items: Sequence[MissionItem],
    mission_type: int = MissionType.MISSION,
    *,
    system_id: int | None = None,
    vehicle: str | None = None,
    timeouts: Timeouts | None = None,
    verify: bool = True,
    apply_home_rule: bool = True,
    on_progress: ProgressCallback | None = None,
    on_verify: ProgressCallback | None = None,
    heartbeat_timeout: float = 10.0,
) -> TransferReport:
    """Upload ``items`` (a file's items, line 0 home) to a vehicle and verify by download.

    Waits for the vehicle's HEARTBEAT (``system_id``, or the first vehicle
    heard), applies the home rule (:func:`items_for_autopilot`) unless
    ``apply_home_rule`` is false, uploads, downloads the same mission type and
    compares item by item. Raises a TransferError subclass (timeout, rejection,
    protocol violation, cancel) or VerificationMismatch; returns the report.
    """
    info = link.wait_heartbeat(system_id, heartbeat_timeout)
    label = vehicle if vehicle is not None else str(info.system_id)
    if apply_home_rule:
        to_send, rule = items_for_autopilot(items, info, mission_type)
    else:
        to_send = [replace(it, seq=i, mission_type=int(mission_type)) for i, it in enumerate(items)]
        rule = "as given"
    t0 = time.perf_counter()
    up = Upload(
        to_send,
        target_system=info.system_id,
        target_component=info.component_id,
        mission_type=mission_type,
        timeouts=timeouts,
        vehicle=label,
        send_ahead=info.autopilot != mavlink.MAV_AUTOPILOT_PX4,  # PX4 ends on an early item
    )
    link.run(up, on_progress)
    t_up = time.perf_counter() - t0
    resent = up.stats.resent
    if verify:
        down = Download(
            target_system=info.system_id,
            target_component=info.component_id,
            mission_type=mission_type,
            timeouts=timeouts,
            vehicle=label,
        )
        got = link.run(down, on_verify)
        resent += down.stats.resent
        compare_items(
            to_send,
            got,
            skip_home=mission_type == MissionType.MISSION and info.is_ardupilot,
            vehicle=label,
            system_id=info.system_id,
            mission_type=mission_type,
        )
    return TransferReport(
        vehicle=label,
        system_id=info.system_id,
        autopilot=info.autopilot_name,
        mission_type=int(mission_type),
        items=len(to_send),
        home_rule=rule,
        verified=verify,
        seconds=time.perf_counter() - t0,
        upload_seconds=t_up,
        resent=resent,
    )


def start_mission(
    link: Link, system_id: int, report: TransferReport, *, vehicle: str | None = None
) -> None:
    """Make the first real item current and start the mission; raises CommandFailed if refused.

    Sends MAV_CMD_DO_SET_MISSION_CURRENT (falling back to the older
    MISSION_SET_CURRENT message if the vehicle does not support the command)
    and MAV_CMD_MISSION_START, each checked against its COMMAND_ACK.
    """
    from groundstation.protocol.engine import mavlink
    from groundstation.protocol.results import CommandFailed

    info = link.wait_heartbeat(system_id, 2.0)
    label = vehicle or str(system_id)
    first = 1 if report.home_rule.startswith(HOME_KEPT) else 0
    last = max(report.items - 1, first)
    result = link.command_long(info, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (first,))
    if result == mavlink.MAV_RESULT_UNSUPPORTED:
        link.send(mavlink.MAVLink_mission_set_current_message(system_id, info.component_id, first))
    elif result != mavlink.MAV_RESULT_ACCEPTED:
        raise CommandFailed(
            f"vehicle {label} (sysid {system_id}): MAV_CMD_DO_SET_MISSION_CURRENT {first} "
            f"refused: {_mav_result(result)}"
        )
    result = link.command_long(info, mavlink.MAV_CMD_MISSION_START, (first, last))
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise CommandFailed(
            f"vehicle {label} (sysid {system_id}): MAV_CMD_MISSION_START refused: "
            f"{_mav_result(result)}"
        )


def _mav_result(code: int) -> str:
    from groundstation.protocol.engine import mavlink

    entry = mavlink.enums["MAV_RESULT"].get(code)
    return entry.name if entry else f"MAV_RESULT {code}"


def download_mission(
    link: Link,
    mission_type: int = MissionType.MISSION,
    *,
    system_id: int | None = None,
    vehicle: str | None = None,
    timeouts: Timeouts | None = None,
    on_progress: ProgressCallback | None = None,
    heartbeat_timeout: float = 10.0,
) -> tuple[list[MissionItem], VehicleInfo]:
    """The vehicle's list of ``mission_type``, as it numbers it, and who it came from."""
    info = link.wait_heartbeat(system_id, heartbeat_timeout)
    down = Download(
        target_system=info.system_id,
        target_component=info.component_id,
        mission_type=mission_type,
        timeouts=timeouts,
        vehicle=vehicle if vehicle is not None else str(info.system_id),
    )
    return link.run(down, on_progress), info


def clear_mission(
    link: Link,
    mission_type: int = MissionType.MISSION,
    *,
    system_id: int | None = None,
    vehicle: str | None = None,
    timeouts: Timeouts | None = None,
    heartbeat_timeout: float = 10.0,
) -> VehicleInfo:
    """Erase the vehicle's list of ``mission_type`` (MissionType.ALL: every list)."""
    info = link.wait_heartbeat(system_id, heartbeat_timeout)
    clear = Clear(
        target_system=info.system_id,
        target_component=info.component_id,
        mission_type=mission_type,
        timeouts=timeouts,
        vehicle=vehicle if vehicle is not None else str(info.system_id),
    )
    link.run(clear)
    return info


def as_file_items(items: Sequence[MissionItem], info: VehicleInfo) -> list[MissionItem]:
    """Downloaded MISSION items as a ``.waypoints`` file holds them (line 0 home).

    ArduPilot's seq 0 is home already. Other autopilots have no home item, so
    one is made from the first global item's position (altitude 0, frame 0);
    a file needs a line 0 and the vehicle did not say where home is.
    """
    from mavproto.items import Command, Frame

    if info.is_ardupilot:
        out = list(items)
    else:
        first = next((it for it in items if it.is_global), None)
        home = MissionItem(
            seq=0,
            command=Command.NAV_WAYPOINT,
            frame=Frame.GLOBAL,
            current=1,
            x=first.x if first else 0.0,
            y=first.y if first else 0.0,
            z=0.0,
        )
        out = [home, *items]
    return [replace(it, seq=i, current=1 if i == 0 else 0) for i, it in enumerate(out)]


# -- verification -----------------------------------------------------------------


def compare_items(
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    *,
    skip_home: bool,
    vehicle: str,
    system_id: int,
    mission_type: int,
) -> None:
    """Raise VerificationMismatch at the first item or field that differs on the wire.

    Items compare as MISSION_ITEM_INT carries them (int32 x/y, float32
    params; see MissionItem.same_on_wire); seq and current are not compared.
    With ``skip_home`` item 0 is only required to exist (ArduPilot rewrites it).
    """
    where = {
        "vehicle": vehicle,
        "system_id": system_id,
        "mission_type": mission_type,
        "operation": "upload",
    }
    if len(got) != len(sent):
        raise VerificationMismatch(
            f"not verified: sent {len(sent)} items but the vehicle holds {len(got)}",
            item=min(len(got), len(sent)),
            **where,
        )
    for i, (a, b) in enumerate(zip(sent, got, strict=True)):
        if skip_home and i == 0:
            continue
        if a.same_on_wire(b):
            continue
        name, want, have = first_difference(a, b)
        raise VerificationMismatch(
            f"not verified: item {i} differs in {name} (sent {want}, vehicle holds {have})",
            item=i,
            **where,
        )


def first_difference(a: MissionItem, b: MissionItem) -> tuple[str, object, object]:
    """The first field (as the wire carries it) where ``a`` and ``b`` differ."""
    for name in ("command", "frame", "autocontinue", "mission_type"):
        if int(getattr(a, name)) != int(getattr(b, name)):
            return name, int(getattr(a, name)), int(getattr(b, name))
    if a.wire_x != b.wire_x:
        return "x", a.x, b.x
    if a.wire_y != b.wire_y:
        return "y", a.y, b.y
    for name in ("param1", "param2", "param3", "param4", "z"):
        fa, fb = _f32(getattr(a, name)), _f32(getattr(b, name))
        if fa != fb and not (math.isnan(fa) and math.isnan(fb)):
            return name, getattr(a, name), getattr(b, name)
    return "nothing", None, None


def _f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]
