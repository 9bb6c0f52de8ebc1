"""`mavplan sitl`: the simulator's own command (:mod:`sitl_mock.cli`), one definition.

The ground station only adds to its ``--nack`` check: a code that is not a
MAV_MISSION_RESULT is refused with the list of valid ones (names and numbers),
so the operator need not look them up.
"""

from __future__ import annotations

import click

from sitl_mock.cli import command
from sitl_mock.faults import FaultSpecError, mavlink, parse_nack

__all__ = ["command"]


def valid_nack_codes() -> str:
    """``"ERROR (1), UNSUPPORTED_FRAME (2), ..."``: every error code --nack accepts, by name."""
    codes = mavlink.enums["MAV_MISSION_RESULT"]
    return ", ".join(
        f"{e.name.removeprefix('MAV_MISSION_')} ({code})"
        for code, e in sorted(codes.items())
        # parse_nack's own bound (ACCEPTED is no rejection); ENUM_END is no code at all
        if 1 <= code <= 255 and not e.name.endswith("ENUM_END")
    )


def _check_nack(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    if value:
        try:
            parse_nack(value)  # the simulator's rule; only its message is extended here
        except FaultSpecError as exc:
            if "is not a MAV_MISSION_RESULT" not in str(exc):
                raise
            raise FaultSpecError(f"{exc}; valid codes: {valid_nack_codes()}") from None
    return value


for _param in command.params:
    if _param.name == "nack" and _param.callback is None:
        _param.callback = _check_nack
