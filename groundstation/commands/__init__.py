"""One module per `mavplan` sub-command; each exposes a click command named ``command``.

Modules are imported only when their command runs, so `mavplan validate` does
not pay for matplotlib or MAVSDK, and `--help` lists commands without
importing any of them.
"""

from __future__ import annotations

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

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        with formatter.section("Commands"):
            formatter.write_dl(list(COMMANDS.items()))
