"""`mavplan sitl --firmware DIR`: real SITL firmware as the fleet, until Ctrl-C."""

from __future__ import annotations

import signal
import sys
import time

import click

from sitl_firmware import FirmwareFleet, find_firmware
from sitl_firmware.detect import ARDUPILOT
from sitl_firmware.scenario import count_specs, scenario_specs

# Options that shape our simulator only; with --firmware they would silently do nothing.
_SIMULATOR_ONLY = (
    "base_port",
    "autopilot",
    "speed",
    "turn_rate",
    "capacity",
    "legacy_requests",
    "loss",
    "delay",
    "duplicate",
    "reorder",
    "nack",
    "silent",
    "silent_after",
    "reboot_after",
    "signing_key",
    "seed",
)


def simulator_only_options(ctx: click.Context) -> list[str]:
    """The simulator-only options given on the command line, as --names."""
    return [
        "--" + name.replace("_", "-")
        for name in _SIMULATOR_ONLY
        if ctx.get_parameter_source(name) != click.core.ParameterSource.DEFAULT
    ]


def _frame(kind: str, frame: str) -> str:
    if kind == ARDUPILOT:
        return frame
    return "airplane" if frame == "plane" else "quad"


def _on_sigterm(signum, frame) -> None:
    raise KeyboardInterrupt  # stop the fleet in the finally below, as Ctrl-C does


def run_firmware(
    directory: str,
    vehicles: int,
    scenario: str | None,
    speedup: float,
    defaults: str | None,
    frame: str,
    duration: float | None,
) -> None:
    """Start the firmware fleet, print how to connect to each vehicle, serve until
    ``duration`` passes or Ctrl-C / SIGTERM, then stop every process started."""
    firmware = find_firmware(directory)
    fw_frame = _frame(firmware.kind, frame)
    if scenario:
        from planner.load import load_scenario

        specs = scenario_specs(load_scenario(scenario), firmware, fw_frame)
    else:
        if not 1 <= vehicles <= 20:
            raise click.BadParameter("with --firmware, 1..20 vehicles", param_hint="--vehicles")
        specs = count_specs(vehicles, firmware, fw_frame)
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    fleet = FirmwareFleet(firmware, specs, speedup=speedup, defaults=defaults, on_status=_status)
    try:
        click.echo(
            f"starting {len(specs)} {firmware.label()} {fw_frame} firmware vehicle(s) "
            f"from {firmware.root} at x{speedup:g}"
        )
        fleet.start()
        for v in fleet.vehicles:
            params = " ".join(f"{k}={val:g}" for k, val in v.spec.params.items())
            click.echo(
                f"vehicle {v.spec.vehicle}: {firmware.label()} sysid {v.spec.sysid} pid {v.pid}: "
                f"--to {v.spec.vehicle}={v.connection}" + (f" ({params})" if params else "")
            )
        click.echo("ready to arm; Ctrl-C stops every vehicle")
        sys.stdout.flush()
        deadline = None if duration is None else time.monotonic() + duration
        while deadline is None or time.monotonic() < deadline:
            dead = [v for v in fleet.vehicles if v.process.poll() is not None]
            if dead:
                v = dead[0]
                tail = v.log_tail()
                raise click.ClickException(
                    f"vehicle {v.spec.vehicle}: firmware exited with code "
                    f"{v.process.returncode}" + (f": {tail}" if tail else "")
                )
            time.sleep(0.2)
    finally:
        fleet.stop()
        signal.signal(signal.SIGTERM, previous)


def _status(text: str) -> None:
    click.echo(text, err=True)
