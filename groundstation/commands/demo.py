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
@click.option(
    "--scenario",
    "scenario_path",
    type=click.Path(dir_okay=False),
    default=None,
    metavar="FILE",
    help="Fly this scenario instead (default: paper-4x12, or cmac-2x6-firmware with --firmware).",
)
@click.option(
    "--firmware",
    type=click.Path(file_okay=False),
    default=None,
    metavar="DIR",
    help="Fly on real SITL firmware instead of the simulator (an ArduPilot or PX4 build, "
    "as `mavplan sitl --firmware`).",
)
@click.option(
    "--defaults",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    metavar="FILE",
    help="With --firmware (ArduPilot): the parameter file.",
)
@click.option(
    "--speedup",
    type=click.FloatRange(min=0.1, max=2000),
    default=None,
    help="Simulated s per wall-clock s (default: the simulator's flight takes ~4 s; firmware x10).",
)
def command(
    out_dir: str,
    scenario_path: str | None,
    firmware: str | None,
    defaults: str | None,
    speedup: float | None,
) -> None:
    """Plan a scenario (paper-4x12), upload to simulated autopilots or real SITL firmware,
    fly every mission and report."""
    from groundstation.demo import DemoFailed, run_demo

    if defaults is not None and firmware is None:
        raise click.UsageError("--defaults goes with --firmware")
    report = run_demo(
        out_dir,
        scenario_path=scenario_path,
        speedup=speedup,
        echo=click.echo,
        firmware=firmware,
        defaults=defaults,
    )
    for line in report.lines():
        click.echo(line)
    if not report.ok:
        bad = ", ".join(v.vehicle for v in report.vehicles if not v.ok)
        raise DemoFailed(f"demo: vehicle(s) {bad} did not fly their missions as planned")
