"""The rich consoles the commands print to."""

from __future__ import annotations

import sys

from rich.console import Console
from rich.text import Text

# Piped or logged output has no terminal width; rich would then wrap tables at 80
# columns and truncate their headers. Logs are read in wide windows.
PIPE_WIDTH = 132


def console(stderr: bool = False) -> Console:
    """A console for stdout (or stderr): the terminal's width, or PIPE_WIDTH when piped."""
    stream = sys.stderr if stderr else sys.stdout
    width = None if stream.isatty() else PIPE_WIDTH
    return Console(stderr=stderr, width=width)


def plain(value: object) -> Text:
    """``str(value)`` as rich text printed as is: user strings (names, ids, capabilities) may
    hold ``[`` ... ``]``, which rich would otherwise read as markup (and fail on ``[/x]``)."""
    return Text(str(value))
