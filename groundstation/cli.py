"""The `mavplan` command: a thin click layer over the library.

Each command lives in :mod:`groundstation.commands` and calls one library
function. Errors the user can act on (:class:`planner.errors.MavplanError`)
become one line on stderr and exit code 1, never a traceback.
"""

from __future__ import annotations

import click

from groundstation.commands import LazyGroup
from mavproto.signing import SigningKeyError
from planner.errors import MavplanError


def _version() -> str:
    # importlib.metadata costs 25 ms at start: only `--version` pays for it.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mavplan")
    except PackageNotFoundError:  # running from a source tree
        return "0+unknown"


def _print_version(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    if value and not ctx.resilient_parsing:
        click.echo(f"mavplan, version {_version()}")
        ctx.exit()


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
@click.option(
    "--version",
    is_flag=True,
    expose_value=False,
    is_eager=True,
    callback=_print_version,
    help="Show the version and exit.",
)
def main() -> None:
    """Multi-UAV mission planning and verified MAVLink mission upload."""


if __name__ == "__main__":  # `python -m groundstation.cli`, as the tests' subprocesses run it
    main()
