"""The `mavplan validate` summary: what a scenario holds, at a glance."""

from __future__ import annotations

import math

from rich.console import Console
from rich.table import Table
from rich.text import Text

from groundstation.console import console as make_console
from groundstation.console import plain
from planner.load import scenario_warnings
from planner.scenario import Scenario


def print_summary(scenario: Scenario, console: Console | None = None) -> None:
    """Print vehicles (with r_min), tasks and zones of a valid scenario."""
    console = console or make_console()
    src = f" ({scenario.source})" if scenario.source else ""
    head = plain(scenario.name)
    head.stylize("bold")
    head.append(
        f"{src}: OK - {_n(scenario.vehicles, 'vehicle')}, "
        f"{_n(scenario.tasks, 'task')}, {_n(scenario.zones, 'no-fly zone')}, "
        f"frame {scenario.frame_kind}, safety distance {scenario.safety_distance:g} m"
    )
    console.print(head)
    table = Table(title="vehicles", title_justify="left")
    for col in ("id", "start x, y (m)", "speed m/s", "turn deg/s", "r_min m", "range km", "caps"):
        table.add_column(col)
    for v in scenario.vehicles:
        table.add_row(
            plain(v.id),
            f"{v.position[0]:.0f}, {v.position[1]:.0f}",
            f"{v.speed:g}",
            f"{v.max_turn_rate:g}",
            f"{v.r_min:.0f}",
            "inf" if math.isinf(v.range) else f"{v.range / 1000:g}",
            plain(",".join(sorted(v.capabilities)) or "-"),
        )
    console.print(table)
    if scenario.tasks:
        t = Table(title="tasks", title_justify="left")
        for col in ("id", "x, y (m)", "score", "discount", "window s", "requires", "service s"):
            t.add_column(col)
        for task in scenario.tasks:
            w = task.time_window
            t.add_row(
                plain(task.id),
                f"{task.position[0]:.0f}, {task.position[1]:.0f}",
                f"{task.score:g}",
                f"{task.discount:g}",
                f"{w[0]:g}-{w[1]:g}" if w else "-",
                plain(task.requires or "-"),
                f"{task.service_time:g}",
            )
        console.print(t)
    for warning in scenario_warnings(scenario):
        line = Text("warning", style="yellow")
        line.append(f": {warning}")
        console.print(line)


def _n(items: tuple, word: str) -> str:
    return f"{len(items)} {word}{'' if len(items) == 1 else 's'}"
