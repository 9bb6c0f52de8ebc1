"""`--backend mavsdk`: the same verified upload, through MAVSDK's MissionRaw plugin.

For operators who prefer MAVSDK's transfer code. MAVSDK 4 runs in-process
(no mavsdk_server): a ground-station Mavsdk instance connects, finds the
autopilot, uploads with ``MissionRaw.upload_mission`` (``upload_geofence``
for the fence), downloads again and compares with
:func:`groundstation.transfer.compare_items`, exactly as our own engine is
verified. The home rule follows MAVSDK's idea of the autopilot.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from groundstation.link import VehicleInfo
from groundstation.protocol.engine import mavlink
from groundstation.protocol.results import (
    LinkError,
    TransferCancelled,
    TransferError,
    TransferRejected,
    TransferTimeout,
    VehicleNotFound,
)
from groundstation.targets import UploadOptions, UploadTarget
from groundstation.transfer import (
    TransferReport,
    check_upload,
    compare_items,
    items_for_autopilot,
    resolve_profile,
)
from mavproto.items import MissionItem, MissionType
from mavproto.profiles import AutopilotProfile
from mavproto.results import MissionResult


def mavsdk_url(connection: str) -> str:
    """A pymavlink connection string as a MAVSDK connection URL.

    ``udpin:H:P`` -> ``udpin://H:P``, ``udpout:H:P`` -> ``udpout://H:P``,
    ``tcp:H:P`` -> ``tcpout://H:P``, ``/dev/ttyUSB0[,BAUD]`` -> ``serial:///dev/ttyUSB0:BAUD``.
    """
    if "://" in connection:
        return connection
    scheme, sep, rest = connection.partition(":")
    if sep and scheme in ("udpin", "udpout", "udp"):
        host, _, port = rest.rpartition(":")
        if scheme == "udpin" and host in ("", "0.0.0.0"):
            host = "0.0.0.0"  # MAVSDK rejects udpin://:PORT
        return f"{'udpin' if scheme in ('udpin', 'udp') else 'udpout'}://{host}:{port}"
    if sep and scheme == "tcp":
        return f"tcpout://{rest}"
    device, _, baud = connection.partition(",")
    return f"serial://{device}:{baud or 57600}"


def _to_mavsdk(items: Sequence[MissionItem]):
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    return [
        RawItem(
            seq=it.seq,
            frame=int(it.frame),
            command=int(it.command),
            current=int(it.current),
            autocontinue=int(it.autocontinue),
            param1=it.param1,
            param2=it.param2,
            param3=it.param3,
            param4=it.param4,
            x=it.wire_x,
            y=it.wire_y,
            z=it.z,
            mission_type=int(it.mission_type),
        )
        for it in items
    ]


def items_from_mavsdk(raw) -> list[MissionItem]:
    """MAVSDK MissionRaw items (x, y as int32) as mission items."""
    return [
        MissionItem.from_wire(
            seq=r.seq,
            command=r.command,
            frame=r.frame,
            current=r.current,
            autocontinue=r.autocontinue,
            param1=r.param1,
            param2=r.param2,
            param3=r.param3,
            param4=r.param4,
            x=r.x,
            y=r.y,
            z=r.z,
            mission_type=r.mission_type,
        )
        for r in raw
    ]


# mavsdk's Autopilot enum (PX4 1, ARDUPILOT 2) as MAV_AUTOPILOT
_AUTOPILOT = {1: mavlink.MAV_AUTOPILOT_PX4, 2: mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA}


def upload_target_mavsdk(
    target: UploadTarget,
    options: UploadOptions,
    report: Callable[[str, int, int], None],
) -> tuple[TransferReport, TransferReport | None]:
    """Upload (and verify) one target's mission, and fence if any, with MAVSDK."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw

    if options.signing_key is not None:
        raise LinkError("--backend mavsdk does not support --signing-key here; use --backend ours")
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        system = _first_autopilot(drone, target, options.heartbeat_timeout)
        info = _vehicle_info(system)
        profile = resolve_profile(info, options.autopilot)
        mission_raw = MissionRaw(system)
        lists = [(MissionType.MISSION, target.items)]
        if target.fence is not None:
            lists.append((MissionType.FENCE, target.fence))
        for mission_type, file_items in lists:  # every list is checked before any is sent
            check_upload(file_items, info, mission_type, vehicle=target.vehicle, autopilot=profile)
        reports = [
            _upload_list(mission_raw, target.vehicle, info, profile, mission_type, items, report)
            for mission_type, items in lists
        ]
        if options.start:
            _start(system, mission_raw, target, info.system_id, profile, report)
        return reports[0], (reports[1] if len(reports) > 1 else None)
    finally:
        drone.destroy()


def _first_autopilot(drone, target: UploadTarget, timeout: float):
    """Connect ``drone`` to the target and wait for an autopilot; its MAVSDK System."""
    url = mavsdk_url(target.connection)
    result = drone.add_any_connection(url)
    if int(getattr(result, "value", result)) not in (0, 1):  # SUCCESS
        raise LinkError(f"MAVSDK cannot open {url}: {result}")
    system = drone.first_autopilot(timeout)
    if system is None:
        raise VehicleNotFound(
            f"vehicle {target.vehicle}: MAVSDK found no autopilot on {url} within {timeout:g} s"
        )
    return system


def _vehicle_info(system) -> VehicleInfo:
    """What MAVSDK tells of the vehicle, as a HEARTBEAT would."""
    # MAVSDK does not hand us the MAV_TYPE; mavplan plans fixed-wing missions, so an
    # ArduPilot vehicle is taken as ArduPlane unless --autopilot says otherwise.
    autopilot = _AUTOPILOT.get(int(system.autopilot_type().value), 0)
    return VehicleInfo(int(system.get_system_id()), 1, autopilot, mavlink.MAV_TYPE_FIXED_WING)


def _upload_list(
    mission_raw,
    vehicle: str,
    info: VehicleInfo,
    profile: AutopilotProfile,
    mission_type: int,
    file_items: Sequence[MissionItem],
    report: Callable[[str, int, int], None],
) -> TransferReport:
    """Upload one list through MissionRaw, download it again and compare; the report."""
    from mavsdk.plugins.mission_raw import MissionRawError

    to_send, rule = items_for_autopilot(file_items, profile, mission_type)
    mission = mission_type == MissionType.MISSION
    phase = "mission" if mission else "fence"
    where = {"vehicle": vehicle, "system_id": info.system_id, "mission_type": mission_type}
    t0 = time.perf_counter()
    report(phase, 0, len(to_send))
    try:
        upload = mission_raw.upload_mission if mission else mission_raw.upload_geofence
        upload(_to_mavsdk(to_send))
    except MissionRawError as exc:
        raise _error(exc, operation="upload", **where) from None
    t_up = time.perf_counter() - t0
    report(phase, len(to_send), len(to_send))
    try:
        raw = mission_raw.download_mission() if mission else mission_raw.download_geofence()
    except MissionRawError as exc:
        raise _error(exc, operation="download", **where) from None
    skip_home = mission and profile.home_at_seq0
    compare_items(to_send, items_from_mavsdk(raw), skip_home=skip_home, profile=profile, **where)
    return TransferReport(
        vehicle=vehicle,
        system_id=info.system_id,
        autopilot=f"{info.autopilot_name} (MAVSDK)",
        mission_type=int(mission_type),
        items=len(to_send),
        home_rule=rule,
        verified=True,
        seconds=time.perf_counter() - t0,
        upload_seconds=t_up,
        resent=0,
        profile=profile.name,
    )


def _start(
    system,
    mission_raw,
    target: UploadTarget,
    sysid: int,
    profile: AutopilotProfile,
    report: Callable[[str, int, int], None],
) -> None:
    """Make the first real item current, arm and start the mission through MAVSDK."""
    from mavsdk.plugins.action import Action, ActionError
    from mavsdk.plugins.mission_raw import MissionRawError

    first = 1 if profile.home_at_seq0 else 0
    report("start", 0, 1)
    action = Action(system)
    try:
        mission_raw.set_current_mission_item(first)
        # an autopilot flies AUTO only armed, and MissionRaw.start_mission does not arm
        action.arm()
        mission_raw.start_mission()
    except MissionRawError as exc:
        raise _error(exc, operation="start", **where_mission(target, sysid)) from None
    except ActionError as exc:
        name = getattr(getattr(exc, "result", None), "name", str(exc))
        raise LinkError(
            f"vehicle {target.vehicle} (sysid {sysid}): arming through MAVSDK failed: {name}"
        ) from None
    finally:
        action.destroy()


def where_mission(target: UploadTarget, sysid: int) -> dict:
    return {"vehicle": target.vehicle, "system_id": sysid, "mission_type": MissionType.MISSION}


def _error(exc, *, operation: str, **where) -> TransferError:
    """A MAVSDK MissionRawError as the matching TransferError."""
    name = getattr(getattr(exc, "result", None), "name", str(exc))
    detail = f"failed in MAVSDK: MissionRaw {name}"
    if name == "TIMEOUT":
        return TransferTimeout(
            f"timed out in MAVSDK (MissionRaw {name})", operation=operation, **where
        )
    if name in ("TRANSFER_CANCELLED",):
        return TransferCancelled(detail, operation=operation, **where)
    codes = {
        "NO_SYSTEM": MissionResult.ERROR,
        "DENIED": MissionResult.DENIED,
        "UNSUPPORTED": MissionResult.UNSUPPORTED,
        "INVALID_ARGUMENT": MissionResult.INVALID,
        "BUSY": MissionResult.DENIED,
    }
    result = codes.get(name, MissionResult.ERROR)
    return TransferRejected(detail, result=result, operation=operation, **where)
