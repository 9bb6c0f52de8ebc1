"""The `mavplan` command: a thin click layer over the library.

Each command lives in :mod:`groundstation.commands` and calls one library
function. Errors the user can act on (:class:`planner.errors.MavplanError`)
become one line on stderr and exit code 1, never a traceback.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

import click

from groundstation.commands import LazyGroup
from mavproto.signing import SigningKeyError
from planner.errors import MavplanError


def _version() -> str:
    try:
        return version("mavplan")
    except PackageNotFoundError:  # running from a source tree
        return "0+unknown"


class _Group(LazyGroup):
    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except MavplanError as exc:
            raise click.ClickException(str(exc)) from None
        except SigningKeyError as exc:  # mavproto imports no mavplan error type
            raise click.ClickException(str(exc)) from None
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            ctx.exit(130)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(_version(), prog_name="mavplan")
def main() -> None:
    """Multi-UAV mission planning and verified MAVLink mission upload."""
