"""`mavplan plan SCENARIO --out DIR [--solver NAME] [--seed N]`: plan, write mission files."""

from __future__ import annotations

import time

import click
from rich.console import Console
from rich.status import Status
from rich.table import Table

from groundstation.console import console as make_console

STAGE_TEXT = {
    "load": "reading and checking the scenario",
    "paths": "path prediction: safe shortest paths between all points",
    "assign": "task assignment",
    "smooth": "smoothing tracks and sampling waypoints",
    "fly": "flight check: waypoints flown by each vehicle's guidance",
    "write": "writing mission files, plan.json, plan.geojson, plan.png",
}


@click.command("plan")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False),
    help="Directory for the mission files and plan.json/.geojson/.png.",
)
@click.option(
    "--solver",
    default="auto",
    show_default=True,
    help="Assignment solver: auto, pso, exact, lns, greedy, regret.",
)
@click.option("--seed", default=0, show_default=True, type=int, help="Random seed.")
@click.option(
    "--allow-misses",
    is_flag=True,
    help="Write the plan even if the flight check passes a task outside its acceptance radius.",
)
def command(scenario: str, out_dir: str, solver: str, seed: int, allow_misses: bool) -> None:
    """Plan SCENARIO and write one mission per vehicle with tasks into DIR.

    Before writing, every vehicle's waypoints are flown by its guidance model
    (ArduPlane's L1); a task passed outside its acceptance radius is an error
    (nothing is written) unless --allow-misses.
    """
    progress = _Progress(make_console(stderr=True))
    try:
        progress("load")
        from groundstation.plan_output import write_plan_outputs
        from planner.load import load_scenario
        from planner.pipeline import plan_scenario

        loaded = load_scenario(scenario)
        result = plan_scenario(loaded, solver=solver, seed=seed, progress=progress)
        if result.misses and not allow_misses:
            from planner.flight_check import FlightCheckError, misses_message

            raise FlightCheckError(misses_message(result.misses))
        progress("write")
        paths = write_plan_outputs(result, loaded, out_dir)
        progress.done()
    finally:
        progress.stop()
    _print_summary(make_console(), result, out_dir, len(paths))


def _worst_miss(plan) -> str:
    if plan.flight is None or not plan.flight.tasks:
        return "-"
    worst = max(t.miss_m for t in plan.flight.tasks)
    return f"{worst:.0f}" + ("" if all(t.within for t in plan.flight.tasks) else " !")


class _Progress:
    """On a terminal: a spinner on the running stage, then one line per stage with its time."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.stage: str | None = None
        self.t0 = 0.0
        self.status: Status | None = None

    def __call__(self, stage: str) -> None:
        self.done()
        self.stage, self.t0 = stage, time.perf_counter()
        if self.console.is_terminal:
            self.status = self.console.status(f"{STAGE_TEXT.get(stage, stage)} ...")
            self.status.start()

    def done(self) -> None:
        """The current stage finished: print its line."""
        stage = self.stage
        self.stop()
        if stage is not None and self.console.is_terminal:
            dt = time.perf_counter() - self.t0
            text = STAGE_TEXT.get(stage, stage)
            self.console.print(f"[green]\u2713[/] {text} [dim]{dt:.2f} s[/]", highlight=False)

    def stop(self) -> None:
        """Remove the spinner without a line (also when a stage failed)."""
        if self.status is not None:
            self.status.stop()
            self.status = None
        self.stage = None


def _print_summary(console: Console, result, out_dir: str, n_files: int) -> None:
    table = Table(title=f"plan {result.scenario_name}", title_justify="left")
    for name, justify in (
        ("vehicle", "left"),
        ("tasks", "left"),
        ("pred. km", "right"),
        ("track km", "right"),
        ("wps", "right"),
        ("obj. pred.", "right"),
        ("obj. flown", "right"),
        ("worst miss m", "right"),
    ):
        table.add_column(name, justify=justify)
    for plan in result.vehicles:
        table.add_row(
            plan.vehicle.id,
            " ".join(plan.task_ids) or "-",
            f"{plan.predicted_length / 1000:.1f}",
            f"{plan.track_length / 1000:.1f}",
            str(max(len(plan.waypoints) - 1, 0)),
            f"{plan.predicted_objective:.2f}",
            f"{plan.flown_objective:.2f}",
            _worst_miss(plan),
        )
    console.print(table)
    console.print(
        f"objective {result.predicted_objective:.2f} predicted, {result.flown_objective:.2f} "
        f"flown; solver {result.assignment.solver} seed {result.assignment.seed}; "
        f"compute {result.timings_s['total']:.2f} s",
        highlight=False,
    )
    for task_id in result.unassigned:
        console.print(
            f"unassigned task {task_id}: {result.unassigned_reasons.get(task_id, '?')}",
            highlight=False,
        )
    flights = [p.flight for p in result.vehicles if p.flight is not None]
    n_tasks = sum(len(f.tasks) for f in flights)
    if flights:
        radius = flights[0].tasks[0].radius_m
        objective = sum(f.objective for f in flights)
        console.print(
            f"flight check (each vehicle's guidance): {n_tasks - len(result.misses)} of "
            f"{n_tasks} tasks passed within {radius:g} m; objective {objective:.2f} as flown",
            highlight=False,
        )
    for vid, task in result.misses:
        console.print(
            f"vehicle {vid}: task {task.task_id} missed by the flight check: "
            f"{task.miss_m:.0f} m (radius {task.radius_m:g} m)",
            highlight=False,
        )
    for plan in result.vehicles:
        for note in plan.notes:
            console.print(f"vehicle {plan.vehicle.id}: {note}", highlight=False)
    console.print(f"wrote {n_files} files to {out_dir}", highlight=False)
