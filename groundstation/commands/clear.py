"""`mavplan clear` (placeholder until its issue lands)."""

from __future__ import annotations

import click


@click.command("clear", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def command(args: tuple[str, ...]) -> None:
    """Not implemented yet."""
    raise click.ClickException("mavplan clear is not implemented yet")
