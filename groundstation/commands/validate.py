"""`mavplan validate SCENARIO`: check a scenario and print a summary."""

from __future__ import annotations

import click

from planner.load import load_scenario


@click.command("validate")
@click.argument("scenarios", nargs=-1, required=True, type=click.Path(dir_okay=False))
def command(scenarios: tuple[str, ...]) -> None:
    """Check SCENARIO files; print a summary, or every problem and exit 1."""
    from groundstation.summary import print_summary

    for path in scenarios:
        print_summary(load_scenario(path))
