"""The rich consoles the commands print to, and the upload's progress display."""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from rich.console import Console
from rich.text import Text

if TYPE_CHECKING:  # the upload machinery is imported only by the commands that upload
    from groundstation.upload import UploadEvent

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


# -- upload progress --------------------------------------------------------------------

#: What each phase of :class:`groundstation.upload.UploadEvent` is called on screen.
PHASE_TEXT = {
    "backup": "read current list (backup)",
    "mission": "mission upload",
    "fence": "fence upload",
    "verify": "verify (download)",
    "restore": "restore previous list",
    "check": "check what it holds",
    "start": "start",
}


@dataclass
class _Phase:
    name: str
    label: str
    t0: float
    done: int = 0
    total: int = 0


class UploadProgress:
    """Draws :func:`groundstation.upload.upload_all`'s events (pass it as ``on_event``).

    On a terminal: one bar per vehicle showing its *mission's* items sent of total (the
    phase running, e.g. the fence or the verifying download, named beside it), ending
    "ok" or "FAILED" with the mission's count. Elsewhere (a pipe, a log): one plain line
    per phase as it ends, ``vehicle 1 mission upload: 30 items ok in 1.2 s``, and one
    per vehicle when it is done. Thread-safe: events come from the upload's workers.
    """

    def __init__(
        self,
        console: Console,
        vehicles: Sequence[str],
        *,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        self.console, self.clock = console, clock
        self.live = console.is_terminal
        self._lock = threading.Lock()
        self._running: dict[str, _Phase] = {}
        self._last_list: dict[str, str] = {}  # vehicle -> the list it sent last (for verify)
        self._t0 = {v: clock() for v in vehicles}
        self.progress = Progress(
            TextColumn("[bold]{task.fields[vehicle]:>6}[/bold] {task.description:<28}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("mission items"),
            TimeElapsedColumn(),
            console=console,
            disable=not self.live,
        )
        self.tasks = {v: self.progress.add_task("waiting", total=None, vehicle=v) for v in vehicles}

    def __enter__(self) -> UploadProgress:
        self.progress.start()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.stop()

    def __call__(self, event: UploadEvent) -> None:
        from groundstation.upload import EventKind

        with self._lock:
            if event.kind is EventKind.PHASE:
                self._phase(event)
            elif event.kind is EventKind.FINISHED:
                self._finished(event)
            else:
                self.console.print(plain(event.text), highlight=False)

    def _label(self, vehicle: str, phase: str) -> str:
        if phase in ("mission", "fence"):
            self._last_list[vehicle] = phase
        if phase == "verify" and vehicle in self._last_list:
            return f"{self._last_list[vehicle]} verify (download)"
        return PHASE_TEXT.get(phase, phase)

    def _phase(self, event: UploadEvent) -> None:
        v = event.vehicle
        running = self._running.get(v)
        if running is None or running.name != event.phase or event.done < running.done:
            self._close(v)
            running = self._running[v] = _Phase(
                event.phase, self._label(v, event.phase), self.clock()
            )
        running.done, running.total = event.done, event.total
        task = self.tasks[v]
        if event.phase == "mission":  # the bar is the mission's own
            self.progress.update(task, completed=event.done, total=event.total or None)
        self.progress.update(task, description=f"{running.label} {event.done}/{event.total}")

    def _close(self, vehicle: str) -> None:
        """The vehicle's running phase ended: its line (not on a terminal)."""
        running = self._running.pop(vehicle, None)
        if running is None or self.live:
            return
        dt = self.clock() - running.t0
        if running.name == "start":
            what = "done" if running.done >= running.total else "not done"
        elif running.done >= running.total:
            what = f"{running.total} item{'' if running.total == 1 else 's'} ok"
        else:
            what = f"{running.done} of {running.total} items, stopped"
        self._line(f"vehicle {vehicle} {running.label}: {what} in {dt:.2f} s")

    def _finished(self, event: UploadEvent) -> None:
        v = event.vehicle
        self._close(v)
        verdict = "ok" if event.ok else "FAILED"
        self.progress.update(self.tasks[v], description=verdict)
        if not self.live:
            dt = self.clock() - self._t0.get(v, self.clock())
            self._line(f"vehicle {v}: {verdict} in {dt:.2f} s")

    def _line(self, text: str) -> None:
        self.console.print(plain(text), highlight=False, soft_wrap=True)
