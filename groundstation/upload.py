"""Upload many vehicles at once, verified; progress told as events (no display here).

Each vehicle runs in its own worker thread (the transfers spend their time
waiting for the vehicle, so 10 vehicles take about as long as one); vehicles
behind the same connection string share one :class:`~groundstation.link.Link`.
Uploads are transactional (:mod:`groundstation.transaction`): a vehicle
whose new mission does not end verified gets its previous one back. Ctrl-C
cancels every transfer still running (OPERATION_CANCELLED to each vehicle)
and restores; a second Ctrl-C abandons the restores. :func:`raise_for_failures`
turns any failure into one MavplanError that names the vehicles and why.

Progress goes to an ``on_event`` callback as :class:`UploadEvent` values (a phase's items
done of total, a vehicle finished, a notice for the operator); the commands draw them
(:class:`groundstation.console.UploadProgress`) and print the summary table.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from groundstation.link import LinkPool
from groundstation.protocol.results import LinkError, VehicleNotFound
from groundstation.takeoff_landing import MissionNotFlyable, check_takeoff_landing
from groundstation.targets import UploadOptions, UploadTarget
from groundstation.transaction import Interrupt, TransactionReport, upload_transactionally
from groundstation.transfer import (
    TransferReport,
    check_upload,
    items_for_autopilot,
    resolve_profile,
    start_mission,
)
from mavproto.items import MissionType
from planner.errors import MavplanError

PhaseProgress = Callable[[str, int, int], None]  # (phase, done, total)


class EventKind(enum.Enum):
    PHASE = "phase"  # a phase's progress: ``done`` of ``total`` items
    FINISHED = "finished"  # the vehicle's upload ended: ``ok``, and ``text`` the error if not
    NOTICE = "notice"  # ``text`` for the operator (Ctrl-C: restoring)


@dataclass(frozen=True)
class UploadEvent:
    """What :func:`upload_all` tells its ``on_event`` callback, from any worker thread.

    Phases, in order: ``backup`` (reading each current list to keep it), ``mission`` and
    ``fence`` (sending a list), ``verify`` (reading the list just sent back), then after a
    failure ``restore``/``check``, and ``start`` with ``--start`` (1 of 1 when started).
    """

    kind: EventKind
    vehicle: str = ""
    phase: str = ""
    done: int = 0
    total: int = 0
    ok: bool = False
    text: str = ""


EventSink = Callable[[UploadEvent], None]


class UploadFailed(MavplanError):
    """At least one vehicle did not end verified."""


@dataclass
class VehicleOutcome:
    """What happened to one target."""

    target: UploadTarget
    mission: TransferReport | None = None
    fence: TransferReport | None = None
    started: bool = False
    start_steps: list[str] = field(default_factory=list)  # what --start did, step by step
    error: str | None = None
    seconds: float = 0.0
    transaction: TransactionReport | None = None  # what was kept or restored (our backend)
    warnings: list[str] = field(default_factory=list)  # e.g. PX4 will not arm with it

    @property
    def ok(self) -> bool:
        return self.error is None and self.mission is not None and self.mission.verified


def upload_all(
    targets: Sequence[UploadTarget],
    options: UploadOptions | None = None,
    *,
    on_event: EventSink | None = None,
) -> list[VehicleOutcome]:
    """Upload every target in parallel, verify each, optionally start; never raises per vehicle.

    A failure of one vehicle is recorded in its outcome (``error``) and does
    not stop the others. Ctrl-C (KeyboardInterrupt) cancels every transfer
    still running (each vehicle is sent OPERATION_CANCELLED); the outcomes
    then say "cancelled by Ctrl-C" and are returned as usual. Progress goes to
    ``on_event`` (see :class:`UploadEvent`); without it the upload is silent.
    """
    options = options or UploadOptions()
    emit = on_event or (lambda _event: None)
    outcomes = [VehicleOutcome(t) for t in targets]
    pool = LinkPool(options.signing_key)
    interrupt = Interrupt()

    def work(i: int) -> None:
        vehicle = targets[i].vehicle

        def report(phase: str, done: int, total: int) -> None:
            emit(UploadEvent(EventKind.PHASE, vehicle, phase, done, total))

        _run_one(outcomes[i], pool, options, report, interrupt)
        o = outcomes[i]
        emit(UploadEvent(EventKind.FINISHED, vehicle, ok=o.ok, text=o.error or ""))

    with ThreadPoolExecutor(max_workers=max(1, len(targets))) as executor:
        futures = [executor.submit(work, i) for i in range(len(targets))]
        try:
            while not all(f.done() for f in futures):
                time.sleep(0.05)
        except KeyboardInterrupt:
            # cancel the new lists, let each vehicle's previous one be put back
            interrupt.request("by Ctrl-C")
            if options.restore and options.backend == "ours":
                text = "Ctrl-C: putting back each vehicle's previous mission (again: stop)"
                emit(UploadEvent(EventKind.NOTICE, text=text))
            try:
                for f in futures:
                    f.result()
            except KeyboardInterrupt:
                pool.interrupt("by a second Ctrl-C")
                for f in futures:
                    f.result()
        finally:
            pool.close()
    return outcomes


def _run_one(
    outcome: VehicleOutcome,
    pool: LinkPool,
    options: UploadOptions,
    report: PhaseProgress,
    interrupt: Interrupt | None = None,
) -> None:
    """Upload one target (either backend) into ``outcome``; every error is recorded there."""
    target = outcome.target
    t0 = time.perf_counter()
    try:
        if options.backend == "mavsdk":
            from groundstation.mavsdk_backend import upload_target_mavsdk

            outcome.mission, outcome.fence = upload_target_mavsdk(target, options, report)
            outcome.started = options.start
            if options.start:
                report("start", 1, 1)  # it returns once started
        else:
            _run_ours(outcome, pool, options, report, interrupt)
    except (VehicleNotFound, LinkError) as exc:
        outcome.error = f"vehicle {target.vehicle}: {exc}"
    except MavplanError as exc:
        outcome.error = str(exc)
    except Exception as exc:  # a bug or an OS error must not take the other vehicles down
        outcome.error = f"vehicle {target.vehicle}: unexpected {type(exc).__name__}: {exc}"
    outcome.seconds = time.perf_counter() - t0


def _run_ours(
    outcome: VehicleOutcome,
    pool: LinkPool,
    options: UploadOptions,
    report: PhaseProgress,
    interrupt: Interrupt | None,
) -> None:
    """mavplan's own engine: checked, transactional, then started if asked (raises)."""
    target = outcome.target
    link = pool.get(target.connection)
    lists = [(MissionType.MISSION, target.items)]
    if target.fence is not None:
        lists.append((MissionType.FENCE, target.fence))

    def precheck(info) -> None:  # refuse every list before anything is sent
        for mission_type, items in lists:
            check_upload(
                items, info, mission_type, vehicle=target.vehicle, autopilot=options.autopilot
            )
        # PX4 stores a mission MIS_TKO_LAND_REQ rules out, then will not arm with it
        profile = resolve_profile(info, options.autopilot)
        to_send, _ = items_for_autopilot(target.items, profile, MissionType.MISSION)
        check = check_takeoff_landing(link, info, to_send, profile)
        if check is not None and check.problem is not None:
            text = check.message(f"vehicle {target.vehicle} (sysid {info.system_id})")
            if options.start:
                raise MissionNotFlyable(text)
            outcome.warnings.append(text)

    done = outcome.transaction = upload_transactionally(
        link,
        lists,
        system_id=target.system_id,
        vehicle=target.vehicle,
        timeouts=options.timeouts,
        restore=options.restore,
        on_phase=report,
        heartbeat_timeout=options.heartbeat_timeout,
        interrupt=interrupt,
        precheck=precheck,
        autopilot=options.autopilot,
    )
    outcome.mission = done.report(MissionType.MISSION)
    outcome.fence = done.report(MissionType.FENCE)
    if not done.ok:
        outcome.error = done.error
    elif options.start:
        _start(outcome, link, done.system_id, options, report, interrupt)


def _start(outcome, link, system_id: int, options: UploadOptions, report, interrupt) -> None:
    """Start a verified mission (--start), unless the upload was interrupted meanwhile."""
    target = outcome.target
    if interrupt is not None and interrupt.reason:
        outcome.error = (
            f"vehicle {target.vehicle}: new mission verified but not started "
            f"(cancelled {interrupt.reason})"
        )
        return
    report("start", 0, 1)
    outcome.start_steps = start_mission(
        link, system_id, outcome.mission, vehicle=target.vehicle, autopilot=options.autopilot
    )
    outcome.started = True
    report("start", 1, 1)


def raise_for_failures(outcomes: Sequence[VehicleOutcome]) -> None:
    """Raise UploadFailed naming every vehicle that did not end verified."""
    failed = [o for o in outcomes if not o.ok]
    if not failed:
        return
    if len(failed) == 1:
        raise UploadFailed(f"upload failed: {failed[0].error}")
    lines = "\n".join(f"  {o.error}" for o in failed)
    raise UploadFailed(f"upload failed for {len(failed)} of {len(outcomes)} vehicles:\n{lines}")
