"""The vehicle side of the MAVLink mission protocol, as a pure state machine.

:class:`MissionServer` never touches a socket or a clock. :meth:`MissionServer.handle`
takes one received message, who sent it and the current time, and returns the
messages to send back; :meth:`MissionServer.tick` takes the time alone and
returns the re-requests and give-ups that are due. It is the mirror image of
the ground-station transfer engine in ``groundstation.protocol``.

MISSION, FENCE and RALLY are stored independently, each with its own upload
in progress. The behaviours are ArduPilot's (``libraries/GCS_MAVLink/
MissionItemProtocol.cpp``), see PEERS.md:

- the stored list of a type is dropped as soon as a MISSION_COUNT for it
  arrives (uploads are not atomic);
- the expected item is re-requested about every second while it does not
  come, and the upload is given up after 8 s without a new item, with
  MISSION_ACK(OPERATION_CANCELLED);
- a second uploader (another system/component id) gets DENIED while an
  upload is in progress, and so does a download of a type being uploaded;
- a count above the capacity gets NO_SPACE;
- an item ahead of the expected one is dropped and the expected one
  requested again; an old item (a duplicate) is ignored;
- a download request beyond the stored count gets the real count and
  MISSION_ACK(INVALID_SEQUENCE).

Two things a mature autopilot does that the protocol leaves open are done
here too: a ground station's MISSION_ACK(OPERATION_CANCELLED, or any error)
during an upload ends it at once, and the last item sent again after the
final ACK (the ACK was lost) is answered with the ACK again.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavproto.items import Command, MissionItem, MissionType

Sender = tuple[int, int]  # (system id, component id) of the peer

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
ERROR = mavlink.MAV_MISSION_ERROR
UNSUPPORTED = mavlink.MAV_MISSION_UNSUPPORTED
NO_SPACE = mavlink.MAV_MISSION_NO_SPACE
INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE
DENIED = mavlink.MAV_MISSION_DENIED
OPERATION_CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED

STORED_TYPES = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)

# Commands each non-mission type may hold (ArduPilot answers UNSUPPORTED otherwise).
_FENCE_COMMANDS = frozenset(
    {
        Command.NAV_FENCE_RETURN_POINT,
        Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        Command.NAV_FENCE_CIRCLE_INCLUSION,
        Command.NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
_RALLY_COMMANDS = frozenset({Command.NAV_RALLY_POINT})


@dataclass(frozen=True)
class ServerConfig:
    """How the vehicle's mission server behaves."""

    capacity: int = 20000  # items per mission type; more gets NO_SPACE
    legacy_requests: bool = False  # request items with MISSION_REQUEST, not _INT
    retry_interval: float = 1.0  # s without the expected item before re-requesting it
    give_up_after: float = 8.0  # s without any new item before OPERATION_CANCELLED
    nack: tuple[int, int] | None = None  # (MAV_MISSION_RESULT, item seq): fault injection


@dataclass(frozen=True)
class ServerEvent:
    """Something worth telling an operator: ``kind`` is a short tag, ``text`` a sentence."""

    kind: str  # received | cleared | cancelled | timeout | nack | denied | downloaded
    mission_type: int
    text: str
    count: int = 0


@dataclass
class _Upload:
    mission_type: int
    count: int
    sender: Sender
    last_receive: float
    last_request: float
    items: list[MissionItem] = field(default_factory=list)

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass(frozen=True)
class _Finished:
    """The last upload of a type that ended ACCEPTED, to re-ACK a repeated last item."""

    sender: Sender
    last_seq: int
    at: float


class MissionServer:
    """Vehicle-side mission protocol for MISSION, FENCE and RALLY.

    ``handle`` and ``tick`` return pymavlink message objects, unpacked: the
    caller packs them (setting sequence numbers and signatures) and sends
    them to the peer. ``on_stored(mission_type)`` is called whenever a stored
    list changes (upload finished, upload started and old list dropped, clear).
    """

    def __init__(
        self,
        config: ServerConfig | None = None,
        on_stored: Callable[[int], None] | None = None,
    ) -> None:
        self.config = config or ServerConfig()
        self.on_stored = on_stored
        self.stores: dict[int, list[MissionItem]] = {t: [] for t in STORED_TYPES}
        self.events: list[ServerEvent] = []
        self._uploads: dict[int, _Upload] = {}
        self._finished: dict[int, _Finished] = {}

    # -- queries -----------------------------------------------------------

    def items(self, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
        """The stored list of one type (a copy)."""
        return list(self.stores[mission_type])

    def uploading(self, mission_type: int = MissionType.MISSION) -> bool:
        return mission_type in self._uploads

    def upload_progress(self, mission_type: int = MissionType.MISSION) -> tuple[int, int] | None:
        """(items received, count) of the upload in progress, or None."""
        up = self._uploads.get(mission_type)
        return None if up is None else (up.next_seq, up.count)

    def reset(self) -> None:
        """Forget everything (a reboot): stored lists and uploads in progress."""
        self._uploads.clear()
        self._finished.clear()
        for t in STORED_TYPES:
            self._set_store(t, [])

    def drain_events(self) -> list[ServerEvent]:
        events, self.events = self.events, []
        return events

    # -- inputs -------------------------------------------------------------

    def handle(self, msg, sender: Sender, now: float) -> list:
        """Process one received message; return the messages to send back."""
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return []
        return handler(self, msg, sender, now)

    def tick(self, now: float) -> list:
        """Re-request overdue items and give up stalled uploads."""
        out = []
        for mission_type, up in list(self._uploads.items()):
            if now - up.last_receive > self.config.give_up_after:
                del self._uploads[mission_type]
                out.append(_ack(up.sender, OPERATION_CANCELLED, mission_type))
                self._event(
                    "timeout",
                    mission_type,
                    f"{_name(mission_type)} upload given up after "
                    f"{self.config.give_up_after:g} s waiting for item {up.next_seq} "
                    f"of {up.count}",
                )
            elif now - up.last_request >= self.config.retry_interval:
                up.last_request = now
                out.append(self._request(up))
        return out

    # -- handlers -------------------------------------------------------------

    def _on_count(self, msg, sender: Sender, now: float) -> list:
        mission_type = msg.mission_type
        if mission_type not in STORED_TYPES:
            return [_ack(sender, UNSUPPORTED, mission_type)]
        up = self._uploads.get(mission_type)
        if up is not None and up.sender != sender:
            self._event(
                "denied",
                mission_type,
                f"{_name(mission_type)} upload from {sender[0]}/{sender[1]} denied: "
                f"{up.sender[0]}/{up.sender[1]} is uploading",
            )
            return [_ack(sender, DENIED, mission_type)]
        # The same uploader starting again restarts its transfer (ArduPilot does too).
        self._uploads.pop(mission_type, None)
        self._finished.pop(mission_type, None)
        if msg.count > self.config.capacity:
            return [_ack(sender, NO_SPACE, mission_type)]
        self._set_store(mission_type, [])
        if msg.count == 0:
            self._event("cleared", mission_type, f"{_name(mission_type)} cleared (count 0)")
            return [_ack(sender, ACCEPTED, mission_type)]
        up = _Upload(mission_type, msg.count, sender, last_receive=now, last_request=now)
        self._uploads[mission_type] = up
        return [self._request(up)]

    def _on_item(self, msg, sender: Sender, now: float) -> list:
        item = MissionItem.from_message(msg)
        mission_type = item.mission_type
        up = self._uploads.get(mission_type)
        if up is None:
            return self._on_item_without_upload(item, sender, now)
        if up.sender != sender:
            return [_ack(sender, DENIED, mission_type)]
        if item.seq < up.next_seq:
            return []  # a duplicate of an item already stored: the request stands
        if item.seq > up.next_seq:
            # Out of sequence: drop it and ask for the one we need.
            up.last_request = now
            return [self._request(up)]
        nack = self.config.nack
        if nack is not None and item.seq == nack[1]:
            del self._uploads[mission_type]
            self._event(
                "nack",
                mission_type,
                f"{_name(mission_type)} upload rejected at item {item.seq} with {_result(nack[0])} "
                "(injected fault)",
            )
            return [_ack(sender, nack[0], mission_type)]
        result = _check_item(item)
        if result != ACCEPTED:
            del self._uploads[mission_type]
            self._event(
                "nack",
                mission_type,
                f"{_name(mission_type)} item {item.seq} (command {item.command}) "
                f"rejected with {_result(result)}",
            )
            return [_ack(sender, result, mission_type)]
        up.items.append(item)
        up.last_receive = now
        if up.next_seq < up.count:
            up.last_request = now
            return [self._request(up)]
        del self._uploads[mission_type]
        self._finished[mission_type] = _Finished(sender, item.seq, now)
        self._set_store(mission_type, up.items)
        self._event(
            "received",
            mission_type,
            f"{_name(mission_type)} received: {up.count} items",
            count=up.count,
        )
        return [_ack(sender, ACCEPTED, mission_type)]

    def _on_item_without_upload(self, item: MissionItem, sender: Sender, now: float) -> list:
        done = self._finished.get(item.mission_type)
        if (
            done is not None
            and done.sender == sender
            and done.last_seq == item.seq
            and now - done.at <= self.config.give_up_after
        ):
            # Our final ACK was lost and the uploader sent the last item again.
            return [_ack(sender, ACCEPTED, item.mission_type)]
        for other_type, up in self._uploads.items():
            if up.sender == sender:
                # An item of another type in the middle of this sender's upload.
                del self._uploads[other_type]
                self._event(
                    "nack",
                    other_type,
                    f"{_name(other_type)} upload aborted: item {item.seq} has mission "
                    f"type {item.mission_type}",
                )
                return [_ack(sender, ERROR, other_type)]
        return []

    def _on_request_list(self, msg, sender: Sender, now: float) -> list:
        mission_type = msg.mission_type
        if mission_type not in STORED_TYPES:
            return [_ack(sender, UNSUPPORTED, mission_type)]
        if mission_type in self._uploads:
            return [_ack(sender, DENIED, mission_type)]
        count = len(self.stores[mission_type])
        return [mavlink.MAVLink_mission_count_message(sender[0], sender[1], count, mission_type)]

    def _on_request(self, msg, sender: Sender, now: float) -> list:
        mission_type = msg.mission_type
        if mission_type not in STORED_TYPES:
            return [_ack(sender, UNSUPPORTED, mission_type)]
        if mission_type in self._uploads:
            return [_ack(sender, DENIED, mission_type)]
        store = self.stores[mission_type]
        if not 0 <= msg.seq < len(store):
            # ArduPilot tells the GCS the real size before refusing.
            count = mavlink.MAVLink_mission_count_message(
                sender[0], sender[1], len(store), mission_type
            )
            return [count, _ack(sender, INVALID_SEQUENCE, mission_type)]
        item = store[msg.seq]
        if msg.get_type() == "MISSION_REQUEST":
            return [_item_message(item, sender, as_int=False)]
        return [_item_message(item, sender, as_int=True)]

    def _on_clear(self, msg, sender: Sender, now: float) -> list:
        mission_type = msg.mission_type
        types = STORED_TYPES if mission_type == MissionType.ALL else (mission_type,)
        if any(t not in STORED_TYPES for t in types):
            return [_ack(sender, UNSUPPORTED, mission_type)]
        if any(t in self._uploads and self._uploads[t].sender != sender for t in types):
            return [_ack(sender, DENIED, mission_type)]
        for t in types:
            self._uploads.pop(t, None)
            self._finished.pop(t, None)
            self._set_store(t, [])
        self._event("cleared", mission_type, f"{_name(mission_type)} cleared")
        return [_ack(sender, ACCEPTED, mission_type)]

    def _on_ack(self, msg, sender: Sender, now: float) -> list:
        mission_type = msg.mission_type
        up = self._uploads.get(mission_type)
        if up is not None and up.sender == sender and msg.type != ACCEPTED:
            del self._uploads[mission_type]
            self._event(
                "cancelled",
                mission_type,
                f"{_name(mission_type)} upload cancelled by the ground station at item "
                f"{up.next_seq} of {up.count} ({_result(msg.type)})",
            )
        elif up is None and msg.type == ACCEPTED and mission_type in STORED_TYPES:
            count = len(self.stores[mission_type])
            self._event(
                "downloaded",
                mission_type,
                f"{_name(mission_type)} downloaded: {count} items",
                count=count,
            )
        return []

    _handlers: ClassVar[dict[str, Callable]] = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_REQUEST": _on_request,
        "MISSION_CLEAR_ALL": _on_clear,
        "MISSION_ACK": _on_ack,
    }

    # -- helpers -------------------------------------------------------------

    def _request(self, up: _Upload):
        cls = (
            mavlink.MAVLink_mission_request_message
            if self.config.legacy_requests
            else mavlink.MAVLink_mission_request_int_message
        )
        return cls(up.sender[0], up.sender[1], up.next_seq, up.mission_type)

    def _set_store(self, mission_type: int, items: list[MissionItem]) -> None:
        changed = bool(self.stores[mission_type]) or bool(items)
        self.stores[mission_type] = list(items)
        if changed and self.on_stored is not None:
            self.on_stored(mission_type)

    def _event(self, kind: str, mission_type: int, text: str, count: int = 0) -> None:
        self.events.append(ServerEvent(kind, mission_type, text, count))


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


def _check_item(item: MissionItem) -> int:
    """ACCEPTED, or the MAV_MISSION_RESULT ArduPilot would give this item."""
    if item.mission_type == MissionType.FENCE and item.command not in _FENCE_COMMANDS:
        return UNSUPPORTED
    if item.mission_type == MissionType.RALLY and item.command not in _RALLY_COMMANDS:
        return UNSUPPORTED
    if item.mission_type == MissionType.MISSION and item.command in _FENCE_COMMANDS:
        return UNSUPPORTED
    return ACCEPTED


def _name(mission_type: int) -> str:
    try:
        return MissionType(mission_type).name.lower()
    except ValueError:
        return f"mission type {mission_type}"


def _result(code: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT {code}"
