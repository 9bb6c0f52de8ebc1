"""Verified mission transfer with one vehicle: upload, read back, compare.

The functions here run the protocol engines of :mod:`groundstation.protocol`
over a :class:`groundstation.link.Link` and add what an operator needs on
top: the autopilot's profile, verification by download, and a report.

Profile. What an autopilot does with items comes from one place,
:mod:`mavproto.profiles`, chosen from the vehicle's HEARTBEAT (autopilot and
vehicle type) or named with ``--autopilot``. Before anything is sent, every
item is checked against it (refused with one line naming item, field and
limit); after the upload the download is compared with what the profile says
the autopilot keeps (:meth:`AutopilotProfile.stored`), so a faithful autopilot
always verifies and a real difference is always caught.

Home rule. Line 0 of a ``.waypoints`` file is home. ArduPilot keeps home as
mission seq 0 (``home_at_seq0``), so it gets every line; PX4 and other
autopilots start the mission at seq 0 with the first real item, so line 0 is
dropped and the rest renumbered. On download ArduPilot hands back its own home
at seq 0 (``AP_Mission::read_cmd_from_storage``): seq 0 is compared in
command, frame and params, and a home elsewhere than line 0 is reported, not
failed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from groundstation.link import TEXT_LEAD, Link, ProgressCallback, VehicleInfo
from groundstation.protocol.engine import Clear, Download, Upload, check_items, mavlink
from groundstation.protocol.results import (
    CommandFailed,
    CommandNotAcked,
    TransferRejected,
    VerificationMismatch,
)
from groundstation.protocol.timing import Timeouts
from mavproto.items import MissionItem, MissionType, same_f32
from mavproto.profiles import AutopilotProfile, get_profile, profile_for_heartbeat
from mavproto.results import MissionResult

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
    profile: str = ""  # the autopilot profile the items were checked and verified against
    invalid_sequence: int = 0  # MAV_MISSION_INVALID_SEQUENCE answers taken in stride
    notes: tuple[str, ...] = ()  # what else the operator should know (lost final ACK, home)


def resolve_profile(
    target: VehicleInfo | AutopilotProfile, autopilot: str | AutopilotProfile | None = None
) -> AutopilotProfile:
    """The profile to use: ``autopilot`` (a name from ``--autopilot``) if given, else the
    one the vehicle's HEARTBEAT says (:func:`mavproto.profiles.profile_for_heartbeat`)."""
    if isinstance(autopilot, AutopilotProfile):
        return autopilot
    if autopilot:
        return get_profile(autopilot)
    if isinstance(target, AutopilotProfile):
        return target
    return profile_for_heartbeat(target.autopilot, target.vehicle_type)


def items_for_autopilot(
    file_items: Sequence[MissionItem],
    target: VehicleInfo | AutopilotProfile,
    mission_type: int = MissionType.MISSION,
) -> tuple[list[MissionItem], str]:
    """The items to send to this vehicle, numbered from 0, and the home rule applied.

    For a MISSION, an autopilot whose profile keeps home at seq 0 (ArduPilot) gets
    every line (line 0, home, becomes seq 0); others get everything after line 0.
    FENCE and RALLY lists have no home line and go as they are. Each item is then
    put as the profile wants it sent (:meth:`AutopilotProfile.to_send`).
    """
    profile = resolve_profile(target)
    typed = [replace(it, mission_type=int(mission_type)) for it in file_items]
    if mission_type != MissionType.MISSION:
        rule = NO_HOME
    elif profile.home_at_seq0:
        rule = HOME_KEPT
    else:
        typed, rule = typed[1:], HOME_DROPPED
    if mission_type == MissionType.MISSION:
        items = [replace(it, seq=i, current=int(i == 0)) for i, it in enumerate(typed)]
    else:
        items = [replace(it, seq=i) for i, it in enumerate(typed)]
    items = [profile.to_send(it) for it in items]
    return items, f"{rule} ({profile.name})" if rule != NO_HOME else rule


def check_upload(
    file_items: Sequence[MissionItem],
    info: VehicleInfo,
    mission_type: int,
    *,
    vehicle: str,
    autopilot: str | AutopilotProfile | None = None,
) -> None:
    """Raise ItemRefused if the vehicle could not store ``file_items`` (nothing is sent).

    For checking a second list (the fence) before the first one is uploaded.
    """
    profile = resolve_profile(info, autopilot)
    to_send, _ = items_for_autopilot(file_items, profile, mission_type)

    def where(item: int | None) -> dict:
        return {
            "vehicle": vehicle,
            "system_id": info.system_id,
            "mission_type": int(mission_type),
            "operation": "upload",
            "item": item,
        }

    check_items(to_send, profile, mission_type, where)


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
    autopilot: str | AutopilotProfile | None = None,
) -> TransferReport:
    """Upload ``items`` (a file's items, line 0 home) to a vehicle and verify by download.

    Waits for the vehicle's HEARTBEAT (``system_id``, or the first vehicle
    heard), picks its profile (``autopilot`` overrides the HEARTBEAT), applies
    the home rule (:func:`items_for_autopilot`) unless ``apply_home_rule`` is
    false, refuses what the profile cannot store (ItemRefused, nothing sent),
    uploads, downloads the same mission type and compares item by item with
    what the profile keeps. An upload whose final ACK was lost is always
    verified (the download settles it, and the report says so). Raises a
    TransferError subclass (refusal, timeout, rejection, protocol violation,
    cancel) or VerificationMismatch; returns the report.
    """
    info = link.wait_heartbeat(system_id, heartbeat_timeout)
    profile = resolve_profile(info, autopilot)
    label = vehicle if vehicle is not None else str(info.system_id)
    to_send, rule = _items_to_send(items, profile, mission_type, apply_home_rule)
    t0 = time.perf_counter()
    up = _upload(link, info, to_send, mission_type, profile, label, timeouts, on_progress)
    t_up = time.perf_counter() - t0
    resent = up.stats.resent
    notes = [f"{up.unconfirmed}; settled by the verifying download"] if up.unconfirmed else []
    if verify or up.unconfirmed:
        got, down = _download(link, info, mission_type, label, timeouts, on_verify)
        resent += down.stats.resent
        notes += _verified(to_send, got, profile, mission_type, label, info.system_id)
    return TransferReport(
        vehicle=label,
        system_id=info.system_id,
        autopilot=info.autopilot_name,
        mission_type=int(mission_type),
        items=len(to_send),
        home_rule=rule,
        verified=verify or bool(up.unconfirmed),
        seconds=time.perf_counter() - t0,
        upload_seconds=t_up,
        resent=resent,
        profile=profile.name,
        invalid_sequence=up.stats.invalid_sequence,
        notes=tuple(notes),
    )


def _upload(
    link: Link,
    info: VehicleInfo,
    items: list[MissionItem],
    mission_type: int,
    profile: AutopilotProfile,
    vehicle: str,
    timeouts: Timeouts | None,
    on_progress: ProgressCallback | None,
) -> Upload:
    """Run one upload of ``items`` as they are to be sent; the finished transfer."""
    up = Upload(
        items,
        target_system=info.system_id,
        target_component=info.component_id,
        mission_type=mission_type,
        timeouts=timeouts,
        vehicle=vehicle,
        # PX4 ends an upload on an early item; ArduPilot and MAVSDK drop it
        send_ahead=profile.name != "px4",
        profile=profile,
    )
    link.run(up, on_progress)
    return up


def _items_to_send(
    items: Sequence[MissionItem], profile: AutopilotProfile, mission_type: int, home_rule: bool
) -> tuple[list[MissionItem], str]:
    """The home rule applied (:func:`items_for_autopilot`), or the items renumbered as given."""
    if home_rule:
        return items_for_autopilot(items, profile, mission_type)
    as_given = [replace(it, seq=i, mission_type=int(mission_type)) for i, it in enumerate(items)]
    return as_given, "as given"


def _verified(
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    profile: AutopilotProfile,
    mission_type: int,
    vehicle: str,
    system_id: int,
) -> list[str]:
    """Compare the download with what was sent (raises if they differ); the notes to add."""
    home = compare_items(
        sent,
        got,
        skip_home=mission_type == MissionType.MISSION and profile.home_at_seq0,
        vehicle=vehicle,
        system_id=system_id,
        mission_type=mission_type,
        profile=profile,
    )
    return [home] if home else []


# -- starting a mission --------------------------------------------------------------

_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # 128


def start_mission(
    link: Link,
    system_id: int,
    report: TransferReport,
    *,
    vehicle: str | None = None,
    autopilot: str | AutopilotProfile | None = None,
    say: Callable[[str], None] | None = None,
    command_timeout: float = 1.0,
    command_retries: int = 2,
) -> list[str]:
    """Make the first real item current, switch to AUTO, arm if needed and start.

    Each step falls back when the vehicle never ACKs its command:
    MAV_CMD_DO_SET_MISSION_CURRENT -> MISSION_SET_CURRENT (confirmed by
    MISSION_CURRENT), MAV_CMD_DO_SET_MODE -> SET_MODE (confirmed by HEARTBEAT),
    then MAV_CMD_COMPONENT_ARM_DISARM if the HEARTBEAT says disarmed, then
    MAV_CMD_MISSION_START (not ACKed: accepted if the vehicle is in AUTO and
    armed). A refusal (an ACK other than ACCEPTED) raises CommandFailed. Returns
    one line per step saying what it did (also passed to ``say``).
    """
    info = link.wait_heartbeat(system_id, 2.0)
    start = _MissionStart(
        link,
        info,
        resolve_profile(info, autopilot),
        f"vehicle {vehicle or system_id} (sysid {system_id})",
        say,
        (command_timeout, command_retries),
    )
    first = 1 if report.home_rule.startswith(HOME_KEPT) else 0
    start.set_current(first)
    start.set_auto()
    start.arm()
    start.start(first, max(report.items - 1, first))
    return start.steps


_UNANSWERED = (None, mavlink.MAV_RESULT_UNSUPPORTED)  # a command's fallback is tried


class _MissionStart:
    """The steps of :func:`start_mission`, each a command with its fallback."""

    def __init__(
        self,
        link: Link,
        info: VehicleInfo,
        profile: AutopilotProfile,
        who: str,
        say: Callable[[str], None] | None,
        timing: tuple[float, int],
    ) -> None:
        self.link, self.info, self.profile, self.who = link, info, profile, who
        self.sysid = info.system_id
        self.say = say
        self.timing = timing
        self.steps: list[str] = []
        self.sent_at = time.monotonic()  # when the last command went out

    def done(self, text: str) -> None:
        self.steps.append(text)
        if self.say is not None:
            self.say(f"{self.who}: {text}")

    def command(self, cmd: int, params: tuple[float, ...]) -> int | None:
        """The command's MAV_RESULT; None if the vehicle never acknowledged it."""
        self.sent_at = time.monotonic()
        try:
            return self.link.command_long(self.info, cmd, params, *self.timing)
        except CommandNotAcked:
            return None

    def refused(self, what: str, result: int) -> CommandFailed:
        """The error for a refused command, with what the vehicle said about it (STATUSTEXT:
        ArduPilot's "PreArm: ...", PX4's "Arming denied: ...")."""
        said = self.link.vehicle_said(self.sysid, self.sent_at - TEXT_LEAD)
        return CommandFailed(f"{self.who}: {what} refused: {_mav_result(result)}{said}")

    def set_current(self, first: int) -> None:
        """1. The first real item current (MISSION_SET_CURRENT if the command is not taken)."""
        result = self.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (first,))
        if result == mavlink.MAV_RESULT_ACCEPTED:
            self.done(f"current item {first} (MAV_CMD_DO_SET_MISSION_CURRENT accepted)")
            return
        if result not in _UNANSWERED:
            raise self.refused(f"MAV_CMD_DO_SET_MISSION_CURRENT {first}", result)
        why = _why(result)
        self.link.send(
            mavlink.MAVLink_mission_set_current_message(self.sysid, self.info.component_id, first)
        )
        seen = _wait_for(
            lambda: (
                (m := self.link.latest(self.sysid, "MISSION_CURRENT")) is not None
                and m.seq == first
            ),
            2.0,
        )
        self.done(
            f"current item {first} (MAV_CMD_DO_SET_MISSION_CURRENT {why}; sent MISSION_SET_CURRENT"
            f"{', MISSION_CURRENT confirms' if seen else ', not confirmed by MISSION_CURRENT'})"
        )

    def set_auto(self) -> None:
        """2. Mode AUTO (SET_MODE, confirmed by HEARTBEAT, if the command is not taken)."""
        mode_params = self.profile.set_mode_params()
        if mode_params is None:
            self.done(f"mode not changed ({self.profile.label}: no known AUTO mode)")
            return
        auto = self.profile.auto_custom_mode
        result = self.command(mavlink.MAV_CMD_DO_SET_MODE, mode_params)
        if result == mavlink.MAV_RESULT_ACCEPTED:
            self.done("mode AUTO (MAV_CMD_DO_SET_MODE accepted)")
            return
        if result not in _UNANSWERED:
            raise self.refused("MAV_CMD_DO_SET_MODE AUTO", result)
        why = _why(result)
        self.link.send(mavlink.MAVLink_set_mode_message(self.sysid, 1, auto))
        if not _wait_for(lambda: _heartbeat_mode(self.link, self.sysid) == auto, 3.0):
            raise CommandFailed(
                f"{self.who}: mode AUTO not taken: MAV_CMD_DO_SET_MODE {why}, and after "
                "SET_MODE the HEARTBEAT still shows custom mode "
                f"{_heartbeat_mode(self.link, self.sysid)}"
            )
        self.done(f"mode AUTO (MAV_CMD_DO_SET_MODE {why}; SET_MODE, HEARTBEAT confirms)")

    def arm(self) -> None:
        """3. Arm, unless the HEARTBEAT says armed already."""
        if _armed(self.link, self.sysid):
            self.done("already armed")
            return
        result = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
        if result == mavlink.MAV_RESULT_ACCEPTED:
            self.done("armed (MAV_CMD_COMPONENT_ARM_DISARM accepted)")
        elif result is None:
            if not _wait_for(lambda: _armed(self.link, self.sysid), 3.0):
                raise CommandFailed(
                    f"{self.who}: arming not acknowledged and HEARTBEAT says disarmed"
                )
            self.done("armed (MAV_CMD_COMPONENT_ARM_DISARM not acknowledged; HEARTBEAT confirms)")
        else:
            raise self.refused("MAV_CMD_COMPONENT_ARM_DISARM (arm)", result)

    def start(self, first: int, last: int) -> None:
        """4. MAV_CMD_MISSION_START; not taken, the vehicle must be armed in AUTO already."""
        result = self.command(mavlink.MAV_CMD_MISSION_START, (first, last))
        if result == mavlink.MAV_RESULT_ACCEPTED:
            self.done(f"mission started at item {first} (MAV_CMD_MISSION_START accepted)")
            return
        if result not in _UNANSWERED:
            raise self.refused("MAV_CMD_MISSION_START", result)
        why = _why(result)
        in_auto = (
            self.profile.set_mode_params() is None
            or _heartbeat_mode(self.link, self.sysid) == self.profile.auto_custom_mode
        )
        if not (in_auto and _armed(self.link, self.sysid)):
            raise CommandFailed(
                f"{self.who}: MAV_CMD_MISSION_START {why} and the vehicle is not armed in AUTO"
            )
        self.done(
            f"mission running (MAV_CMD_MISSION_START {why}; armed in AUTO, it flies the mission)"
        )


def _why(result: int | None) -> str:
    return "not acknowledged" if result is None else "unsupported"


def _wait_for(condition: Callable[[], bool], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while True:
        if condition():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.05)


def _heartbeat_mode(link: Link, system_id: int) -> int | None:
    hb = link.latest(system_id, "HEARTBEAT")
    return None if hb is None else int(hb.custom_mode)


def _armed(link: Link, system_id: int) -> bool:
    hb = link.latest(system_id, "HEARTBEAT")
    return hb is not None and bool(hb.base_mode & _ARMED)


def _mav_result(code: int) -> str:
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
    label = vehicle if vehicle is not None else str(info.system_id)
    items, _ = _download(link, info, mission_type, label, timeouts, on_progress)
    return items, info


def _download(
    link: Link,
    info: VehicleInfo,
    mission_type: int,
    vehicle: str,
    timeouts: Timeouts | None,
    on_progress: ProgressCallback | None,
) -> tuple[list[MissionItem], Download]:
    """Run one download; its items and the transfer (for its stats)."""
    down = Download(
        target_system=info.system_id,
        target_component=info.component_id,
        mission_type=mission_type,
        timeouts=timeouts,
        vehicle=vehicle,
    )
    return link.run(down, on_progress), down


def clear_mission(
    link: Link,
    mission_type: int = MissionType.MISSION,
    *,
    system_id: int | None = None,
    vehicle: str | None = None,
    timeouts: Timeouts | None = None,
    heartbeat_timeout: float = 10.0,
) -> VehicleInfo:
    """Erase the vehicle's list of ``mission_type`` (MissionType.ALL: every list, one by
    one where the vehicle does not take ALL)."""
    info = link.wait_heartbeat(system_id, heartbeat_timeout)

    def clear(kind: int) -> None:
        link.run(
            Clear(
                target_system=info.system_id,
                target_component=info.component_id,
                mission_type=kind,
                timeouts=timeouts,
                vehicle=vehicle if vehicle is not None else str(info.system_id),
            )
        )

    try:
        clear(mission_type)
    except TransferRejected as exc:
        # ArduPilot has no protocol for MAV_MISSION_TYPE_ALL (get_prot_for_mission_type)
        # and answers UNSUPPORTED: clear the three lists one by one instead.
        if mission_type != MissionType.ALL or exc.result != MissionResult.UNSUPPORTED:
            raise
        for kind in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
            clear(kind)
    return info


def as_file_items(
    items: Sequence[MissionItem], target: VehicleInfo | AutopilotProfile
) -> list[MissionItem]:
    """Downloaded MISSION items as a ``.waypoints`` file holds them (line 0 home).

    Where the profile keeps home at seq 0 (ArduPilot) it is home already. Other
    autopilots have no home item, so one is made from the first global item's
    position (altitude 0, frame 0); a file needs a line 0 and the vehicle did
    not say where home is.
    """
    from mavproto.items import Command, Frame

    if resolve_profile(target).home_at_seq0:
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
    profile: AutopilotProfile | None = None,
) -> str | None:
    """Raise VerificationMismatch at the first item or field that differs on the wire.

    With ``profile`` each sent item is first turned into what that autopilot
    keeps (:meth:`AutopilotProfile.stored`); without, it must come back as sent.
    Items compare as MISSION_ITEM_INT carries them (int32 x/y, float32 params;
    see MissionItem.same_on_wire); seq and current are not compared. With
    ``skip_home`` item 0 is the vehicle's own home: compared in command, frame
    and params, not position. Returns a note when that home is not where line 0
    put it, else None.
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
    note = None
    for i, (a, b) in enumerate(zip(sent, got, strict=True)):
        want = profile.stored(a, MissionType(int(mission_type))) if profile else a
        if skip_home and i == 0:
            if (want.wire_x, want.wire_y) != (b.wire_x, b.wire_y) or not same_f32(want.z, b.z):
                note = (
                    f"home: the vehicle's seq 0 is its own home at {b.x:.7f}, {b.y:.7f}, "
                    f"{b.z:g} m (line 0 said {a.x:.7f}, {a.y:.7f}, {a.z:g} m)"
                )
            want = replace(want, x=b.x, y=b.y, z=b.z)
        if want.same_on_wire(b):
            continue
        name, kept_value, have = want.wire_difference(b) or ("nothing", None, None)
        original = getattr(a, name, kept_value)
        if name in ("command", "frame", "autocontinue", "mission_type"):
            original = int(original)
        kept = ""
        if profile is not None and original != kept_value:
            kept = f", {profile.label} keeps {kept_value}"
        raise VerificationMismatch(
            f"not verified: item {i} differs in {name} (sent {original}{kept}, "
            f"vehicle holds {have})",
            item=i,
            **where,
        )
    return note
