"""One module per `mavplan` sub-command; each exposes a click command named ``command``."""

from __future__ import annotations

from importlib import import_module

import click

_MODULES = ("validate", "convert", "route", "plan", "upload", "download", "clear", "sitl", "demo")


def _load() -> list[click.Command]:
    return [import_module(f"groundstation.commands.{name}").command for name in _MODULES]


COMMANDS = _load()
