"""`mavplan download CONNECTION -o FILE`: read a vehicle's mission, fence or rally points."""

from __future__ import annotations

import click

from groundstation.commands._options import autopilot_option, heartbeat_wait, link_options
from groundstation.formats.atomic_file import check_output_file
from groundstation.formats.registry import (
    MissionDocument,
    format_for,
    known_extensions,
    write_mission,
)
from groundstation.formats.waypoints import MissionFileError
from groundstation.link import Link
from groundstation.protocol.timing import Timeouts
from groundstation.transfer import as_file_items, download_mission, resolve_profile
from mavproto.items import MissionType
from mavproto.signing import load_signing_key

TYPES = {"mission": MissionType.MISSION, "fence": MissionType.FENCE, "rally": MissionType.RALLY}


@click.command("download")
@click.argument("connection")
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(),
    help=f"The file to write; its extension picks the format ({known_extensions()}).",
)
@click.option(
    "--type",
    "kind",
    type=click.Choice(list(TYPES)),
    default="mission",
    show_default=True,
    help="Which list to download: the mission, the geofence or the rally points.",
)
@autopilot_option
@link_options(system_id=True)
def command(
    connection: str,
    output: str,
    kind: str,
    system_id: int | None,
    signing_key: str | None,
    timeout: float | None,
    retries: int | None,
    autopilot: str | None,
) -> None:
    """Download a vehicle's list into a .waypoints (QGC WPL 110) or .plan file.

    The extension of --output picks the format. A mission file gets home at
    line 0 (ArduPilot's seq 0; for other autopilots a home line at the first
    item's position); the autopilot is the HEARTBEAT's unless --autopilot names
    its profile. Fence and rally lists are written as they are, without a home
    line, to a .waypoints file only.
    """
    fmt = format_for(output)  # an unknown extension: refused before the transfer
    if kind != "mission" and fmt.extension != ".waypoints":
        raise MissionFileError(
            f"{output}: a {kind} list is written as raw items to a .waypoints file only"
        )
    check_output_file(output)  # before the transfer, not after it
    timeouts = Timeouts.for_link(timeout, retries)
    with Link(connection, signing_key=load_signing_key(signing_key)) as link:
        items, info = download_mission(
            link,
            TYPES[kind],
            system_id=system_id,
            timeouts=timeouts,
            heartbeat_timeout=heartbeat_wait(timeout, timeouts),
        )
    if TYPES[kind] == MissionType.MISSION:
        items = as_file_items(items, resolve_profile(info, autopilot))
    write_mission(output, MissionDocument(tuple(items)))
    click.echo(
        f"vehicle {info.system_id} ({info.autopilot_name}): {len(items)} {kind} items -> {output}"
    )
