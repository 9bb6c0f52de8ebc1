"""The MAVLink mission protocol, ground-station side, as pure state machines.

Like h11, nothing here touches a socket or sleeps. A transfer is fed the
messages received from the vehicle (pymavlink message objects) and the current
time, and hands back the messages to send (pymavlink message objects, not yet
packed). Timeouts are driven by :meth:`Transfer.poll`. Progress is
``(done, total)``; at the end :attr:`Transfer.result` holds the outcome or
:attr:`Transfer.error` a specific :class:`~groundstation.protocol.results.TransferError`.

Upload (mavlink.io "Mission Protocol")::

    GCS MISSION_COUNT(n) -> vehicle MISSION_REQUEST_INT(0) -> GCS MISSION_ITEM_INT(0)
    ... -> vehicle MISSION_REQUEST_INT(n-1) -> GCS MISSION_ITEM_INT(n-1)
    -> vehicle MISSION_ACK(ACCEPTED)

Download: MISSION_REQUEST_LIST -> MISSION_COUNT(n) -> request/item pairs ->
the GCS sends MISSION_ACK. Clear: MISSION_CLEAR_ALL -> MISSION_ACK.

Rules every transfer follows:

* Only messages from the target system (and component, unless it is 0),
  addressed to us or broadcast, count; anything else is ignored.
* An answer of another mission type from the target (a request in an
  upload, a count in a download, an error ACK) ends the transfer with
  :class:`MissionTypeMismatch`: a vehicle that does not know the type answers
  as if it were MISSION, and going on would mix the lists. Other mission
  messages of another type are late stragglers of an earlier transfer and
  are ignored.
* A timeout resends the last message (in an upload, the last item and the
  next one: whichever was lost, the vehicle takes the one it expects); a
  transfer that has not moved for ``Timeouts.give_up_after()`` (9 s by
  default) ends with :class:`TransferTimeout`. Once items flow, the resend
  interval follows the measured round trip (4 RTT, 40..100% of ``Timeouts.item``).
* A repeated MISSION_ACK(ACCEPTED) that ends an earlier transfer is ignored.
* An error MISSION_ACK ends it with :class:`TransferRejected` (the code by
  name), with two exceptions in an upload. MAV_MISSION_INVALID_SEQUENCE is
  never fatal: ArduPilot (``MissionItemProtocol::handle_mission_item``) answers
  every duplicate or early item with it and carries on, so a slow link makes
  storms of them; they are counted (``stats.invalid_sequence``). And
  MAV_MISSION_ERROR answering the last item sent *again* means the vehicle had
  finished (``GCS_MAVLINK::handle_mission_item``: an item with no upload in
  progress): the final ACK was lost. The upload then ends unconfirmed
  (:attr:`Upload.unconfirmed` says why) and only a download can settle it.
* Before anything is sent, :class:`Upload` checks every item (it can be
  encoded at all, and the target autopilot's profile can store it) and raises
  :class:`ItemRefused` naming the item, field and limit: no MISSION_COUNT goes out.
* Sending the next item ahead is only done with vehicles known to drop an
  unexpected item (``send_ahead``, ArduPilot); PX4 ends an upload on one.
* :meth:`Transfer.cancel` sends MISSION_ACK(OPERATION_CANCELLED) and nothing
  fires after it.
* An upload or a download keeps to a schedule once its count is known (:func:`schedule_budget`):
  item k must be done within ``give_up_after() + k * item_budget()`` of that
  moment, so the whole transfer of n items has a total deadline, and a vehicle
  that trickles items just faster than the stall timeout (one every 7.5 s)
  ends with :class:`TransferTimeout` naming the deadline. A count beyond
  :data:`MAX_MISSION_COUNT` is refused before anything is asked or sent. A
  clear (and a download before its count) moves only once, so the stall
  rule above is its total deadline.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink

from groundstation.protocol.results import (
    ItemRefused,
    MissionTypeMismatch,
    ProtocolViolation,
    TransferBusy,
    TransferCancelled,
    TransferError,
    TransferRejected,
    TransferTimeout,
    mission_type_name,
)
from groundstation.protocol.timing import Timeouts
from mavproto.items import MissionItem, MissionType
from mavproto.profiles import AutopilotProfile, encoding_refusal
from mavproto.results import MissionResult

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190

Message = Any  # a pymavlink MAVLink_message (duck-typed: get_type, get_srcSystem, fields)

_AFTER_ITEM = "waiting for a request after item {item}"

# The largest list any supported autopilot can hold: PX4 on POSIX (SITL) stores
# NUM_MISSIONS_SUPPORTED = UINT16_MAX - 1 items (src/modules/navigator/navigation.h;
# 500 on NuttX boards). ArduPilot holds (storage - 4) / 15 items (AP_Mission::num_commands_max),
# a few thousand even with BRD_SD_MISSION at its 64 kB maximum. A vehicle that reports
# more is lying or broken, and a count that large would take a day to transfer.
MAX_MISSION_COUNT = 65534


def item_budget(timeouts: Timeouts) -> float:
    """Seconds one item may take on average: all its retries, ``item * (retries + 1)``."""
    return timeouts.item * (timeouts.retries + 1)


def schedule_budget(count: int, timeouts: Timeouts) -> float:
    """Seconds a transfer may take for its first ``count`` items, from when its count is known.

    ``give_up_after()`` of slack (one stall's worth) plus :func:`item_budget`
    per item. For the whole list this is the transfer's total deadline; a
    transfer behind it for the item it waits for is already lost (9 s + 1.5 s
    per item with the default timing).
    """
    return timeouts.give_up_after() + count * item_budget(timeouts)


_MISSION_MESSAGES = frozenset(
    {
        "MISSION_REQUEST",
        "MISSION_REQUEST_INT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_COUNT",
        "MISSION_ACK",
    }
)


def item_to_message(item: MissionItem, target_system: int, target_component: int) -> Message:
    """The MISSION_ITEM_INT that carries ``item`` (x/y as int32, params as float32)."""
    return mavlink.MAVLink_mission_item_int_message(
        target_system,
        target_component,
        item.seq,
        int(item.frame),
        int(item.command),
        int(item.current),
        int(item.autocontinue),
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.wire_x,
        item.wire_y,
        item.z,
        int(item.mission_type),
    )


@dataclass
class TransferStats:
    """What happened on the wire (for reports and benchmarks)."""

    sent: int = 0  # messages handed out
    resent: int = 0  # of which repeats after a timeout or a re-request
    received: int = 0  # relevant messages accepted
    timeouts: int = 0
    invalid_sequence: int = 0  # MAV_MISSION_INVALID_SEQUENCE answers taken in stride


class Transfer:
    """Base of the three operations: filtering, timeouts, retries, cancel, outcome."""

    operation = "transfer"
    # the vehicle's messages that answer this operation; one of another mission type
    # is a mismatch, other mission messages of another type are stragglers and ignored
    _answers: frozenset[str] = frozenset({"MISSION_ACK"})

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int = 1,
        mission_type: int = MissionType.MISSION,
        timeouts: Timeouts | None = None,
        vehicle: str | None = None,
        own_system: int = GCS_SYSTEM_ID,
        own_component: int = GCS_COMPONENT_ID,
    ) -> None:
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.mission_type = int(mission_type)
        self.timeouts = timeouts or Timeouts()
        self.vehicle = vehicle if vehicle is not None else str(target_system)
        self.own_system = own_system
        self.own_component = own_component
        self.stats = TransferStats()
        self.started = False
        self.done = False
        self.result: Any = None
        self.error: TransferError | None = None
        self.deadline: float | None = None
        self._last_progress = 0.0  # when the transfer last moved forward
        self._tries = 0  # sends of what we are waiting an answer to
        self._srtt: float | None = None  # smoothed round-trip time, s
        self._asked_at: float | None = None  # when the message we await an answer to went out
        self._last: list[Message] = []  # what a timeout sends again
        self._timeout = self.timeouts.ack
        self._waiting_for = ""  # for the timeout message
        self._waiting_item = 0
        self.max_count = MAX_MISSION_COUNT
        self._schedule: tuple[float, int] | None = None  # (count known at, count)

    # -- public interface ------------------------------------------------

    @property
    def progress(self) -> tuple[int, int]:
        """``(items done, items total)``; total is 0 until known."""
        return (0, 0)

    def start(self, now: float) -> list[Message]:
        """Begin the transfer; returns the first message(s) to send."""
        if self.started:
            raise RuntimeError("transfer already started")
        self.started = True
        self._last_progress = now
        return self._keep_schedule(self._begin(now))

    def receive(self, msg: Message, now: float) -> list[Message]:
        """Feed one received message; returns what to send in answer."""
        if self.done or not self.started or not self._relevant(msg):
            return []
        if self._behind_schedule(now):
            return self._fail_schedule(now)
        kind = msg.get_type()
        if kind == "MISSION_ACK" and msg.type == MissionResult.ACCEPTED and not self._expects_ack():
            return []  # a late repeat of the ACK that ended an earlier transfer
        if kind in _MISSION_MESSAGES:
            msg_type = getattr(msg, "mission_type", 0)
            if not self._type_matches(msg_type):
                if kind not in self._answers or (
                    kind == "MISSION_ACK" and msg.type == MissionResult.ACCEPTED
                ):
                    return []  # a late straggler of an earlier transfer of that type
                return self._fail(
                    MissionTypeMismatch,
                    f"failed: the vehicle answered with a {kind} for mission type "
                    f"{msg_type}, not {self.mission_type} (does it support this type?)",
                )
        self.stats.received += 1
        return self._keep_schedule(self._on_message(kind, msg, now))

    def poll(self, now: float) -> list[Message]:
        """Call at least when ``now >= deadline``: handles timeouts and retries."""
        if self.done or self.deadline is None or now < self.deadline:
            return []
        self.stats.timeouts += 1
        stalled = now - self._last_progress
        if stalled >= self.timeouts.give_up_after() - 1e-9:
            return self._fail(
                TransferTimeout,
                f"timed out {self._waiting_for.format(item=self._waiting_item)} "
                f"(no answer in {stalled:.3g} s, {self._tries} tries)",
                item=self._timeout_item(),
            )
        if self._behind_schedule(now):
            return self._fail_schedule(now)
        self._tries += 1
        resend = self._resend()
        # never wait past the give-up time: the error comes when it is due
        self.deadline = min(
            now + self._timeout, self._last_progress + self.timeouts.give_up_after()
        )
        self.stats.resent += len(resend)
        return self._keep_schedule(self._emit(resend))

    def cancel(self, now: float, reason: str = "by the operator") -> list[Message]:
        """Stop now: returns MISSION_ACK(OPERATION_CANCELLED) to send; no timeout fires later."""
        if self.done:
            return []
        self._finish_error(
            TransferCancelled(
                f"cancelled {reason}{self._at_item()}",
                **self._where(self._timeout_item()),
            )
        )
        if not self.started:
            return []
        return self._emit([self._ack(MissionResult.OPERATION_CANCELLED)])

    def upcoming(self) -> list[Message]:
        """Messages this transfer will probably send next (nothing changes by asking).

        A transport may prepare them (pack their payload) while it waits for
        the vehicle, so that answering takes less time once the request comes.
        """
        return []

    def outcome(self) -> Any:
        """The result, or raise the error. Only valid once ``done``."""
        if not self.done:
            raise RuntimeError("transfer not finished")
        if self.error is not None:
            raise self.error
        return self.result

    # -- the schedule (total deadline) ---------------------------------------

    def _start_schedule(self, now: float, count: int) -> bool:
        """The count is known: keep to the schedule from now; False if the count is refused.

        A count beyond ``max_count`` (MAX_MISSION_COUNT) ends the transfer with
        ProtocolViolation; the caller says what, if anything, the vehicle is told.
        """
        if count > self.max_count:
            self._fail(
                ProtocolViolation,
                f"refused: the count is {count} items, more than any supported autopilot "
                f"holds (at most {self.max_count})",
            )
            return False
        if count > 0:  # an empty list has no items to pace: the stall rule bounds it
            self._schedule = (now, count)
        return True

    def _done_items(self) -> int:
        """Items of the list done so far (the schedule's measure of progress)."""
        return 0

    def _due_by(self) -> float | None:
        """When the item waited for (all done: the end) is due; None without a schedule."""
        if self._schedule is None:
            return None
        origin, count = self._schedule
        return origin + schedule_budget(min(self._done_items() + 1, count), self.timeouts)

    def _behind_schedule(self, now: float) -> bool:
        due = self._due_by()
        return due is not None and now >= due - 1e-9

    def _keep_schedule(self, out: list[Message]) -> list[Message]:
        """Wake up no later than the schedule's next due time (the timer may be later)."""
        due = self._due_by()
        if not self.done and self.deadline is not None and due is not None:
            self.deadline = min(self.deadline, due)
        return out

    def _fail_schedule(self, now: float) -> list[Message]:
        origin, count = self._schedule  # type: ignore[misc]  # only called with a schedule
        done = self._done_items()
        total = schedule_budget(count, self.timeouts)
        out = self._emit([self._ack(MissionResult.OPERATION_CANCELLED)])
        self._fail(
            TransferTimeout,
            f"timed out: {done} of {count} items in {now - origin:.3g} s, behind the "
            f"deadline ({self.timeouts.give_up_after():g} s + "
            f"{item_budget(self.timeouts):g} s per item: {total:.6g} s for all {count})",
            item=min(done, max(count - 1, 0)),
        )
        return out

    # -- for subclasses ----------------------------------------------------

    def _begin(self, now: float) -> list[Message]:
        raise NotImplementedError

    def _on_message(self, kind: str, msg: Message, now: float) -> list[Message]:
        raise NotImplementedError

    def _timeout_item(self) -> int | None:
        return None

    def _expects_ack(self) -> bool:
        """Whether a MISSION_ACK(ACCEPTED) from the vehicle means something now."""
        return True

    def _resend(self) -> list[Message]:
        """What a timeout sends again: by default the last message(s) sent."""
        return self._last

    def _rtt_sample(self, seconds: float) -> None:
        """Feed one request-to-answer time; the item timeout follows the link (as TCP's RTO)."""
        self._srtt = seconds if self._srtt is None else 0.875 * self._srtt + 0.125 * seconds

    def _item_timeout(self) -> float:
        """``Timeouts.item``, shortened to 4 round trips (not below 40%) on a faster link."""
        if self._srtt is None:
            return self.timeouts.item
        # the floor keeps a busy machine (10 transfers at once) from resending needlessly
        return min(self.timeouts.item, max(0.4 * self.timeouts.item, 4 * self._srtt))

    def _type_matches(self, msg_type: int) -> bool:
        return msg_type == self.mission_type

    def _relevant(self, msg: Message) -> bool:
        try:
            if msg.get_srcSystem() != self.target_system:
                return False
            if self.target_component and msg.get_srcComponent() != self.target_component:
                return False
        except AttributeError:
            return False
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.own_system):
            return False
        comp = getattr(msg, "target_component", 0)
        return comp in (0, self.own_component)

    def _where(self, item: int | None = None) -> dict[str, Any]:
        return {
            "vehicle": self.vehicle,
            "system_id": self.target_system,
            "mission_type": self.mission_type,
            "operation": self.operation,
            "item": item,
        }

    def _at_item(self) -> str:
        item = self._timeout_item()
        return "" if item is None else f" at item {item}"

    def _wait(
        self, now: float, timeout: float, what: str, last: list[Message], item: int = 0
    ) -> None:
        """Arm the timer; ``last`` is what a timeout resends; ``what`` may name ``{item}``."""
        self.deadline = now + timeout
        self._timeout = timeout
        self._tries = 1
        self._waiting_for = what
        self._waiting_item = item  # formatted into ``what`` only if the transfer times out
        self._last = last

    def _progressed(self, now: float) -> None:
        self._last_progress = now

    def _emit(self, msgs: Sequence[Message]) -> list[Message]:
        self.stats.sent += len(msgs)
        return list(msgs)

    def _succeed(self, result: Any) -> None:
        self.done = True
        self.result = result
        self.deadline = None

    def _finish_error(self, error: TransferError) -> None:
        self.done = True
        self.error = error
        self.deadline = None

    def _fail(self, cls: type[TransferError], detail: str, item: int | None = None, **kw) -> list:
        self._finish_error(cls(detail, **kw, **self._where(item)))
        return []

    def _reject(self, result: int, item: int | None) -> list[Message]:
        at = "" if item is None else f" at item {item}"
        if result == MissionResult.OPERATION_CANCELLED:
            return self._fail(TransferCancelled, f"cancelled by the vehicle{at}", item=item)
        return self._fail(
            TransferRejected,
            f"rejected{at}: {MissionResult.describe(result)}",
            item=item,
            result=result,
        )

    def _ack(self, result: int) -> Message:
        return mavlink.MAVLink_mission_ack_message(
            self.target_system, self.target_component, int(result), self.mission_type
        )


class Upload(Transfer):
    """Send ``items`` (seq 0..n-1, in order) as the vehicle requests them."""

    operation = "upload"
    _answers = frozenset({"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"})

    def __init__(
        self,
        items: Sequence[MissionItem],
        *,
        send_ahead: bool = True,
        profile: AutopilotProfile | None = None,
        **kw,
    ) -> None:
        super().__init__(**kw)
        self.send_ahead = send_ahead
        self.profile = profile
        self._repeated = False  # we sent an item the vehicle may not expect
        # numbered 0..n-1 and typed as the transfer, whatever the caller passed
        self.items = [
            it
            if (it.seq, it.mission_type) == (i, self.mission_type)
            else replace(it, seq=i, mission_type=self.mission_type)
            for i, it in enumerate(items)
        ]
        check_items(self.items, profile, self.mission_type, self._where)
        self.unconfirmed: str | None = None  # why success is not the vehicle's word
        self._send_counts: dict[int, int] = {}
        self._sent_after_last = 0  # item messages sent after the first send of the last item
        # built when first needed (or asked for by upcoming()), then kept for resends
        self._messages: list[Message | None] = [None] * len(self.items)
        self._sent: set[int] = set()
        self._highest_request = -1
        self._count_msg: Message | None = None
        if len(self.items) > self.max_count:
            raise TransferError(
                f"refused: {len(self.items)} items, more than any supported autopilot "
                f"holds (at most {self.max_count}); nothing was sent",
                **self._where(),
            )

    @property
    def progress(self) -> tuple[int, int]:
        n = len(self.items)
        if self.done and self.error is None:
            return (n, n)
        return (max(self._highest_request, 0), n)

    def _begin(self, now: float) -> list[Message]:
        self._start_schedule(now, len(self.items))  # a count too large was refused in __init__
        self._count_msg = mavlink.MAVLink_mission_count_message(
            self.target_system, self.target_component, len(self.items), self.mission_type
        )
        self._wait(now, self.timeouts.ack, "waiting for a request for item 0", [self._count_msg])
        return self._emit([self._count_msg])

    def _done_items(self) -> int:
        return self._highest_request + 1  # items requested (each one asked for is done)

    def _timeout_item(self) -> int | None:
        if not self.items:
            return None
        return min(self._highest_request + 1, len(self.items) - 1) if self._sent else 0

    def _on_message(self, kind: str, msg: Message, now: float) -> list[Message]:
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._on_request(msg.seq, now)
        if kind == "MISSION_ACK":
            return self._on_ack(msg.type, now)
        return []  # MISSION_COUNT / items from the vehicle mean nothing in an upload

    def _on_request(self, seq: int, now: float) -> list[Message]:
        n = len(self.items)
        if seq >= n:
            return self._fail(
                ProtocolViolation,
                f"failed: the vehicle requested item {seq} of a {n}-item list "
                f"(valid items are 0..{n - 1})",
                item=seq,
            )
        msg = self._messages[seq]
        out = [msg if msg is not None else self._message(seq)]
        self._count_send(seq)
        sent = self._sent
        if seq in sent:
            self.stats.resent += 1
        else:
            sent.add(seq)
        if seq > self._highest_request:
            self._repeated = False
            if seq == self._highest_request + 1 and self._asked_at is not None:
                self._rtt_sample(now - self._asked_at)
            self._highest_request = seq
            self._asked_at = now
            self._progressed(now)
        if seq == n - 1:
            # the final ACK gets the full item timeout: resending the last item early
            # only makes the vehicle repeat its ACK, which then arrives late
            self._wait(now, self.timeouts.item, "waiting for the final MISSION_ACK", out)
        else:
            self._wait(now, self._item_timeout(), _AFTER_ITEM, out, seq)
        self.stats.sent += 1
        return out

    def _expects_ack(self) -> bool:
        return True  # an early or a final ACK: both are answers to us

    def _resend(self) -> list[Message]:
        """The last item again and, once items flow, the next one too.

        A timeout after item k means either item k or the request for k+1 was
        lost. Sending k and k+1 covers both at once: a vehicle takes the one
        it expects and drops the other (an old item is a duplicate, a later
        one is out of sequence), instead of waiting for its own re-request
        (ArduPilot: about 1 s).
        """
        k, n = self._highest_request, len(self.items)
        self._repeated = k >= 0
        if k >= 0:
            self._count_send(k)
        if not self.send_ahead or k < 0 or k >= n - 1 or self._last != [self._message(k)]:
            return self._last
        self._sent.add(k + 1)
        self._count_send(k + 1)
        return [self._message(k), self._message(k + 1)]

    def _count_send(self, seq: int) -> None:
        last = len(self.items) - 1
        if self._send_counts.get(last, 0):
            self._sent_after_last += 1
        self._send_counts[seq] = self._send_counts.get(seq, 0) + 1

    def _message(self, seq: int) -> Message:
        msg = self._messages[seq]
        if msg is None:
            msg = self._messages[seq] = item_to_message(
                self.items[seq], self.target_system, self.target_component
            )
        return msg

    def upcoming(self) -> list[Message]:
        """The item after the highest one requested: a vehicle asks for the items in order."""
        seq = self._highest_request + 1
        if self.done or not self.started or seq >= len(self.items):
            return []
        return [self._message(seq)]

    def _on_ack(self, result: int, now: float) -> list[Message]:
        n = len(self.items)
        if result == MissionResult.ACCEPTED:
            missing = [s for s in range(n) if s not in self._sent]
            if missing:
                first = missing[0]
                return self._fail(
                    ProtocolViolation,
                    f"failed: the vehicle ACCEPTED after {n - len(missing)} of {n} "
                    f"items (item {first} was never requested or sent)",
                    item=first,
                )
            self._succeed(n)
            return []
        if result == MissionResult.INVALID_SEQUENCE:
            # MissionItemProtocol::handle_mission_item: a duplicate or early item is answered
            # INVALID_SEQUENCE and the upload goes on; the vehicle requests the right one.
            self.stats.invalid_sequence += 1
            return []
        last = n - 1
        if (
            result == MissionResult.ERROR
            and n > 0
            and len(self._sent) == n
            and self._sent_after_last > 0
        ):
            # GCS_MAVLINK::handle_mission_item: an item with no upload in progress gets
            # MAV_MISSION_ERROR. Every item had gone out (the last one perhaps sent ahead,
            # its request lost) and we sent items again after it, so the vehicle may have
            # finished and its ACCEPTED been lost - or it refused an item. A download decides.
            self.unconfirmed = (
                f"the final MISSION_ACK was lost: items sent again after item {last} were "
                "answered MAV_MISSION_ERROR (no upload in progress on the vehicle)"
            )
            self._succeed(n)
            return []
        item = self._highest_request if self._highest_request >= 0 else None
        return self._reject(result, item)


def check_items(
    items: Sequence[MissionItem],
    profile: AutopilotProfile | None,
    mission_type: int,
    where,
) -> None:
    """Raise :class:`ItemRefused` for the first item that cannot be encoded in
    MISSION_ITEM_INT or (with ``profile``) stored by the autopilot; ``where(item)``
    gives the error's vehicle/system/operation fields."""
    for i, item in enumerate(items):
        problem = encoding_refusal(item)
        if problem is None and profile is not None:
            problem = profile.refusal(item, MissionType(int(mission_type)))
        if problem is not None:
            who = f" for {profile.label}" if profile is not None else ""
            raise ItemRefused(f"refused{who}, nothing sent: item {i}: {problem}", **where(i))
    if profile is not None:
        problem = profile.sequence_refusal(items, MissionType(int(mission_type)))
        if problem is not None:
            raise ItemRefused(f"refused, nothing sent: {problem}", **where(None))


_UPLOAD_STRAGGLERS = frozenset({MissionResult.ERROR, MissionResult.INVALID_SEQUENCE})


class Download(Transfer):
    """Read the vehicle's list of ``mission_type``; the result is ``list[MissionItem]``."""

    operation = "download"
    _answers = frozenset({"MISSION_COUNT", "MISSION_ACK"})

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.count: int | None = None
        self.items: list[MissionItem] = []
        self._request_list: Message | None = None

    @property
    def progress(self) -> tuple[int, int]:
        return (len(self.items), self.count or 0)

    def _begin(self, now: float) -> list[Message]:
        self._request_list = mavlink.MAVLink_mission_request_list_message(
            self.target_system, self.target_component, self.mission_type
        )
        self._wait(now, self.timeouts.ack, "waiting for MISSION_COUNT", [self._request_list])
        return self._emit([self._request_list])

    def _timeout_item(self) -> int | None:
        return None if self.count is None else len(self.items)

    def _done_items(self) -> int:
        return len(self.items)

    def _request(self, seq: int) -> Message:
        return mavlink.MAVLink_mission_request_int_message(
            self.target_system, self.target_component, seq, self.mission_type
        )

    def _on_message(self, kind: str, msg: Message, now: float) -> list[Message]:
        if kind == "MISSION_COUNT":
            return self._on_count(msg.count, now)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._on_item(msg, now)
        if kind == "MISSION_ACK":
            if msg.type in _UPLOAD_STRAGGLERS:
                # Answers to our own late items of the upload just before (a resend or a
                # duplicate on a slow link reaching the vehicle after it finished):
                # GCS_MAVLINK::handle_mission_item answers ERROR to an item with no upload
                # running, MissionItemProtocol INVALID_SEQUENCE to a duplicate. They say
                # nothing about this download, which asks only for items 0..count-1.
                self.stats.invalid_sequence += 1
                return []
            return self._reject(msg.type, None if self.count is None else len(self.items))
        return []

    def _expects_ack(self) -> bool:
        return False  # the vehicle never ACCEPTs in a download; we send the final ACK

    def _on_count(self, count: int, now: float) -> list[Message]:
        if self.count is not None:
            return []  # a repeat answer to a repeated MISSION_REQUEST_LIST
        if not self._start_schedule(now, count):
            # nothing of the list was asked for: end the vehicle's side of it too
            return self._emit([self._ack(MissionResult.OPERATION_CANCELLED)])
        self.count = count
        self._progressed(now)
        if count == 0:
            self._succeed([])
            return self._emit([self._ack(MissionResult.ACCEPTED)])
        return self._ask_next(now)

    def _ask_next(self, now: float) -> list[Message]:
        out = [self._request(len(self.items))]
        self._asked_at = now
        self._wait(now, self._item_timeout(), "waiting for item {item}", out, len(self.items))
        return self._emit(out)

    def _on_item(self, msg: Message, now: float) -> list[Message]:
        if self.count is None:
            return []  # items before a count belong to nobody's request of ours
        expected = len(self.items)
        if msg.seq != expected:
            if msg.seq > expected and msg.seq < self.count:
                self.stats.resent += 1
                return self._emit([self._request(expected)])  # out of sequence: ask again
            return []  # a duplicate of one we already have
        self.items.append(MissionItem.from_message(msg))
        if self._tries == 1 and self._asked_at is not None:
            self._rtt_sample(now - self._asked_at)  # only unambiguous samples (Karn)
        self._progressed(now)
        if len(self.items) == self.count:
            self._succeed(list(self.items))
            return self._emit([self._ack(MissionResult.ACCEPTED)])
        return self._ask_next(now)


class Clear(Transfer):
    """Erase the vehicle's list of ``mission_type`` (MissionType.ALL clears all three)."""

    operation = "clear"

    def _begin(self, now: float) -> list[Message]:
        msg = mavlink.MAVLink_mission_clear_all_message(
            self.target_system, self.target_component, self.mission_type
        )
        self._wait(now, self.timeouts.ack, "waiting for MISSION_ACK", [msg])
        return self._emit([msg])

    def _type_matches(self, msg_type: int) -> bool:
        return self.mission_type == MissionType.ALL or msg_type == self.mission_type

    def _on_message(self, kind: str, msg: Message, now: float) -> list[Message]:
        if kind != "MISSION_ACK":
            return []
        if msg.type == MissionResult.ACCEPTED:
            self._succeed(None)
            return []
        return self._reject(msg.type, None)


@dataclass
class VehicleSession:
    """The transfers of one vehicle: at most one at a time (a second is refused)."""

    target_system: int
    vehicle: str
    active: Transfer | None = field(default=None)

    def begin(self, transfer: Transfer) -> None:
        """Claim the vehicle for ``transfer``; raises TransferBusy if another is running."""
        if self.active is not None and not self.active.done:
            raise TransferBusy(
                f"refused: a {mission_type_name(self.active.mission_type)} "
                f"{self.active.operation} is still running on this vehicle",
                vehicle=self.vehicle,
                system_id=self.target_system,
                mission_type=transfer.mission_type,
                operation=transfer.operation,
            )
        self.active = transfer
