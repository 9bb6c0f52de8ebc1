"""`mavplan validate SCENARIO...`: check scenarios and print a summary of each."""

from __future__ import annotations

import click

from planner.errors import ScenarioError
from planner.load import load_scenario


@click.command("validate")
@click.argument("scenarios", nargs=-1, required=True, type=click.Path(dir_okay=True))
def command(scenarios: tuple[str, ...]) -> None:
    """Check SCENARIO files; print a summary of each, or every problem and exit 1."""
    from groundstation.summary import print_summary

    failed = 0
    for path in scenarios:
        try:
            scenario = load_scenario(path)
        except ScenarioError as exc:
            failed += 1
            click.echo(f"Error: {exc}", err=True)
            continue
        print_summary(scenario)
    if failed:
        raise SystemExit(1)
