"""`mavplan sitl` (also `python -m sitl_mock`): run simulated autopilots until Ctrl-C."""

from __future__ import annotations

import sys
from dataclasses import replace

import click

from mavproto.signing import load_signing_key
from planner.errors import MavplanError
from sitl_mock.faults import Faults, parse_nack
from sitl_mock.fleet import Fleet, serve
from sitl_mock.vehicle import AUTOPILOT_ALIASES, AUTOPILOTS, VehicleConfig, autopilot_name


def scenario_configs(path: str, base: VehicleConfig) -> list[VehicleConfig]:
    """One configuration per scenario vehicle: its start (home), heading, speed, turn rate,
    guidance, autopilot (when the scenario names one) and system id; the rest from ``base``."""
    from planner.load import load_scenario

    scenario = load_scenario(path)
    configs = []
    for k, v in enumerate(scenario.vehicles, start=1):
        lat, lon = scenario.frame.to_geodetic(*v.position)
        sysid = getattr(v, "system_id", None)
        if sysid is None:
            sysid = int(v.id) if str(v.id).isdigit() and 1 <= int(v.id) <= 255 else k
        configs.append(
            replace(
                base,
                autopilot=getattr(v, "autopilot", None) or base.autopilot,
                sysid=sysid,
                home=(float(lat), float(lon), float(scenario.origin.alt)),
                heading=v.heading,
                speed=v.speed,
                max_turn_rate=v.max_turn_rate,
                guidance=v.guidance,
                acceptance_radius=v.guidance.wp_radius,
            )
        )
    return configs


def _firmware_instead(vehicles, scenario, speedup, duration, firmware, defaults, frame) -> bool:
    """Check the options that pick real firmware; run it (until stopped) if asked for:
    True when it ran."""
    ctx = click.get_current_context()
    default = click.core.ParameterSource.DEFAULT
    if scenario and ctx.get_parameter_source("vehicles") != default:
        raise click.UsageError("--vehicles and --scenario exclude each other")
    if firmware is None:
        if defaults is not None or ctx.get_parameter_source("frame") != default:
            raise click.UsageError("--defaults and --frame go with --firmware")
        return False
    from sitl_mock.firmware_cli import run_firmware, simulator_only_options

    given = simulator_only_options(ctx)
    if given:
        raise click.UsageError(
            f"{', '.join(given)} simulate(s) our autopilot model; not with --firmware"
        )
    run_firmware(firmware, vehicles, scenario, speedup, defaults, frame, duration)
    return True


def _print_event(event) -> None:
    click.echo(str(event))
    sys.stdout.flush()  # events come from the fleet's thread; show them as they happen


@click.command("sitl")
@click.option("--vehicles", "-n", default=1, show_default=True, help="Number of vehicles.")
@click.option(
    "--base-port",
    default=14550,
    show_default=True,
    help="Vehicle k listens on UDP 127.0.0.1:BASE_PORT+k-1.",
)
@click.option(
    "--scenario",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    help="One vehicle per scenario vehicle, with its start, heading, speed, turn rate, "
    "guidance and system id.",
)
@click.option("--speedup", default=1.0, show_default=True, help="Simulated s per wall-clock s.")
@click.option(
    "--autopilot",
    type=click.Choice([*AUTOPILOTS, *AUTOPILOT_ALIASES], case_sensitive=False),
    default="ardupilot-plane",
    show_default=True,
    help="The autopilot profile simulated (storage, protocol, heartbeat); ardupilot is "
    "ardupilot-plane.",
)
@click.option("--speed", default=200.0, show_default=True, help="Airspeed, m/s.")
@click.option("--turn-rate", default=6.0, show_default=True, help="Max turn rate, deg/s.")
@click.option(
    "--capacity", type=int, default=None, help="Items per mission type (default: the profile's)."
)
@click.option("--legacy-requests", is_flag=True, help="Request items with MISSION_REQUEST.")
@click.option("--loss", default=0.0, help="Probability of losing each datagram, each way.")
@click.option("--delay", default=0.0, help="Seconds added to every outgoing datagram.")
@click.option("--duplicate", default=0.0, help="Probability of sending a datagram twice.")
@click.option("--reorder", default=0.0, help="Probability of swapping a datagram with the next.")
@click.option("--nack", default=None, metavar="CODE@K", help="Reject every upload at item K.")
@click.option("--silent", is_flag=True, help="Never answer anything.")
@click.option("--silent-after", type=int, default=None, help="Go silent after N messages.")
@click.option("--reboot-after", type=float, default=None, help="Reboot once after S seconds.")
@click.option(
    "--signing-key",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    help="Require MAVLink 2 signing with this key file (read as `upload --signing-key` "
    "reads it: 32 bytes, 64 hex digits or a passphrase).",
)
@click.option("--seed", default=0, show_default=True, help="Seed of the fault randomness.")
@click.option("--duration", type=float, default=None, help="Stop after S seconds.")
@click.option(
    "--firmware",
    type=click.Path(file_okay=False),
    default=None,
    metavar="DIR",
    help="Run real SITL firmware instead of the simulator: an ArduPilot build (arduplane / "
    "arducopter, e.g. ../shared/ardupilot or build/sitl/bin) or PX4 (bin/px4 and etc/, e.g. "
    "../shared/px4 or build/px4_sitl_default), one process per vehicle.",
)
@click.option(
    "--defaults",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    metavar="FILE",
    help="With --firmware (ArduPilot): the parameter file (default: plane.parm / copter.parm "
    "beside the firmware or in its source tree).",
)
@click.option(
    "--frame",
    type=click.Choice(["plane", "copter"]),
    default="plane",
    show_default=True,
    help="With --firmware: fly the fixed-wing firmware (arduplane, PX4 sihsim_airplane) or "
    "the multicopter (arducopter, PX4 sihsim_quadx).",
)
def command(
    vehicles: int,
    base_port: int,
    scenario: str | None,
    speedup: float,
    autopilot: str,
    speed: float,
    turn_rate: float,
    capacity: int | None,
    legacy_requests: bool,
    loss: float,
    delay: float,
    duplicate: float,
    reorder: float,
    nack: str | None,
    silent: bool,
    silent_after: int | None,
    reboot_after: float | None,
    signing_key: str | None,
    seed: int,
    duration: float | None,
    firmware: str | None,
    defaults: str | None,
    frame: str,
) -> None:
    """Run simulated autopilots; connect with udpout:127.0.0.1:PORT.

    With --firmware DIR, run real ArduPilot or PX4 SITL firmware instead, one process per
    vehicle, and print the --to connection of each."""
    if _firmware_instead(vehicles, scenario, speedup, duration, firmware, defaults, frame):
        return
    faults = Faults(
        loss=loss, delay=delay, duplicate=duplicate, reorder=reorder, seed=seed,
        nack=parse_nack(nack) if nack else None,
        silent=silent, silent_after=silent_after, reboot_after=reboot_after,
        signing_key=load_signing_key(signing_key) if signing_key else None,
    )  # fmt: skip
    base = VehicleConfig(
        autopilot=autopilot_name(autopilot.lower()),
        speed=speed,
        max_turn_rate=turn_rate,
        capacity=capacity,
        legacy_requests=legacy_requests,
        speedup=speedup,
        faults=faults,
    )
    configs = scenario_configs(scenario, base) if scenario else [base] * vehicles
    fleet = Fleet(len(configs), base_port=base_port, config=configs, on_event=_print_event)
    fleet.start()
    for k, vehicle in enumerate(fleet.vehicles, start=1):
        c = vehicle.config
        click.echo(
            f"vehicle {k}: {c.autopilot} sysid {vehicle.sysid} on udp 127.0.0.1:{fleet.port(k)}"
            f" ({c.speed:g} m/s, {c.max_turn_rate:g} deg/s)"
        )
    serve(fleet, duration)


def main(argv: list[str] | None = None) -> None:
    """`python -m sitl_mock`: the same command, errors as one line."""
    try:
        command.main(argv, prog_name="python -m sitl_mock", standalone_mode=False)
    except MavplanError as exc:
        click.echo(f"Error: {exc}", err=True)
        sys.exit(1)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except (KeyboardInterrupt, click.Abort):
        sys.exit(130)
