"""`mavplan sitl`: run simulated autopilots until Ctrl-C (or --duration)."""

from __future__ import annotations

import sys

import click

from sitl_mock.faults import Faults, parse_nack, read_signing_key
from sitl_mock.fleet import Fleet, serve
from sitl_mock.vehicle import VehicleConfig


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
@click.option("--speedup", default=1.0, show_default=True, help="Simulated s per wall-clock s.")
@click.option(
    "--autopilot",
    type=click.Choice(["ardupilot", "px4"]),
    default="ardupilot",
    show_default=True,
    help="Heartbeat identity and the seq-0 rule (ArduPilot: seq 0 is home).",
)
@click.option("--speed", default=200.0, show_default=True, help="Airspeed, m/s.")
@click.option("--turn-rate", default=6.0, show_default=True, help="Max turn rate, deg/s.")
@click.option("--capacity", default=20000, show_default=True, help="Items per mission type.")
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
    help="Require MAVLink 2 signing with this key (32 bytes, 64 hex digits or a passphrase).",
)
@click.option("--seed", default=0, show_default=True, help="Seed of the fault randomness.")
@click.option("--duration", type=float, default=None, help="Stop after S seconds.")
def command(
    vehicles: int,
    base_port: int,
    speedup: float,
    autopilot: str,
    speed: float,
    turn_rate: float,
    capacity: int,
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
) -> None:
    """Run simulated autopilots; connect with udpout:127.0.0.1:PORT."""
    faults = Faults(
        loss=loss,
        delay=delay,
        duplicate=duplicate,
        reorder=reorder,
        nack=parse_nack(nack) if nack else None,
        silent=silent,
        silent_after=silent_after,
        reboot_after=reboot_after,
        signing_key=read_signing_key(signing_key) if signing_key else None,
        seed=seed,
    )
    config = VehicleConfig(
        autopilot=autopilot,
        speed=speed,
        max_turn_rate=turn_rate,
        capacity=capacity,
        legacy_requests=legacy_requests,
        speedup=speedup,
        faults=faults,
    )
    fleet = Fleet(vehicles, base_port=base_port, config=config, on_event=_print_event)
    fleet.start()
    for k in range(1, vehicles + 1):
        click.echo(f"vehicle {k}: {autopilot} sysid {k} on udp 127.0.0.1:{fleet.port(k)}")
    serve(fleet, duration)
