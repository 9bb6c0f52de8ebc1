"""`mavplan demo`: plan the paper's scenario, upload to simulated vehicles, fly, report."""

from __future__ import annotations

import click


@click.command("demo")
@click.option(
    "--out",
    "out_dir",
    default="mavplan-demo",
    show_default=True,
    type=click.Path(file_okay=False),
    help="Directory for the plan files, flown.png and report.json.",
)
def command(out_dir: str) -> None:
    """Plan paper-4x12, upload to simulated autopilots, fly every mission and report."""
    from groundstation.demo import DemoFailed, run_demo

    report = run_demo(out_dir, echo=click.echo)
    for line in report.lines():
        click.echo(line)
    if not report.ok:
        bad = ", ".join(v.vehicle for v in report.vehicles if not v.ok)
        raise DemoFailed(f"demo: vehicle(s) {bad} did not fly their missions as planned")
