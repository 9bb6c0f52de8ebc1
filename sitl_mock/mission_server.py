"""The vehicle side of the MAVLink mission protocol, as a pure state machine.

:class:`MissionServer` never touches a socket or a clock. :meth:`MissionServer.handle`
takes one received message, who sent it and the current time, and returns the
messages to send back; :meth:`MissionServer.tick` takes the time alone and
returns the re-requests and give-ups that are due.

What an item becomes once stored, and which items are refused with which
result, is the autopilot profile's (:mod:`mavproto.profiles`, one rule for
both sides). How the protocol runs is the autopilot's own, read from its
source; every behaviour names the function it comes from:

- ArduPilot (``ardupilot-plane``, ``ardupilot-copter``):
  ``libraries/GCS_MAVLink/MissionItemProtocol.cpp`` (one protocol object per
  mission type, so MISSION, FENCE and RALLY uploads run independently),
  ``MissionItemProtocol_Waypoints.cpp``, ``MissionItemProtocol_Fence.cpp``
  and the ``GCS_MAVLINK::handle_mission_*`` dispatchers in ``GCS_Common.cpp``.
  It is strict: a duplicate or early item gets INVALID_SEQUENCE, an item with
  no upload running gets ERROR (also the last item resent after a lost ACK),
  a ground station's MISSION_ACK is ignored.
- PX4 (``px4``): ``src/modules/mavlink/mavlink_mission.cpp``
  (``MavlinkMissionManager``: one transfer at a time for all types, items
  written to the inactive storage and switched in when complete).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavproto.items import Command, Frame, MissionItem, MissionType
from mavproto.profiles import ARDUPILOT_PLANE, AutopilotProfile
from mavproto.results import MissionResult

Sender = tuple[int, int]  # (system id, component id) of the peer
Home = Callable[[], tuple[float, float, float]]  # the vehicle's home: lat, lon, alt AMSL

STORED_TYPES = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)
_DO_JUMP = 177  # MAV_CMD_DO_JUMP

_FENCE_AND_RALLY = frozenset(
    {
        Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        Command.NAV_FENCE_CIRCLE_INCLUSION,
        Command.NAV_FENCE_CIRCLE_EXCLUSION,
        Command.NAV_RALLY_POINT,
    }
)


@dataclass(frozen=True)
class ServerConfig:
    """Overrides of the profile's protocol (None: as the profile says) and fault injection."""

    capacity: int | None = None  # items per mission type; more gets NO_SPACE
    request_message: str | None = None  # "MISSION_REQUEST" or "MISSION_REQUEST_INT"
    nack: tuple[int, int] | None = None  # (MAV_MISSION_RESULT, item seq): fault injection


@dataclass(frozen=True)
class ServerEvent:
    """Something worth telling an operator: ``kind`` is a short tag, ``text`` a sentence."""

    kind: str  # received | cleared | cancelled | timeout | nack | denied | downloaded | ignored
    mission_type: int
    text: str
    count: int = 0


class MissionServer:
    """Vehicle-side mission protocol for MISSION, FENCE and RALLY, as ``profile``'s autopilot.

    ``handle`` and ``tick`` return pymavlink message objects, unpacked: the
    caller packs them (setting sequence numbers and signatures) and sends
    them to the peer. ``on_stored(mission_type)`` is called whenever a stored
    list changes. ``mission_running()`` says whether the vehicle is flying the
    mission (ArduPilot refuses to clear it then). ``home()`` is the vehicle's
    home, what ArduPilot hands back as seq 0 of an empty mission.
    """

    def __init__(
        self,
        profile: AutopilotProfile = ARDUPILOT_PLANE,
        config: ServerConfig | None = None,
        on_stored: Callable[[int], None] | None = None,
        *,
        mission_running: Callable[[], bool] | None = None,
        home: Home | None = None,
    ) -> None:
        self.profile = profile
        self.config = config or ServerConfig()
        self.on_stored = on_stored
        self.mission_running = mission_running or (lambda: False)
        self.home = home
        self.stores: dict[int, list[MissionItem]] = {int(t): [] for t in STORED_TYPES}
        self.events: list[ServerEvent] = []
        rules = _Px4Manager if profile.name == "px4" else _ArduPilotProtocols
        self._impl: _Rules = rules(self)

    # -- queries -----------------------------------------------------------

    @property
    def request_message(self) -> str:
        return self.config.request_message or self.profile.request_message

    def capacity(self, mission_type: int) -> int:
        if self.config.capacity is not None:
            return self.config.capacity
        return int(self.profile.capacity[MissionType(mission_type)])

    def items(self, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
        """The stored list of one type (a copy)."""
        return list(self.stores[int(mission_type)])

    def uploading(self, mission_type: int = MissionType.MISSION) -> bool:
        return self._impl.progress(int(mission_type)) is not None

    def upload_progress(self, mission_type: int = MissionType.MISSION) -> tuple[int, int] | None:
        """(items received, count) of the upload in progress, or None."""
        return self._impl.progress(int(mission_type))

    def reset(self) -> None:
        """Forget everything (a reboot): stored lists and transfers in progress."""
        self._impl = type(self._impl)(self)
        for t in STORED_TYPES:
            self.set_store(int(t), [])

    def drain_events(self) -> list[ServerEvent]:
        events, self.events = self.events, []
        return events

    # -- inputs -------------------------------------------------------------

    def handle(self, msg, sender: Sender, now: float) -> list:
        """Process one received message; return the messages to send back."""
        return self._impl.handle(msg, sender, now)

    def tick(self, now: float) -> list:
        """Re-request overdue items and give up stalled uploads."""
        return self._impl.tick(now)

    # -- shared by the rule sets -----------------------------------------------

    def set_store(self, mission_type: int, items: list[MissionItem]) -> None:
        changed = bool(self.stores[mission_type]) or bool(items)
        self.stores[mission_type] = list(items)
        if changed and self.on_stored is not None:
            self.on_stored(mission_type)

    def event(self, kind: str, mission_type: int, text: str, count: int = 0) -> None:
        self.events.append(ServerEvent(kind, mission_type, text, count))

    def item_result(self, item: MissionItem, mission_type: int) -> int:
        """What the autopilot answers to this item: ACCEPTED or its MISSION_ACK error."""
        nack = self.config.nack
        if nack is not None and item.seq == nack[1]:
            return nack[0]
        return int(self.profile.vehicle_result(item, MissionType(mission_type)))

    def stored(self, item: MissionItem, mission_type: int) -> MissionItem:
        return self.profile.stored(item, MissionType(mission_type))

    def request(self, sender: Sender, seq: int, mission_type: int):
        cls = (
            mavlink.MAVLink_mission_request_int_message
            if self.request_message == "MISSION_REQUEST_INT"
            else mavlink.MAVLink_mission_request_message
        )
        return cls(sender[0], sender[1], seq, mission_type)


class _Rules:
    """One autopilot's protocol rules; subclasses implement them."""

    def __init__(self, server: MissionServer) -> None:
        self.s = server

    def handle(self, msg, sender: Sender, now: float) -> list:  # pragma: no cover - abstract
        raise NotImplementedError

    def tick(self, now: float) -> list:  # pragma: no cover - abstract
        raise NotImplementedError

    def progress(self, mission_type: int) -> tuple[int, int] | None:  # pragma: no cover
        raise NotImplementedError


# -- ArduPilot ----------------------------------------------------------------------------


@dataclass
class _Receiving:
    """MissionItemProtocol's upload state for one mission type while ``receiving``."""

    mission_type: int
    dest: Sender  # dest_sysid, dest_compid
    request_i: int
    request_last: int
    timelast_receive: float
    timelast_request: float
    # MissionItemProtocol_Fence keeps the new items apart (_new_items) until complete();
    # None once free_upload_resources() has run.
    new_items: list[MissionItem | None] | None = field(default=None)

    @property
    def count(self) -> int:
        return self.request_last + 1


class _ArduPilotProtocols(_Rules):
    """ArduPilot: GCS_MAVLINK::handle_mission_* and one MissionItemProtocol per type."""

    def __init__(self, server: MissionServer) -> None:
        super().__init__(server)
        self.receiving: dict[int, _Receiving] = {}

    def progress(self, mission_type: int) -> tuple[int, int] | None:
        up = self.receiving.get(mission_type)
        return None if up is None else (up.request_i, up.count)

    def handle(self, msg, sender: Sender, now: float) -> list:
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            return self._count(msg, sender, now)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._item(msg, sender, now)
        if kind == "MISSION_REQUEST_LIST":
            return self._request_list(msg, sender)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._request(msg, sender)
        if kind == "MISSION_CLEAR_ALL":
            return self._clear_all(msg, sender)
        # MISSION_ACK: GCS_MAVLINK::handle_common_mission_message "not used": a ground
        # station's cancel does not end an upload; update() times it out after 8 s.
        return []

    def tick(self, now: float) -> list:
        """MissionItemProtocol::update()."""
        out = []
        for mission_type, up in list(self.receiving.items()):
            if now - up.timelast_receive > self.s.profile.upload_timeout_s:
                # timeout(): "Mission upload timeout", OPERATION_CANCELLED to dest.
                del self.receiving[mission_type]
                out.append(_ack(up.dest, MissionResult.OPERATION_CANCELLED, mission_type))
                self.s.event(
                    "timeout",
                    mission_type,
                    f"{_name(mission_type)} upload timeout after "
                    f"{self.s.profile.upload_timeout_s:g} s waiting for item {up.request_i} "
                    f"of {up.count}",
                )
            elif now - up.timelast_request > self.s.profile.resend_interval_s:
                # "resend request if we haven't gotten one" (1000 ms + stream slowdown)
                up.timelast_request = now
                out.append(self.s.request(up.dest, up.request_i, mission_type))
        return out

    def _count(self, msg, sender: Sender, now: float) -> list:
        """GCS_MAVLINK::handle_mission_count -> MissionItemProtocol::handle_mission_count."""
        mission_type = msg.mission_type
        if mission_type not in STORED_TYPES:
            return [
                _ack(sender, MissionResult.UNSUPPORTED, mission_type)
            ]  # get_prot_for_mission_type null
        up = self.receiving.get(mission_type)
        if up is not None:
            if up.dest != sender:
                self.s.event(
                    "denied",
                    mission_type,
                    f"{_name(mission_type)} upload from {sender[0]}/{sender[1]} denied: "
                    f"{up.dest[0]}/{up.dest[1]} is uploading",
                )
                return [_ack(sender, MissionResult.DENIED, mission_type)]
            # the same uploader may restart: free_upload_resources() (the fence buffer)
            up.new_items = None
        if msg.count > self.s.capacity(mission_type):
            # NO_SPACE leaves ``receiving`` as it was (a restarting uploader's upload
            # carries on, without its fence buffer).
            self.s.event(
                "nack",
                mission_type,
                f"{_name(mission_type)} upload of {msg.count} items refused: only "
                f"{self.s.capacity(mission_type)} supported (MAV_MISSION_NO_SPACE)",
            )
            return [_ack(sender, MissionResult.NO_SPACE, mission_type)]
        if mission_type != MissionType.FENCE:
            # MissionItemProtocol_Waypoints::truncate (and Rally): the stored list is cut
            # to the new length at once; items are then replaced one by one.
            store = self.s.stores[mission_type]
            if len(store) > msg.count:
                self.s.set_store(mission_type, store[: msg.count])
        if msg.count == 0:
            self.receiving.pop(mission_type, None)
            return self._complete(mission_type, sender, [])
        self.receiving[mission_type] = _Receiving(
            mission_type,
            sender,
            request_i=0,
            request_last=msg.count - 1,
            timelast_receive=now,
            timelast_request=now,
            new_items=[None] * msg.count if mission_type == MissionType.FENCE else None,
        )
        return [self.s.request(sender, 0, mission_type)]  # init_send_requests

    def _item(self, msg, sender: Sender, now: float) -> list:
        """GCS_MAVLINK::handle_mission_item -> MissionItemProtocol::handle_mission_item."""
        item = MissionItem.from_message(msg)
        mission_type = item.mission_type
        if mission_type == MissionType.MISSION and item.current in (2, 3):
            # guided (2) / change-alt (3) requests: not in GUIDED, handle_guided_request
            # fails; a change of altitude is accepted.
            return [
                _ack(
                    sender,
                    MissionResult.ERROR if item.current == 2 else MissionResult.ACCEPTED,
                    mission_type,
                )
            ]
        if mission_type not in STORED_TYPES:
            return [_ack(sender, MissionResult.UNSUPPORTED, mission_type)]
        up = self.receiving.get(mission_type)
        if up is None:
            # "if (!prot->receiving)": also the last item resent after its ACK was lost
            return [_ack(sender, MissionResult.ERROR, mission_type)]
        if item.seq != up.request_i:
            # "check if this is the requested waypoint": INVALID_SEQUENCE, upload goes on
            return [_ack(sender, MissionResult.INVALID_SEQUENCE, mission_type)]
        if sender != up.dest:
            return [_ack(sender, MissionResult.DENIED, mission_type)]
        result = self._store_item(up, item)
        if result != MissionResult.ACCEPTED:
            del self.receiving[mission_type]
            self.s.event(
                "nack",
                mission_type,
                f"{_name(mission_type)} item {item.seq} (command {item.command}) rejected "
                f"with {MissionResult.describe(result)}",
            )
            return [_ack(sender, result, mission_type)]
        up.timelast_receive = now
        up.request_i += 1
        if up.request_i > up.request_last:
            del self.receiving[mission_type]
            items = up.new_items if mission_type == MissionType.FENCE else None
            return self._complete(mission_type, sender, items)
        up.timelast_request = now  # queued_request_send
        return [self.s.request(up.dest, up.request_i, mission_type)]

    def _store_item(self, up: _Receiving, item: MissionItem) -> int:
        """replace_item / append_item of the type's MissionItemProtocol."""
        mission_type = up.mission_type
        if mission_type == MissionType.FENCE and up.new_items is None:
            return (
                MissionResult.ERROR
            )  # MissionItemProtocol_Fence::replace_item: _new_items == nullptr
        result = self.s.item_result(item, mission_type)
        if result != MissionResult.ACCEPTED:
            return result
        if mission_type == MissionType.MISSION and item.command == _DO_JUMP:
            # MissionItemProtocol_Waypoints::append_item/replace_item: "sanity check for
            # DO_JUMP command": a target beyond the upload, or 0 (home), is an ERROR
            target = int(item.param1)
            store_len = len(self.s.stores[mission_type])
            if (target >= store_len and target > up.request_last) or target == 0:
                return MissionResult.ERROR
        stored = self.s.stored(item, mission_type)
        if mission_type == MissionType.FENCE:
            up.new_items[item.seq] = stored
            return MissionResult.ACCEPTED
        store = self.s.stores[mission_type]  # changed in place: no copy per item
        if item.seq < len(store):
            store[item.seq] = stored  # replace_cmd
        elif item.seq == len(store):
            store.append(stored)  # add_cmd
        else:
            return MissionResult.ERROR  # "beyond the end of the command list"
        if self.s.on_stored is not None:
            self.s.on_stored(mission_type)
        return MissionResult.ACCEPTED

    def _complete(self, mission_type: int, sender: Sender, fence: list | None) -> list:
        """transfer_is_complete(): complete() answers the final ACK."""
        if mission_type == MissionType.FENCE:
            items = [it for it in (fence or []) if it is not None]
            # MissionItemProtocol_Fence::complete -> write_fence: only a whole, valid
            # fence is written; otherwise the old one stays and the answer is ERROR.
            problem = self.s.profile.sequence_refusal(items, MissionType.FENCE)
            if problem is not None:
                self.s.event("nack", mission_type, f"fence not written: {problem}")
                return [_ack(sender, MissionResult.ERROR, mission_type)]
            self.s.set_store(mission_type, items)
        count = len(self.s.stores[mission_type])
        if count == 0:
            self.s.event("cleared", mission_type, f"{_name(mission_type)} cleared (count 0)")
        else:
            self.s.event(
                "received", mission_type, f"{_name(mission_type)} received: {count} items", count
            )
        return [_ack(sender, MissionResult.ACCEPTED, mission_type)]

    def _request_list(self, msg, sender: Sender) -> list:
        """MissionItemProtocol::handle_mission_request_list."""
        mission_type = msg.mission_type
        if mission_type not in STORED_TYPES:
            return [_ack(sender, MissionResult.UNSUPPORTED, mission_type)]
        if mission_type in self.receiving:
            return [
                _ack(sender, MissionResult.DENIED, mission_type)
            ]  # "someone is uploading a mission"
        count = len(self.s.stores[mission_type])
        return [mavlink.MAVLink_mission_count_message(sender[0], sender[1], count, mission_type)]

    def _request(self, msg, sender: Sender) -> list:
        """MissionItemProtocol::handle_mission_request(_int) and the type's get_item."""
        mission_type = msg.mission_type
        if mission_type not in STORED_TYPES:
            return []  # GCS_MAVLINK::handle_mission_request_int: no protocol, no answer
        if mission_type in self.receiving:
            return [_ack(sender, MissionResult.DENIED, mission_type)]
        store = self.s.stores[mission_type]
        item: MissionItem | None = None
        if mission_type == MissionType.MISSION and msg.seq == 0 and self.s.home is not None:
            # MissionItemProtocol_Waypoints::get_item "always allow HOME to be read", and
            # AP_Mission::read_cmd_from_storage(0) is the AHRS home whatever seq 0 was sent.
            lat, lon, alt = self.s.home()
            item = MissionItem(seq=0, command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL)
            item = replace(item, x=lat, y=lon, z=round(alt * 100) / 100)
        elif 0 <= msg.seq < len(store):
            item = replace(store[msg.seq], seq=msg.seq)
        if item is None:
            if mission_type == MissionType.MISSION:
                # "try to educate the GCS on the actual size of the mission"
                count = mavlink.MAVLink_mission_count_message(
                    sender[0], sender[1], len(store), mission_type
                )
                return [count, _ack(sender, MissionResult.ERROR, mission_type)]
            return [
                _ack(sender, MissionResult.INVALID_SEQUENCE, mission_type)
            ]  # Fence/Rally get_item
        return [_item_message(item, sender, as_int=msg.get_type() == "MISSION_REQUEST_INT")]

    def _clear_all(self, msg, sender: Sender) -> list:
        """GCS_MAVLINK::handle_mission_clear_all, MissionItemProtocol::handle_mission_clear_all."""
        mission_type = msg.mission_type
        if mission_type not in STORED_TYPES:
            # get_prot_for_mission_type: MAV_MISSION_TYPE_ALL has no protocol either
            return [_ack(sender, MissionResult.UNSUPPORTED, mission_type)]
        if mission_type in self.receiving:
            return [_ack(sender, MissionResult.ERROR, mission_type)]  # "success && !receiving"
        if mission_type == MissionType.MISSION and self.s.mission_running():
            # AP_Mission::clear: "do not allow clearing the mission while it is running"
            return [_ack(sender, MissionResult.ERROR, mission_type)]
        self.s.set_store(mission_type, [])
        self.s.event("cleared", mission_type, f"{_name(mission_type)} cleared")
        return [_ack(sender, MissionResult.ACCEPTED, mission_type)]


# -- PX4 --------------------------------------------------------------------------------

_IDLE, _SENDLIST, _GETLIST = "idle", "sendlist", "getlist"  # MAVLINK_WPM_STATES


class _Px4Manager(_Rules):
    """PX4's MavlinkMissionManager (mavlink_mission.cpp): one transfer at a time."""

    def __init__(self, server: MissionServer) -> None:
        super().__init__(server)
        self.state = _IDLE
        self.mission_type = int(MissionType.MISSION)
        self.partner: Sender = (0, 0)
        self.transfer_seq = 0
        self.transfer_count = 0
        # hrt times; None for PX4's 0 ("not set")
        self.time_last_recv: float | None = None
        self.time_last_sent: float | None = None
        self.in_progress = False  # _transfer_in_progress
        self.buffer: list[MissionItem] = []  # the inactive dataman storage

    def progress(self, mission_type: int) -> tuple[int, int] | None:
        if self.state == _GETLIST and self.mission_type == mission_type:
            return (self.transfer_seq, self.transfer_count)
        return None

    def _idle(self) -> None:
        """switch_to_idle_state()."""
        self.state = _IDLE

    def handle(self, msg, sender: Sender, now: float) -> list:
        """MavlinkMissionManager::handle_message."""
        kind = msg.get_type()
        if kind == "MISSION_ACK":
            return self._ack(msg, sender, now)
        if kind == "MISSION_REQUEST_LIST":
            return self._request_list(msg, sender, now)
        if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            return self._request(msg, sender, now)
        if kind == "MISSION_COUNT":
            return self._count(msg, sender, now)
        if kind in ("MISSION_ITEM", "MISSION_ITEM_INT"):
            return self._item(msg, sender, now)
        if kind == "MISSION_CLEAR_ALL":
            return self._clear_all(msg, sender, now)
        return []

    def tick(self, now: float) -> list:
        """MavlinkMissionManager::send(): "check for timed-out operations"."""
        if (
            self.state == _GETLIST
            and self.time_last_sent is not None
            and now - self.time_last_sent > self.s.profile.resend_interval_s
        ):
            return [self._send_request(now)]
        if (
            self.state != _IDLE
            and self.time_last_recv is not None
            and now - self.time_last_recv > self.s.profile.upload_timeout_s
        ):
            # "Operation timeout, aborting transfer": no MISSION_ACK is sent
            self.s.event(
                "timeout",
                self.mission_type,
                f"{_name(self.mission_type)} transfer timeout after "
                f"{self.s.profile.upload_timeout_s:g} s (item {self.transfer_seq} of "
                f"{self.transfer_count})",
            )
            self._idle()
            self.in_progress = False
        elif self.state == _IDLE:
            self.time_last_sent = self.time_last_recv = None
        return []

    def _send_request(self, now: float):
        self.time_last_sent = now
        return self.s.request(self.partner, self.transfer_seq, self.mission_type)

    def _count(self, msg, sender: Sender, now: float) -> list:
        """handle_mission_count."""
        if self.state == _IDLE:
            self.time_last_recv = now
            if self.in_progress:
                return [_ack(sender, MissionResult.ERROR, msg.mission_type)]
            self.in_progress = True
            self.partner = sender
            self.mission_type = msg.mission_type
            if msg.mission_type not in STORED_TYPES:
                self.in_progress = False
                return [_ack(sender, MissionResult.INVALID, msg.mission_type)]
            if msg.count > self.s.capacity(msg.mission_type):
                self.in_progress = False
                return [_ack(sender, MissionResult.NO_SPACE, msg.mission_type)]
            if msg.count == 0:
                self.s.set_store(msg.mission_type, [])
                self.s.event("cleared", msg.mission_type, f"{_name(msg.mission_type)} cleared")
                self.in_progress = False
                return [_ack(sender, MissionResult.ACCEPTED, msg.mission_type)]
            self.state = _GETLIST
            self.transfer_seq = 0
            self.transfer_count = msg.count
            self.buffer = []
        elif self.state == _GETLIST:
            self.time_last_recv = now
            if sender != self.partner:
                return [_ack(sender, MissionResult.ERROR, msg.mission_type)]  # "another partner"
            if self.transfer_seq != 0:
                # "busy, already receiving seq": ERROR, and the upload stays open
                return [_ack(self.partner, MissionResult.ERROR, self.mission_type)]
            # "looks like our MISSION_REQUEST was lost, try again"
        else:
            return [
                _ack(sender, MissionResult.ERROR, msg.mission_type)
            ]  # "IGN MISSION_COUNT: Busy"
        return [self._send_request(now)]

    def _item(self, msg, sender: Sender, now: float) -> list:
        """handle_mission_item_both."""
        if sender != self.partner:
            return []  # "REJ. MIS ITEM: partner id mismatch" (statustext only)
        item = MissionItem.from_message(msg)
        if item.mission_type != self.mission_type:
            return [_ack(self.partner, MissionResult.ERROR, self.mission_type)]
        if self.state == _IDLE:
            if self.transfer_seq == item.seq + 1:
                # "Assume this is a duplicate ... the GCS did not receive the last ack"
                return [_ack(self.partner, MissionResult.ACCEPTED, self.mission_type)]
            return [_ack(self.partner, MissionResult.ERROR, self.mission_type)]  # "No transfer"
        if self.state != _GETLIST:
            return [
                _ack(self.partner, MissionResult.ERROR, self.mission_type)
            ]  # "IGN MISSION_ITEM: Busy"
        self.time_last_recv = now
        if item.seq != self.transfer_seq:
            return []  # "Item sequence not expected, ignore item"
        mission_type = self.mission_type
        result = self.s.item_result(item, mission_type)
        if result == MissionResult.ACCEPTED:
            if mission_type == MissionType.MISSION and item.command in _FENCE_AND_RALLY:
                result = MissionResult.ERROR  # "check that we don't get a wrong item"
            elif (
                mission_type == MissionType.FENCE
                and item.command
                in (
                    Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                    Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                )
                and int(item.param1) < 3
            ):
                result = MissionResult.ERROR  # "Fence: too few vertices"
        if result != MissionResult.ACCEPTED:
            self._idle()
            self.in_progress = False
            self.s.event(
                "nack",
                mission_type,
                f"{_name(mission_type)} item {item.seq} (command {item.command}) rejected "
                f"with {MissionResult.describe(result)}",
            )
            return [_ack(self.partner, result, mission_type)]
        self.buffer.append(self.s.stored(item, mission_type))
        self.transfer_seq = item.seq + 1
        if self.transfer_seq < self.transfer_count:
            return [self._send_request(now)]
        # "got all new mission items successfully": the new storage becomes the active one
        self.s.set_store(mission_type, self.buffer)
        self._idle()
        self.in_progress = False
        self.s.event(
            "received",
            mission_type,
            f"{_name(mission_type)} received: {self.transfer_count} items",
            self.transfer_count,
        )
        return [_ack(self.partner, MissionResult.ACCEPTED, mission_type)]

    def _ack(self, msg, sender: Sender, now: float) -> list:
        """handle_mission_ack."""
        if sender != self.partner:
            return []
        if self.state == _SENDLIST and msg.mission_type == self.mission_type:
            self.time_last_recv = now
            if msg.type == MissionResult.ACCEPTED:
                count = len(self.s.stores[self.mission_type])
                self.s.event(
                    "downloaded", self.mission_type, f"{_name(self.mission_type)} downloaded", count
                )
            self._idle()
        elif self.state == _GETLIST:
            if msg.type == MissionResult.UNSUPPORTED:
                return [self._send_request(now)]  # int/float mode toggled, asked again
            if msg.type == MissionResult.OPERATION_CANCELLED:
                self._idle()
                self.in_progress = False
                self.s.event(
                    "cancelled",
                    self.mission_type,
                    f"{_name(self.mission_type)} upload cancelled by the ground station at "
                    f"item {self.transfer_seq} of {self.transfer_count}",
                )
        return []

    def _request_list(self, msg, sender: Sender, now: float) -> list:
        """handle_mission_request_list."""
        if self.transfer_seq == len(self.s.stores.get(self.mission_type, [])):
            self._idle()  # "we can proceed even if MISSION_ACK was never received"
        if self.state == _IDLE or (
            self.state == _SENDLIST
            and self.mission_type == msg.mission_type
            and sender == self.partner
        ):
            if msg.mission_type not in STORED_TYPES:
                return []
            self.time_last_recv = now
            self.state = _SENDLIST
            self.mission_type = msg.mission_type
            self.transfer_seq = 0
            self.transfer_count = len(self.s.stores[self.mission_type])
            self.partner = sender
            return [
                mavlink.MAVLink_mission_count_message(
                    sender[0], sender[1], self.transfer_count, self.mission_type
                )
            ]
        return []  # "Mission download request ignored, already active"

    def _request(self, msg, sender: Sender, now: float) -> list:
        """handle_mission_request_both."""
        if sender != self.partner or self.state != _SENDLIST:
            return []  # partner mismatch, no transfer (ignored), or busy uploading
        if msg.mission_type != self.mission_type:
            return []  # "Unexpected mission type"
        self.time_last_recv = now
        if msg.seq == self.transfer_seq and self.transfer_seq < self.transfer_count:
            self.transfer_seq += 1
        elif msg.seq != self.transfer_seq - 1:
            self._idle()  # "Req. WP was unexpected"
            return [_ack(self.partner, MissionResult.ERROR, self.mission_type)]
        store = self.s.stores[self.mission_type]
        if msg.seq >= len(store):
            self._idle()
            return [_ack(self.partner, MissionResult.ERROR, self.mission_type)]
        item = replace(store[msg.seq], seq=msg.seq)
        return [_item_message(item, sender, as_int=msg.get_type() == "MISSION_REQUEST_INT")]

    def _clear_all(self, msg, sender: Sender, now: float) -> list:
        """handle_mission_clear_all: only when idle, otherwise ignored ("Busy")."""
        if self.state != _IDLE:
            return []
        self.time_last_recv = now
        mission_type = msg.mission_type
        types = STORED_TYPES if mission_type == MissionType.ALL else (mission_type,)
        if any(t not in STORED_TYPES for t in types):
            return [_ack(sender, MissionResult.ERROR, mission_type)]
        for t in types:
            self.s.set_store(int(t), [])
        self.s.event("cleared", mission_type, f"{_name(mission_type)} cleared")
        return [_ack(sender, MissionResult.ACCEPTED, mission_type)]


# -- helpers -------------------------------------------------------------------------------


def _ack(sender: Sender, result: int, mission_type: int):
    return mavlink.MAVLink_mission_ack_message(sender[0], sender[1], result, mission_type)


def _item_message(item: MissionItem, sender: Sender, *, as_int: bool):
    if as_int:
        cls, x, y = mavlink.MAVLink_mission_item_int_message, item.wire_x, item.wire_y
    else:
        cls, x, y = mavlink.MAVLink_mission_item_message, item.x, item.y
    return cls(
        sender[0],
        sender[1],
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        x,
        y,
        item.z,
        item.mission_type,
    )


def _name(mission_type: int) -> str:
    try:
        return MissionType(mission_type).name.lower()
    except ValueError:
        return f"mission type {mission_type}"


__all__ = [
    "STORED_TYPES",
    "MissionServer",
    "ServerConfig",
    "ServerEvent",
]
