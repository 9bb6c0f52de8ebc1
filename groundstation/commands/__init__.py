"""One module per `mavplan` sub-command; each exposes a click command named ``command``.

Modules are imported only when their command runs, so `mavplan validate` does
not pay for matplotlib or MAVSDK, and `--help` lists commands without
importing any of them.
"""

from __future__ import annotations

import difflib
from importlib import import_module

import click

COMMANDS: dict[str, str] = {
    "validate": "Check scenario files and print a summary.",
    "route": "Shortest safe route between two points.",
    "plan": "Plan a scenario and write mission files.",
    "convert": "Convert between .waypoints and .plan files.",
    "upload": "Upload missions to vehicles and verify them.",
    "download": "Download a vehicle's mission to a file.",
    "clear": "Clear a vehicle's mission, fence or rally points.",
    "sitl": "Run simulated autopilots on UDP loopback.",
    "demo": "Plan, upload, verify and fly the paper's scenario end to end.",
}


class LazyGroup(click.Group):
    """A click group whose sub-commands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return None
        return import_module(f"groundstation.commands.{cmd_name}").command

    def resolve_command(
        self, ctx: click.Context, args: list[str]
    ) -> tuple[str | None, click.Command | None, list[str]]:
        """As click's, but a mistyped command gets "did you mean" the closest ones."""
        name = args[0] if args else ""
        if name in COMMANDS or ctx.resilient_parsing or name.startswith("-"):
            return super().resolve_command(ctx, args)
        close = difflib.get_close_matches(name, list(COMMANDS), n=1, cutoff=0.6)
        close += [c for c in COMMANDS if c.startswith(name) and c not in close and name]
        hint = f" Did you mean {' or '.join(repr(c) for c in close[:2])}?" if close else ""
        ctx.fail(f"No such command {name!r}.{hint} Commands: {', '.join(COMMANDS)}.")

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        with formatter.section("Commands"):
            formatter.write_dl(list(COMMANDS.items()))
