"""`mavplan clear CONNECTION`: erase a vehicle's mission, fence, rally points or all three."""

from __future__ import annotations

import click

from groundstation.commands._options import autopilot_option, heartbeat_wait, link_options
from groundstation.link import Link
from groundstation.protocol.timing import Timeouts
from groundstation.transfer import clear_mission, resolve_profile
from mavproto.items import MissionType
from mavproto.signing import load_signing_key

TYPES = {
    "mission": MissionType.MISSION,
    "fence": MissionType.FENCE,
    "rally": MissionType.RALLY,
    "all": MissionType.ALL,
}


@click.command("clear")
@click.argument("connection")
@click.option(
    "--type",
    "kind",
    type=click.Choice(list(TYPES)),
    default="mission",
    show_default=True,
    help="Which list to clear: the mission, the geofence, the rally points or all three.",
)
@autopilot_option
@link_options(system_id=True)
def command(
    connection: str,
    kind: str,
    system_id: int | None,
    signing_key: str | None,
    timeout: float | None,
    retries: int | None,
    autopilot: str | None,
) -> None:
    """Clear a vehicle's list (MISSION_CLEAR_ALL) and wait for its ACK.

    --autopilot only changes the name reported; clearing is the same for all.
    """
    timeouts = Timeouts.for_link(timeout, retries)
    with Link(connection, signing_key=load_signing_key(signing_key)) as link:
        info = clear_mission(
            link,
            TYPES[kind],
            system_id=system_id,
            timeouts=timeouts,
            heartbeat_timeout=heartbeat_wait(timeout, timeouts),
        )
    name = autopilot or resolve_profile(info).name
    click.echo(f"vehicle {info.system_id} ({name}): {kind} cleared")
