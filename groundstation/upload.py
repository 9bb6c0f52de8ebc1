"""Upload many vehicles at once: verified, with a progress bar each and a summary.

Each vehicle runs in its own worker thread (the transfers spend their time
waiting for the vehicle, so 10 vehicles take about as long as one); vehicles
behind the same connection string share one :class:`~groundstation.link.Link`.
Uploads are transactional (:mod:`groundstation.transaction`): a vehicle
whose new mission does not end verified gets its previous one back. Ctrl-C
cancels every transfer still running (OPERATION_CANCELLED to each vehicle)
and restores; a second Ctrl-C abandons the restores. :func:`raise_for_failures`
turns any failure into one MavplanError that names the vehicles and why.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from groundstation.link import LinkPool
from groundstation.protocol.results import LinkError, VehicleNotFound

# What to upload lives in groundstation.targets; these names are importable from here too.
from groundstation.targets import UploadInputError as UploadInputError
from groundstation.targets import UploadOptions as UploadOptions
from groundstation.targets import UploadTarget as UploadTarget
from groundstation.targets import parse_to as parse_to
from groundstation.targets import planned_system_id as planned_system_id
from groundstation.targets import targets_from_path as targets_from_path
from groundstation.transaction import Interrupt, TransactionReport, upload_transactionally
from groundstation.transfer import (
    HOME_DROPPED,
    HOME_KEPT,
    TransferReport,
    check_upload,
    start_mission,
)
from mavproto.items import MissionType
from planner.errors import MavplanError

PhaseProgress = Callable[[str, int, int], None]  # (phase, done, total)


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

    @property
    def ok(self) -> bool:
        return self.error is None and self.mission is not None and self.mission.verified


def upload_all(
    targets: Sequence[UploadTarget],
    options: UploadOptions | None = None,
    *,
    console: Console | None = None,
    show_progress: bool = True,
) -> list[VehicleOutcome]:
    """Upload every target in parallel, verify each, optionally start; never raises per vehicle.

    A failure of one vehicle is recorded in its outcome (``error``) and does
    not stop the others. Ctrl-C (KeyboardInterrupt) cancels every transfer
    still running (each vehicle is sent OPERATION_CANCELLED); the outcomes
    then say "cancelled by Ctrl-C" and are returned as usual.
    """
    options = options or UploadOptions()
    console = console or Console(stderr=True)
    outcomes = [VehicleOutcome(t) for t in targets]
    pool = LinkPool(options.signing_key)
    interrupt = Interrupt()
    progress = Progress(
        TextColumn("[bold]{task.fields[vehicle]:>6}[/bold] {task.description:<8}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        disable=not show_progress,
    )
    tasks = [progress.add_task("waiting", total=None, vehicle=t.vehicle) for t in targets]

    def work(i: int) -> None:
        task = tasks[i]

        def report(phase: str, done: int, total: int) -> None:
            progress.update(task, description=phase, completed=done, total=total or None)

        _run_one(outcomes[i], pool, options, report, interrupt)
        progress.update(task, description="ok" if outcomes[i].ok else "FAILED")

    with progress, ThreadPoolExecutor(max_workers=max(1, len(targets))) as executor:
        futures = [executor.submit(work, i) for i in range(len(targets))]
        try:
            while not all(f.done() for f in futures):
                time.sleep(0.05)
        except KeyboardInterrupt:
            # cancel the new lists, let each vehicle's previous one be put back
            interrupt.request("by Ctrl-C")
            if options.restore and options.backend == "ours":
                console.print("Ctrl-C: putting back each vehicle's previous mission (again: stop)")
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
    target = outcome.target
    t0 = time.perf_counter()
    try:
        if options.backend == "mavsdk":
            from groundstation.mavsdk_backend import upload_target_mavsdk

            outcome.mission, outcome.fence = upload_target_mavsdk(target, options, report)
            outcome.started = options.start
        else:
            link = pool.get(target.connection)
            lists = [(MissionType.MISSION, target.items)]
            if target.fence is not None:
                lists.append((MissionType.FENCE, target.fence))

            def precheck(info) -> None:  # refuse every list before anything is sent
                for mission_type, items in lists:
                    check_upload(
                        items,
                        info,
                        mission_type,
                        vehicle=target.vehicle,
                        autopilot=options.autopilot,
                    )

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
            sysid = done.system_id
            if not done.ok:
                outcome.error = done.error
            elif options.start and interrupt is not None and interrupt.reason:
                outcome.error = (
                    f"vehicle {target.vehicle}: new mission verified but not started "
                    f"(cancelled {interrupt.reason})"
                )
            elif options.start:
                report("start", 0, 1)
                outcome.start_steps = start_mission(
                    link,
                    sysid,
                    outcome.mission,
                    vehicle=target.vehicle,
                    autopilot=options.autopilot,
                )
                outcome.started = True
    except (VehicleNotFound, LinkError) as exc:
        outcome.error = f"vehicle {target.vehicle}: {exc}"
    except MavplanError as exc:
        outcome.error = str(exc)
    except Exception as exc:  # a bug or an OS error must not take the other vehicles down
        outcome.error = f"vehicle {target.vehicle}: unexpected {type(exc).__name__}: {exc}"
    outcome.seconds = time.perf_counter() - t0


def summary_table(outcomes: Sequence[VehicleOutcome]) -> Table:
    """vehicle, connection, autopilot, items, home rule, fence, verified, time, error."""
    table = Table(title="upload", title_justify="left")
    table.add_column("vehicle")
    table.add_column("connection", no_wrap=True)
    for col in ("autopilot", "items", "home", "fence", "verified", "time s"):
        table.add_column(col)
    table.add_column("error", overflow="fold", ratio=1)
    for o in outcomes:
        m = o.mission
        table.add_row(
            o.target.vehicle,
            o.target.connection,
            m.autopilot if m else "-",
            str(m.items) if m else str(len(o.target.items)),
            _short_home(m.home_rule) if m else "-",
            "-" if o.target.fence is None else (str(o.fence.items) if o.fence else "failed"),
            ("yes" + (", started" if o.started else "")) if o.ok else _not_verified(o),
            f"{o.seconds:.2f}",
            _short_error(o.error),
        )
    return table


def _not_verified(o: VehicleOutcome) -> str:
    """ "NO", and whether the previous lists were put back (the error says it in full)."""
    restored = [lst.restored for lst in o.transaction.lists] if o.transaction else []
    if restored and all(r is not False for r in restored) and any(restored):
        return "NO, old restored"
    return "NO"


def _short_error(error: str | None, width: int = 48) -> str:
    """The error in a table cell, cut to ``width`` (the full text follows the table)."""
    if not error:
        return ""
    text = error.split("): ", 1)[-1]  # the vehicle is in the first column already
    return text if len(text) <= width else text[: width - 1] + "…"


def _short_home(rule: str) -> str:
    """The home rule in a table cell: "seq 0" (kept as seq 0) or "dropped" (line 0 not sent)."""
    if rule.startswith(HOME_KEPT):
        return "seq 0"
    if rule.startswith(HOME_DROPPED):
        return "dropped"
    return rule


def raise_for_failures(outcomes: Sequence[VehicleOutcome]) -> None:
    """Raise UploadFailed naming every vehicle that did not end verified."""
    failed = [o for o in outcomes if not o.ok]
    if not failed:
        return
    if len(failed) == 1:
        raise UploadFailed(f"upload failed: {failed[0].error}")
    lines = "\n".join(f"  {o.error}" for o in failed)
    raise UploadFailed(f"upload failed for {len(failed)} of {len(outcomes)} vehicles:\n{lines}")
