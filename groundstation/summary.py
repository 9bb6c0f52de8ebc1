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
    console.print(_headline(scenario), soft_wrap=True)  # one line for logs and greps
    where = _Where(scenario)
    console.print(_vehicle_table(scenario, where))
    if scenario.tasks:
        console.print(_task_table(scenario, where))
    if scenario.zones:
        z = Table(title="no-fly zones", title_justify="left")
        for col in ("id", "vertices", *(f"first vertex {c}" for c in where.columns)):
            z.add_column(col)
        for zone in scenario.zones:
            z.add_row(plain(zone.id), str(len(zone.polygon)), *where(zone.polygon[0]))
        console.print(z)


def _headline(scenario: Scenario) -> Text:
    """``name (file): OK - counts (zone ids), frame, safety distance``."""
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
    return head


class _Where:
    """A position's table cells: ``x, y`` in metres, and ``lat, lon`` first if geodetic."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.geodetic = scenario.frame_kind == "geodetic"
        self.columns = (["lat, lon"] if self.geodetic else []) + ["x, y (m)"]

    def __call__(self, point) -> list[str]:
        cells = [f"{_m(point[0])}, {_m(point[1])}"]
        if self.geodetic:
            lat, lon = self.scenario.frame.to_geodetic(float(point[0]), float(point[1]))
            cells.insert(0, f"{lat:.6f}, {lon:.6f}")
        return cells


def _vehicle_table(scenario: Scenario, where: _Where) -> Table:
    table = Table(title="vehicles", title_justify="left")
    for col in (
        "id",
        *(f"start {c}" for c in where.columns),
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
    return table


def _task_table(scenario: Scenario, where: _Where) -> Table:
    t = Table(title="tasks", title_justify="left")
    for col in ("id", *where.columns, "score", "discount", "window s", "requires", "service s"):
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
    return t


def _m(value: float) -> str:
    """Whole metres, never "-0"."""
    return f"{round(value) + 0:.0f}"


def _n(items: tuple, word: str) -> str:
    return f"{len(items)} {word}{'' if len(items) == 1 else 's'}"
