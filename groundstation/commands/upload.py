"""`mavplan upload DIR_OR_FILE`: every vehicle in parallel, verified, with a summary.

The progress display and the summary table are drawn here, from what
:func:`groundstation.upload.upload_all` reports and returns.
"""

from __future__ import annotations

from collections.abc import Sequence

import click
from rich.console import Console
from rich.table import Table

from groundstation.commands._options import autopilot_option, heartbeat_wait, link_options
from groundstation.console import UploadProgress, plain
from groundstation.console import console as make_console
from groundstation.protocol.timing import Timeouts
from groundstation.targets import UploadOptions, parse_to, targets_from_path
from groundstation.transfer import HOME_DROPPED, HOME_KEPT
from groundstation.upload import VehicleOutcome, raise_for_failures, upload_all
from mavproto.signing import load_signing_key


@click.command("upload")
@click.argument("path", type=click.Path(exists=True))
@click.option(
    "--to",
    "to",
    multiple=True,
    metavar="ID=CONNECTION",
    help="Connection of a vehicle, e.g. 1=udpout:127.0.0.1:14550 (repeat per vehicle).",
)
@click.option("--fence", is_flag=True, help="Also upload the no-fly zones as FENCE polygons.")
@click.option("--start", is_flag=True, help="After verification, set the first item and start.")
@click.option(
    "--no-restore",
    is_flag=True,
    help="Do not read each vehicle's lists first nor put them back if an upload fails.",
)
@click.option(
    "--backend",
    type=click.Choice(["ours", "mavsdk"]),
    default="ours",
    show_default=True,
    help="Transfer engine: mavplan's own, or MAVSDK's MissionRaw.",
)
@autopilot_option
@link_options(system_id=False)
def command(
    path: str,
    to: tuple[str, ...],
    fence: bool,
    start: bool,
    no_restore: bool,
    backend: str,
    signing_key: str | None,
    timeout: float | None,
    retries: int | None,
    autopilot: str | None,
) -> None:
    """Upload a plan directory (or one .waypoints/.plan file) to every vehicle and verify it."""
    targets = targets_from_path(path, parse_to(to), fence=fence)
    timeouts = Timeouts.for_link(timeout, retries)
    options = UploadOptions(
        backend=backend,
        signing_key=load_signing_key(signing_key),
        timeouts=timeouts,
        start=start,
        restore=not no_restore,
        heartbeat_timeout=heartbeat_wait(timeout, timeouts),
        autopilot=autopilot,
    )
    errors = make_console(stderr=True)
    with UploadProgress(errors, [t.vehicle for t in targets]) as progress:
        outcomes = upload_all(targets, options, on_event=progress)
    console = make_console()
    console.print(summary_table(outcomes))
    print_notes(console, outcomes)
    raise_for_failures(outcomes)


def print_notes(console: Console, outcomes: Sequence[VehicleOutcome]) -> None:
    """Below the table: the home rule, repeated-item answers, notes and --start's steps."""
    rules = sorted({o.mission.home_rule for o in outcomes if o.mission is not None})
    for rule in rules:
        console.print(plain(f"home: {rule}"), highlight=False)
    for o in outcomes:
        vid = o.target.vehicle
        for what, report in (("mission", o.mission), ("fence", o.fence)):
            if report is None:
                continue
            if report.invalid_sequence:
                console.print(
                    plain(
                        f"vehicle {vid}: {what}: {report.invalid_sequence} "
                        "MAV_MISSION_INVALID_SEQUENCE answers to repeated items (not errors)"
                    ),
                    highlight=False,
                )
            for note in report.notes:
                console.print(plain(f"vehicle {vid}: {what}: {note}"), highlight=False)
        for warning in o.warnings:
            console.print(plain(f"warning: {warning}"), highlight=False)
        for step in o.start_steps:
            console.print(plain(f"vehicle {vid}: start: {step}"), highlight=False)


# -- the summary table ------------------------------------------------------------------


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
