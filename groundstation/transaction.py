"""Transactional upload: a vehicle ends with its new lists verified, or its old ones back.

An upload changes the vehicle from its first message: ArduPilot truncates
its mission on MISSION_COUNT (``MissionItemProtocol::handle_mission_count``)
and stores items as they come, so a NACK, a timeout, a fault or a Ctrl-C
half-way leaves it with an empty or partial mission. So, per vehicle:

1. read every list about to be replaced (the mission, and the fence with
   ``--fence``) by download; if that fails, nothing is sent;
2. upload and verify each new list in turn;
3. if any does not end verified, put back every list that was touched, as
   the vehicle had numbered it, and verify each by download;
4. say exactly what the vehicle holds now: "previous mission (13 items)
   restored and verified", or "restore failed (...): the vehicle holds 5
   items" (found by a last download), or that nobody can tell.

``restore=False`` (``--no-restore``) skips 1 and 3 and reports what the
vehicle holds after a failure. A Ctrl-C in the calling thread (Link.run
cancels the transfer and raises KeyboardInterrupt) is restored from too,
then raised again as :class:`UploadInterrupted`, which carries the report;
a second Ctrl-C during the restore abandons it. Worker threads get the
operator's Ctrl-C through an :class:`Interrupt` instead.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from groundstation.link import Link, VehicleInfo
from groundstation.protocol.results import mission_type_name
from groundstation.protocol.timing import Timeouts
from groundstation.transfer import TransferReport, download_mission, upload_mission
from mavproto.items import MissionItem, MissionType
from planner.errors import MavplanError

RESTORED = "previous, restored and verified"
PhaseProgress = Callable[[str, int, int], None]  # (phase, done, total)


@dataclass(frozen=True)
class ListOutcome:
    """One list (mission or fence) of one vehicle after the transaction."""

    mission_type: int
    previous: tuple[MissionItem, ...] | None  # as the vehicle held it (None: not read)
    report: TransferReport | None  # the new list, uploaded and verified (None: not)
    touched: bool  # an upload of the new list was begun (the vehicle's list changed)
    restored: bool | None  # None: no restore was attempted
    holds: str  # what the vehicle holds now, in words


@dataclass(frozen=True)
class TransactionReport:
    """What one vehicle holds after :func:`upload_transactionally`."""

    vehicle: str
    system_id: int
    lists: tuple[ListOutcome, ...]
    error: str | None  # None: every new list verified; else the failure and what was done

    @property
    def ok(self) -> bool:
        return self.error is None

    def report(self, mission_type: int) -> TransferReport | None:
        """The verified upload report of ``mission_type`` (None if it did not verify)."""
        return next((o.report for o in self.lists if o.mission_type == mission_type), None)


class UploadInterrupted(KeyboardInterrupt):
    """Ctrl-C during a transactional upload, after the restore; ``report`` says what is held."""

    def __init__(self, report: TransactionReport) -> None:
        super().__init__(report.error)
        self.report = report


class Interrupt:
    """The operator's Ctrl-C, seen by one thread, for transactions running in others.

    :meth:`request` cancels the new-list transfers running now (each vehicle
    is sent OPERATION_CANCELLED) and makes every transaction stop before its
    next one; their restores still run. A second Ctrl-C is the caller's to
    handle (e.g. ``LinkPool.interrupt``, which stops the restores too).
    """

    def __init__(self) -> None:
        self.reason: str | None = None
        self._lock = threading.Lock()
        self._running: dict[int, tuple[Link, int]] = {}
        self._keys = itertools.count()

    def request(self, reason: str = "by Ctrl-C") -> None:
        with self._lock:
            self.reason = reason
            running = list(self._running.values())
        for link, system_id in running:
            link.cancel(system_id, reason)

    def _enter(self, link: Link, system_id: int) -> int:
        with self._lock:
            key = next(self._keys)
            self._running[key] = (link, system_id)
            return key

    def _leave(self, key: int) -> None:
        with self._lock:
            self._running.pop(key, None)


class _Stopped(Exception):
    """The interrupt came between two transfers."""


def upload_transactionally(
    link: Link,
    lists: Sequence[tuple[int, Sequence[MissionItem]]],
    *,
    system_id: int | None = None,
    vehicle: str | None = None,
    timeouts: Timeouts | None = None,
    restore: bool = True,
    on_phase: PhaseProgress | None = None,
    heartbeat_timeout: float = 10.0,
    interrupt: Interrupt | None = None,
    precheck: Callable[[VehicleInfo], None] | None = None,
    **upload_options: Any,
) -> TransactionReport:
    """Upload ``lists`` ((mission type, a file's items) in order) to one vehicle, all or nothing.

    Returns the report; never raises for a transfer that fails (the report's
    ``error`` says what failed and what the vehicle holds). Raises
    VehicleNotFound or LinkError before anything was sent, and
    :class:`UploadInterrupted` after a Ctrl-C in this thread.

    ``precheck(info)`` runs once the vehicle is heard, before anything is read
    or sent: a MavplanError it raises (an item the autopilot cannot store)
    ends the transaction with nothing changed. ``upload_options`` go to every
    :func:`~groundstation.transfer.upload_mission` call (new lists and restores).
    """
    info = link.wait_heartbeat(system_id, heartbeat_timeout)
    label = vehicle if vehicle is not None else str(info.system_id)
    run = _Run(link, info, label, timeouts, on_phase or (lambda *_: None), upload_options)
    unchanged = {t: "unchanged" for t, _ in lists}
    if precheck is not None:
        try:
            precheck(info)
        except MavplanError as exc:
            return run.report(lists, {}, {}, set(), f"{exc}; nothing was sent", unchanged)
    previous: dict[int, tuple[MissionItem, ...]] = {}
    if restore:
        try:
            previous = _backup(run, lists)
        except _BackupFailed as exc:
            return run.report(lists, exc.previous, {}, set(), exc.why, unchanged)
    attempt = _upload_new(run, lists, interrupt)
    if attempt.failure is None:
        return run.report(lists, previous, attempt.reports, attempt.touched, None, {})
    holds, notes = _put_back_touched(run, lists, previous if restore else None, attempt)
    error = "; ".join([attempt.failure, *notes])
    report = run.report(lists, previous, {}, attempt.touched, error, holds)
    if attempt.interrupted:
        raise UploadInterrupted(report)
    return report


class _BackupFailed(Exception):
    def __init__(self, why: str, previous: dict[int, tuple[MissionItem, ...]]) -> None:
        self.why, self.previous = why, previous


def _backup(
    run: _Run, lists: Sequence[tuple[int, Sequence[MissionItem]]]
) -> dict[int, tuple[MissionItem, ...]]:
    """Step 1: read every list about to be replaced; :class:`_BackupFailed` if one cannot be."""
    previous: dict[int, tuple[MissionItem, ...]] = {}
    for mission_type, _ in lists:
        try:
            previous[mission_type] = run.download(mission_type, "backup")
        except MavplanError as exc:
            raise _BackupFailed(
                f"{exc}; this was reading the vehicle's {mission_type_name(mission_type)} "
                "to keep it, so nothing was uploaded (--no-restore uploads without it)",
                previous,
            ) from None
    return previous


@dataclass
class _Attempt:
    """How the upload of the new lists went."""

    reports: dict[int, TransferReport] = field(default_factory=dict)  # the verified ones
    touched: set[int] = field(default_factory=set)  # the lists an upload was begun of
    failure: str | None = None  # None: every new list verified
    interrupted: bool = False  # by a Ctrl-C (raised as UploadInterrupted at the end)


def _upload_new(
    run: _Run, lists: Sequence[tuple[int, Sequence[MissionItem]]], interrupt: Interrupt | None
) -> _Attempt:
    """Step 2: upload and verify each new list in turn, stopping at the first failure."""
    attempt = _Attempt()
    who = f"vehicle {run.label} (sysid {run.info.system_id})"
    key = interrupt._enter(run.link, run.info.system_id) if interrupt is not None else None
    try:
        for mission_type, items in lists:
            if interrupt is not None and interrupt.reason:
                raise _Stopped(interrupt.reason)
            attempt.touched.add(mission_type)
            attempt.reports[mission_type] = run.upload_new(mission_type, items)
        if interrupt is not None and interrupt.reason:
            raise _Stopped(interrupt.reason)  # it came during the last transfer, too late
    except _Stopped as stop:
        attempt.failure = f"{who}: upload cancelled {stop}"
    except MavplanError as exc:
        attempt.failure = str(exc)
        attempt.interrupted = run.ctrl_c
    except KeyboardInterrupt:
        attempt.interrupted = True
        attempt.failure = f"{who}: upload cancelled by Ctrl-C"
    finally:
        if key is not None:
            interrupt._leave(key)  # type: ignore[union-attr]
    run.settle()
    if attempt.failure is None and run.ctrl_c:  # too late to cancel a transfer: as _Stopped
        attempt.interrupted = True
        attempt.failure = f"{who}: upload cancelled by Ctrl-C"
    return attempt


def _put_back_touched(
    run: _Run,
    lists: Sequence[tuple[int, Sequence[MissionItem]]],
    previous: dict[int, tuple[MissionItem, ...]] | None,
    attempt: _Attempt,
) -> tuple[dict[int, str], list[str]]:
    """Steps 3 and 4: restore every touched list (``previous`` None: --no-restore) and say
    what the vehicle holds. Sets ``attempt.interrupted`` if a Ctrl-C came meanwhile."""
    holds: dict[int, str] = {}
    notes: list[str] = []
    for mission_type, _ in lists:
        name = mission_type_name(mission_type)
        if mission_type not in attempt.touched:
            holds[mission_type] = "unchanged"
        elif previous is None:
            held = "" if attempt.interrupted else run.holds(mission_type)
            holds[mission_type] = held or "unknown"
            notes.append(
                f"{name} not restored (--no-restore)"
                + (f": the vehicle holds {held}" if held else ": it may be partial")
            )
        else:
            holds[mission_type], note, abandoned = _restore(run, mission_type, previous)
            notes.append(note)
            attempt.interrupted = attempt.interrupted or run.ctrl_c or abandoned
            if abandoned:
                break
    return holds, notes


def _restore(
    run: _Run, mission_type: int, previous: dict[int, tuple[MissionItem, ...]]
) -> tuple[str, str, bool]:
    """Put one list back: (what the vehicle holds, a note, whether a second Ctrl-C abandoned it)."""
    name = mission_type_name(mission_type)
    run.ctrl_c = False
    try:
        run.put_back(mission_type, previous[mission_type])
    except KeyboardInterrupt:
        pass  # abandoned: below
    except MavplanError as exc:
        run.settle()
        if not run.ctrl_c:
            held = run.holds(mission_type)
            what = f"the vehicle holds {held}" if held else f"the vehicle's {name} is unknown"
            note = f"restore of the previous {name} failed ({_detail(exc)}): {what}"
            return held or "unknown", note, False
    else:
        count = _count(previous[mission_type], mission_type, run.info)
        return RESTORED, f"previous {name} ({count}) restored and verified", False
    note = (
        f"restore of the previous {name} abandoned by a second Ctrl-C: "
        f"the vehicle's {name} is unknown and may be partial"
    )
    return "unknown", note, True


class _Run:
    """The transfers of one transaction, with the vehicle and the timing they share."""

    def __init__(
        self,
        link: Link,
        info: VehicleInfo,
        label: str,
        timeouts: Timeouts | None,
        phase: PhaseProgress,
        upload_options: dict[str, Any],
    ) -> None:
        self.link, self.info, self.label = link, info, label
        self.upload_options = upload_options
        self.timeouts = timeouts
        self.phase = self._guarded(phase)
        self.ctrl_c = False  # a progress callback raised KeyboardInterrupt
        self._cancelling: list[threading.Thread] = []

    def _guarded(self, phase: PhaseProgress) -> PhaseProgress:
        """``phase``, but a KeyboardInterrupt it raises cancels the transfer as Ctrl-C does.

        Progress is reported from the link's thread, which must not die: the
        cancel is made from a thread of its own (the link holds its lock while
        it reports), and the transfer then ends with TransferCancelled.
        """

        def call(name: str, done: int, total: int) -> None:
            try:
                phase(name, done, total)
            except KeyboardInterrupt:
                if self.ctrl_c:
                    return  # the transfer is being cancelled already
                self.ctrl_c = True
                cancel = threading.Thread(
                    target=self.link.cancel, args=(self.info.system_id, "by Ctrl-C"), daemon=True
                )
                self._cancelling.append(cancel)
                cancel.start()

        return call

    def settle(self) -> None:
        """Wait for the cancels the progress callback started (so none hits a later transfer)."""
        for cancel in self._cancelling:
            cancel.join(5.0)
        self._cancelling.clear()

    def download(self, mission_type: int, phase: str) -> tuple[MissionItem, ...]:
        items, _ = download_mission(
            self.link,
            mission_type,
            system_id=self.info.system_id,
            vehicle=self.label,
            timeouts=self.timeouts,
            on_progress=lambda d, n: self.phase(phase, d, n),
        )
        return tuple(items)

    def drain(self) -> None:
        """Let the messages of a failed or cancelled transfer still on their way arrive first.

        A request the vehicle sent just before our cancel reached it comes
        after it (one round trip); with no transfer running the link drops it,
        where the next upload would take "request item 23" of a 13-item list
        as a protocol violation. One item timeout is the link's own measure of
        how long an answer may take.
        """
        time.sleep((self.timeouts or Timeouts()).item)

    def upload_new(self, mission_type: int, items: Sequence[MissionItem]) -> TransferReport:
        """Upload and verify a new list (the home rule applied); raises if not verified."""
        return self._upload(mission_type, items, mission_type_name(mission_type), home_rule=True)

    def put_back(self, mission_type: int, items: Sequence[MissionItem]) -> None:
        """Upload ``items`` as the vehicle numbered them and verify; raises if not verified."""
        self.drain()
        # they are the vehicle's own list, home and all: no home rule
        self._upload(mission_type, items, "restore", home_rule=False)

    def _upload(
        self, mission_type: int, items: Sequence[MissionItem], phase: str, *, home_rule: bool
    ) -> TransferReport:
        return upload_mission(
            self.link,
            items,
            mission_type,
            system_id=self.info.system_id,
            vehicle=self.label,
            timeouts=self.timeouts,
            apply_home_rule=home_rule,
            on_progress=lambda d, n: self.phase(phase, d, n),
            on_verify=lambda d, n: self.phase("verify", d, n),
            **self.upload_options,
        )

    def holds(self, mission_type: int) -> str:
        """What the vehicle holds of ``mission_type`` now, in words ("" if it does not say)."""
        self.drain()
        try:
            items = self.download(mission_type, "check")
        except MavplanError:
            return ""
        return _count(items, mission_type, self.info)

    def report(self, lists, previous, reports, touched, error, holds) -> TransactionReport:
        return TransactionReport(
            vehicle=self.label,
            system_id=self.info.system_id,
            lists=tuple(
                ListOutcome(
                    mission_type=t,
                    previous=previous.get(t),
                    report=reports.get(t),
                    touched=t in touched,
                    restored=(
                        holds.get(t) == RESTORED
                        if error is not None and t in touched and t in previous
                        else None
                    ),
                    holds="new, verified" if t in reports else holds.get(t, "unknown"),
                )
                for t, _ in lists
            ),
            error=error,
        )


def _count(items: Sequence[MissionItem], mission_type: int, info: VehicleInfo) -> str:
    """ "13 items", "an empty mission" (ArduPilot: home only counts as empty)."""
    name = mission_type_name(mission_type)
    n = len(items)
    if n == 0:
        return f"an empty {name}"
    if n == 1 and mission_type == MissionType.MISSION and info.is_ardupilot:
        return "an empty mission (home only)"
    return f"{n} item" + ("" if n == 1 else "s")


def _detail(exc: MavplanError) -> str:
    """The error without the "vehicle 2 (sysid 2): " that the line starts with already."""
    return str(exc).split("): ", 1)[-1]
