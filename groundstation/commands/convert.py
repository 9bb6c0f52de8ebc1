"""`mavplan convert IN OUT`: a mission between `.waypoints` and `.plan`, by extension."""

from __future__ import annotations

import click

from groundstation.formats.convert import convert_mission


@click.command("convert")
@click.argument("source", type=click.Path(dir_okay=False))
@click.argument("target", type=click.Path(dir_okay=False))
def command(source: str, target: str) -> None:
    """Convert the mission in SOURCE to TARGET (.waypoints <-> .plan, by extension)."""
    result = convert_mission(source, target)
    click.echo(f"{result.target}: {result.items} items (home included) from {result.source}")
    for what in result.dropped:
        click.echo(f"note: {what} not written: a .waypoints file holds the mission only", err=True)
