"""`mavplan convert` (placeholder until its issue lands)."""

from __future__ import annotations

import click


@click.command("convert", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def command(args: tuple[str, ...]) -> None:
    """Not implemented yet."""
    raise click.ClickException("mavplan convert is not implemented yet")
