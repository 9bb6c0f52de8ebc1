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
    """Print a valid scenario: warnings first, then its vehicles (with r_min), tasks and zones.

    A geodetic scenario's positions are shown as lat, lon (the form its file used) beside
    the local x, y the planner works in.
    """
    console = console or make_console()
    for warning in scenario_warnings(scenario):  # first: not scrolled away above the tables
        line = Text("warning", style="yellow")
        line.append(f": {warning}")
        console.print(line, soft_wrap=True)  # one line each, whatever the width
    src = f" ({scenario.source})" if scenario.source else ""
    head = plain(scenario.name)
    head.stylize("bold")
    zones = ", ".join(z.id for z in scenario.zones)
    head.append(
        f"{src}: OK - {_n(scenario.vehicles, 'vehicle')}, "
        f"{_n(scenario.tasks, 'task')}, {_n(scenario.zones, 'no-fly zone')}"
        f"{f' ({zones})' if zones else ''}, "
        f"frame {scenario.frame_kind}, safety distance {scenario.safety_distance:g} m"
    )
    console.print(head, soft_wrap=True)  # the summary stays one line for logs and greps
    geodetic = scenario.frame_kind == "geodetic"

    def where(point) -> list[str]:
        cells = [f"{_m(point[0])}, {_m(point[1])}"]
        if geodetic:
            lat, lon = scenario.frame.to_geodetic(float(point[0]), float(point[1]))
            cells.insert(0, f"{lat:.6f}, {lon:.6f}")
        return cells

    where_cols = (["lat, lon"] if geodetic else []) + ["x, y (m)"]
    table = Table(title="vehicles", title_justify="left")
    for col in (
        "id",
        *(f"start {c}" for c in where_cols),
        "speed m/s",
        "turn deg/s",
        "r_min m",
        "range km",
        "caps",
    ):
        table.add_column(col)
    for v in scenario.vehicles:
        table.add_row(
            plain(v.id),
            *where(v.position),
            f"{v.speed:g}",
            f"{v.max_turn_rate:g}",
            f"{v.r_min:.0f}",
            "inf" if math.isinf(v.range) else f"{v.range / 1000:g}",
            plain(",".join(sorted(v.capabilities)) or "-"),
        )
    console.print(table)
    if scenario.tasks:
        t = Table(title="tasks", title_justify="left")
        for col in ("id", *where_cols, "score", "discount", "window s", "requires", "service s"):
            t.add_column(col)
        for task in scenario.tasks:
            w = task.time_window
            t.add_row(
                plain(task.id),
                *where(task.position),
                f"{task.score:g}",
                f"{task.discount:g}",
                f"{w[0]:g}-{w[1]:g}" if w else "-",
                plain(task.requires or "-"),
                f"{task.service_time:g}",
            )
        console.print(t)
    if scenario.zones:
        z = Table(title="no-fly zones", title_justify="left")
        for col in ("id", "vertices", *(f"first vertex {c}" for c in where_cols)):
            z.add_column(col)
        for zone in scenario.zones:
            z.add_row(plain(zone.id), str(len(zone.polygon)), *where(zone.polygon[0]))
        console.print(z)


def _m(value: float) -> str:
    """Whole metres, never "-0"."""
    return f"{round(value) + 0:.0f}"


def _n(items: tuple, word: str) -> str:
    return f"{len(items)} {word}{'' if len(items) == 1 else 's'}"
