"""`mavplan plan SCENARIO --out DIR [--solver NAME] [--seed N] [--time-limit S]`: plan, write
mission files."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import click
from rich.console import Console
from rich.status import Status
from rich.table import Table

from groundstation.console import console as make_console
from groundstation.console import plain
from planner.errors import MavplanError

if TYPE_CHECKING:
    from groundstation.draw_worker import DrawWorker

STAGE_TEXT = {
    "load": "reading and checking the scenario",
    "paths": "path prediction: safe shortest paths between all points",
    "assign": "task assignment",
    "smooth": "smoothing tracks and sampling waypoints",
    "fly": "flight check: waypoints flown by each vehicle's guidance",
    "write": "writing mission files, plan.json, plan.geojson, plan.png, plan.html",
}


def _tile_url(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    """``--tiles``: checked before planning, a bad template is a usage error."""
    from groundstation.plan_html import TileUrlError, check_tile_url

    try:
        return None if value is None else check_tile_url(value)
    except TileUrlError as exc:
        raise click.BadParameter(str(exc), param_hint="'--tiles'") from None


class _SolverOption(click.Option):
    """--solver, whose help lists the registered solvers (imported only when help is shown)."""

    def get_help_record(self, ctx: click.Context):
        from planner.assignment import help_text

        self.help = f"Assignment solver. {help_text()}."
        return super().get_help_record(ctx)


def _time_limit(ctx: click.Context, param: click.Parameter, value: float | None):
    if value is None:
        return None
    from planner.assignment.budget import TimeLimitError, check_time_limit

    try:
        return check_time_limit(value)
    except TimeLimitError as exc:
        raise click.BadParameter(str(exc)) from None


@click.command("plan")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option(
    "--out",
    "out_dir",
    required=True,
    metavar="DIR",
    type=click.Path(file_okay=False),
    help="Directory for the mission files and plan.json/.geojson/.png/.html.",
)
@click.option("--solver", cls=_SolverOption, default="auto", show_default=True)
@click.option("--seed", default=0, show_default=True, type=int, help="Random seed.")
@click.option(
    "--time-limit",
    "time_limit",
    type=float,
    default=None,
    callback=_time_limit,
    metavar="SECONDS",
    help=(
        "Search budget of the assignment (auto, lns), default 8. Counted in work units "
        "calibrated to about SECONDS on a 2-core reference machine, not wall time: the "
        "same scenario, seed and limit give the same plan on any machine."
    ),
)
@click.option(
    "--allow-misses",
    is_flag=True,
    help=(
        "Write the plan even if the flight check passes a task outside its acceptance radius "
        "or flies closer to a zone than safety_distance - max_deviation."
    ),
)
@click.option(
    "--require-all",
    is_flag=True,
    help="Refuse the plan (exit 1, nothing written) if any task is left unassigned.",
)
@click.option(
    "--tiles",
    metavar="URL",
    callback=_tile_url,
    help=(
        "Base-map tiles for plan.html: a tile URL template such as "
        "https://tile.openstreetmap.org/{z}/{x}/{y}.png (default: none, no network)."
    ),
)
def command(scenario: str, out_dir: str, **options) -> None:
    """Plan SCENARIO and write one mission per vehicle with tasks into --out DIR.

    Tasks no vehicle can take are listed at the end with the reason (which
    vehicle came closest and by how much it falls short); --require-all makes
    any of them an error.

    Before writing, every vehicle's waypoints are flown by its guidance model
    (ArduPlane's L1); a task passed outside its acceptance radius, or a flown path
    closer to a zone than safety_distance - max_deviation, is an error (nothing is
    written) unless --allow-misses.
    """
    from groundstation.plan_output import OutputError, check_out_dir

    try:
        check_out_dir(out_dir)  # a bad --out is a usage error, found before any planning
    except OutputError as exc:
        raise click.BadParameter(str(exc), param_hint="'--out'") from None
    from groundstation.draw_worker import DrawWorker

    drawer = DrawWorker.start()  # before any thread: plan.png's imports overlap the planning
    progress = _Progress(make_console(stderr=True))
    try:
        result, loaded, n_files = _plan_and_write(
            scenario, out_dir, _Request(**options), progress=progress, drawer=drawer
        )
    finally:
        progress.close()
        drawer.close()
    _print_summary(make_console(), result, out_dir, n_files)
    _print_unassigned(make_console(), result, loaded)


@dataclass(frozen=True)
class _Request:
    """The plan command's options, as click parsed them."""

    solver: str
    seed: int
    time_limit: float | None
    allow_misses: bool
    require_all: bool
    tiles: str | None


def _plan_and_write(
    scenario: str, out_dir: str, request: _Request, *, progress: _Progress, drawer: DrawWorker
):
    """Load, plan, refuse (--require-all, the flight check) or write; (result, scenario,
    number of files written)."""
    progress("load")
    from groundstation.plan_output import write_plan_outputs
    from planner.load import load_scenario
    from planner.pipeline import plan_scenario

    loaded = load_scenario(scenario)
    result = plan_scenario(
        loaded,
        solver=request.solver,
        seed=request.seed,
        progress=progress,
        time_limit_s=request.time_limit,
    )
    if request.require_all and result.unassigned:
        raise UnassignedError(_require_all_message(result, loaded))
    if not request.allow_misses:
        from planner.tracks.flight_check import FlightCheckError, flight_check_error

        refusal = flight_check_error(result, loaded)
        if refusal is not None:
            raise FlightCheckError(refusal)
    progress("write")
    paths = write_plan_outputs(result, loaded, out_dir, tiles=request.tiles, draw_png=drawer.draw)
    progress.done()
    return result, loaded, len(paths)


class UnassignedError(MavplanError):
    """--require-all and a task is unassigned."""


def _require_all_message(result, scenario) -> str:
    from groundstation.unassigned import explain_unassigned

    why = explain_unassigned(result, scenario)
    n, total = len(result.unassigned), len(scenario.tasks)
    listed = "; ".join(f"{tid}: {text}" for tid, text in why.items())
    return f"--require-all: {n} of {total} tasks unassigned, nothing written ({listed})"


def _print_unassigned(console: Console, result, scenario) -> None:
    """The last lines: every unassigned task and why, so a partial plan is never missed."""
    if not result.unassigned:
        return
    from groundstation.unassigned import explain_unassigned

    why = explain_unassigned(result, scenario)
    n, total = len(result.unassigned), len(scenario.tasks)
    console.print(
        plain(f"{n} of {total} tasks unassigned (--require-all to refuse such a plan):"),
        highlight=False,
        soft_wrap=True,
    )
    for tid, text in why.items():  # one line each, unwrapped, so a log reader can grep them
        console.print(plain(f"  {tid}: {text}"), highlight=False, soft_wrap=True)


def _worst_miss(plan) -> str:
    if plan.flight is None or not plan.flight.tasks:
        return "-"
    worst = max(t.miss_m for t in plan.flight.tasks)
    return f"{worst:.0f}" + ("" if all(t.within for t in plan.flight.tasks) else " !")


class _Progress:
    """On a terminal: a spinner on the running stage, then one line per stage with its time.

    Not on a terminal (a log, a pipe): a stage still running after ``quiet_s`` gets a plain
    line every ``every_s`` seconds, and one when it ends, so a long plan is never silent while
    a quick one (or one that fails at once) prints nothing but its result.
    """

    def __init__(self, console: Console, quiet_s: float = 5.0, every_s: float = 15.0) -> None:
        self.console = console
        self.stage: str | None = None
        self.t0 = 0.0
        self.status: Status | None = None
        self.quiet_s, self.every_s = quiet_s, every_s
        self.reported = False  # a line was printed for the running stage
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._watch: threading.Thread | None = None

    def __call__(self, stage: str) -> None:
        self.done()
        with self._lock:
            self.stage, self.t0, self.reported = stage, time.perf_counter(), False
        if self.console.is_terminal:
            self.status = self.console.status(f"{STAGE_TEXT.get(stage, stage)} ...")
            self.status.start()
        elif self._watch is None:
            self._watch = threading.Thread(target=self._watchdog, daemon=True)
            self._watch.start()

    def _watchdog(self) -> None:
        next_at = self.quiet_s
        while not self._wake.wait(1.0):
            with self._lock:
                if self.stage is None:
                    continue
                elapsed = time.perf_counter() - self.t0
                if not self.reported:
                    next_at = self.quiet_s
                if elapsed >= next_at:
                    text = STAGE_TEXT.get(self.stage, self.stage)
                    self._line(f"plan: {text} ... {elapsed:.0f} s")
                    self.reported = True
                    next_at = elapsed + self.every_s

    def done(self) -> None:
        """The current stage finished: print its line."""
        with self._lock:
            stage, reported = self.stage, self.reported
        self.stop()
        if stage is None:
            return
        dt = time.perf_counter() - self.t0
        text = STAGE_TEXT.get(stage, stage)
        if self.console.is_terminal:
            self.console.print(f"[green]\u2713[/] {text} [dim]{dt:.2f} s[/]", highlight=False)
        elif reported:
            self._line(f"plan: {stage} done in {dt:.1f} s")

    def _line(self, text: str) -> None:
        self.console.file.write(text + "\n")
        self.console.file.flush()

    def stop(self) -> None:
        """Remove the spinner without a line (also when a stage failed)."""
        if self.status is not None:
            self.status.stop()
            self.status = None
        with self._lock:
            self.stage = None

    def close(self) -> None:
        """Stop the watchdog thread."""
        self.stop()
        self._wake.set()


def _print_summary(console: Console, result, out_dir: str, n_files: int) -> None:
    table = Table(title=plain(f"plan {result.scenario_name}"), title_justify="left")
    for name, justify in (
        ("vehicle", "left"),
        ("tasks", "left"),
        ("pred. km", "right"),
        ("track km", "right"),
        ("wps", "right"),
        ("obj. pred.", "right"),
        ("obj. wps", "right"),
        ("worst miss m", "right"),
    ):
        table.add_column(name, justify=justify)
    for plan in result.vehicles:
        table.add_row(
            plain(plan.vehicle.id),
            plain(" ".join(plan.task_ids) or "-"),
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
        f"along the waypoints; solver {result.assignment.solver} seed {result.assignment.seed}; "
        f"compute {result.timings_s['total']:.2f} s",
        highlight=False,
    )
    flights = [p.flight for p in result.vehicles if p.flight is not None]
    n_tasks = sum(len(f.tasks) for f in flights)
    if flights:
        radius = flights[0].tasks[0].radius_m
        objective = sum(f.objective for f in flights)
        console.print(
            f"flight check (each vehicle's guidance): {n_tasks - len(result.misses)} of "
            f"{n_tasks} tasks passed within {radius:g} m; objective {objective:.2f} as flown by "
            "the guidance",
            highlight=False,
        )
    for vid, task in result.misses:
        console.print(
            plain(
                f"vehicle {vid}: task {task.task_id} missed by the flight check: "
                f"{task.miss_m:.0f} m (radius {task.radius_m:g} m)"
            ),
            highlight=False,
        )
    for plan in result.vehicles:
        for note in plan.notes:
            console.print(plain(f"vehicle {plan.vehicle.id}: {note}"), highlight=False)
    console.print(plain(f"wrote {n_files} files to {out_dir}"), highlight=False)
