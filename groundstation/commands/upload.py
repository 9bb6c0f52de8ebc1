"""`mavplan upload DIR_OR_FILE`: every vehicle in parallel, verified, with a summary."""

from __future__ import annotations

import click

from groundstation.commands._options import autopilot_option, heartbeat_wait, link_options
from groundstation.console import console as make_console
from groundstation.protocol.timing import Timeouts
from groundstation.upload import (
    UploadOptions,
    parse_to,
    raise_for_failures,
    summary_table,
    targets_from_path,
    upload_all,
)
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
    console = make_console()
    outcomes = upload_all(targets, options, console=make_console(stderr=True))
    console.print(summary_table(outcomes))
    rules = sorted({o.mission.home_rule for o in outcomes if o.mission is not None})
    for rule in rules:
        console.print(f"home: {rule}")
    for o in outcomes:
        for report in (o.mission, o.fence):
            if report is None:
                continue
            what = "mission" if report is o.mission else "fence"
            if report.invalid_sequence:
                console.print(
                    f"vehicle {o.target.vehicle}: {what}: {report.invalid_sequence} "
                    "MAV_MISSION_INVALID_SEQUENCE answers to repeated items (not errors)"
                )
            for note in report.notes:
                console.print(f"vehicle {o.target.vehicle}: {what}: {note}")
        for step in o.start_steps:
            console.print(f"vehicle {o.target.vehicle}: start: {step}")
    raise_for_failures(outcomes)
