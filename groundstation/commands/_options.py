"""Options shared by the commands that talk to vehicles."""

from __future__ import annotations

from collections.abc import Callable

import click

from groundstation.protocol.timing import Timeouts

SIGNING_KEY_HELP = (
    "MAVLink 2 signing key: a 32-byte file, 64 hex digits or a passphrase "
    "(default: $MAVPLAN_SIGNING_KEY); a value that looks like a path must be an existing file."
)


#: Bounds of --timeout (seconds) and --retries: beyond them a transfer would wait for ever.
MAX_TIMEOUT_S = 600.0
MAX_RETRIES = 100


def _check_timeout(ctx: click.Context, param: click.Parameter, value: float | None):
    # FloatRange lets NaN through (every comparison with it is false): check by hand.
    if value is not None and not (0 < value <= MAX_TIMEOUT_S):
        raise click.BadParameter(f"must be a number of seconds in (0, {MAX_TIMEOUT_S:g}]")
    return value


def link_options(*, system_id: bool) -> Callable[[Callable], Callable]:
    """--signing-key, --timeout and --retries (and --system-id for one-vehicle commands)."""

    def decorate(fn: Callable) -> Callable:
        fn = click.option(
            "--retries",
            type=click.IntRange(0, MAX_RETRIES),
            help="Retries after a timeout (default 5).",
        )(fn)
        fn = click.option(
            "--timeout",
            type=float,
            callback=_check_timeout,
            help="Seconds to wait for an answer before resending (default 1.5); "
            "a transfer gives up after (retries + 1) times this without progress.",
        )(fn)
        fn = click.option("--signing-key", metavar="FILE", help=SIGNING_KEY_HELP)(fn)
        if system_id:
            fn = click.option(
                "--system-id",
                type=click.IntRange(1, 255),
                help="Target system (default: the first vehicle heard).",
            )(fn)
        return fn

    return decorate


def autopilot_option(fn: Callable) -> Callable:
    """--autopilot NAME: the autopilot profile to use instead of the one the HEARTBEAT says."""
    from mavproto.profiles import PROFILES

    return click.option(
        "--autopilot",
        type=click.Choice(list(PROFILES)),
        help="Autopilot profile (default: from the vehicle's HEARTBEAT: autopilot and type).",
    )(fn)


def heartbeat_wait(timeout: float | None, timeouts: Timeouts) -> float:
    """How long to wait for a vehicle's first HEARTBEAT (sent at 1 Hz).

    10 s by default; with ``--timeout``, as long as a transfer would wait for a
    silent vehicle (at least 3 s, so one lost heartbeat is not fatal).
    """
    return 10.0 if timeout is None else max(3.0, timeouts.give_up_after())
