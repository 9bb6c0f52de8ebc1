"""Upload progress (issue 13): one line per phase when not a terminal, the mission's own
bar on a terminal; drawn by the command layer from upload_all's events (issue 15)."""

from __future__ import annotations

import io
from pathlib import Path

from click.testing import CliRunner
from rich.console import Console

import groundstation.upload
from groundstation.cli import main
from groundstation.console import UploadProgress
from groundstation.formats.waypoints import write_waypoints
from groundstation.upload import EventKind, UploadEvent
from mavproto.synthetic import file_items
from sitl_mock.fleet import Fleet


def _phase(phase: str, done: int, total: int, vehicle: str = "1") -> UploadEvent:
    return UploadEvent(EventKind.PHASE, vehicle, phase, done, total)


#: One vehicle's upload with a fence and --start, as the transaction reports it.
EVENTS = [
    _phase("backup", 0, 13),
    _phase("backup", 13, 13),
    _phase("backup", 0, 8),  # the fence's backup: a new list of the same phase
    _phase("backup", 8, 8),
    _phase("mission", 0, 30),
    _phase("mission", 17, 30),
    _phase("mission", 30, 30),
    _phase("verify", 30, 30),
    _phase("fence", 8, 8),
    _phase("verify", 8, 8),
    _phase("start", 0, 1),
    _phase("start", 1, 1),
    UploadEvent(EventKind.FINISHED, "1", ok=True),
]


def _run(console: Console) -> UploadProgress:
    now = [0.0]  # a fake clock: event k comes at k seconds
    with UploadProgress(console, ["1"], clock=lambda: now[0]) as progress:
        for k, event in enumerate(EVENTS):
            now[0] = float(k)
            progress(event)
    return progress


def test_piped_progress_is_one_line_per_phase() -> None:
    out = io.StringIO()
    _run(Console(file=out, force_terminal=False, width=200))
    assert out.getvalue().splitlines() == [
        "vehicle 1 read current list (backup): 13 items ok in 2.00 s",
        "vehicle 1 read current list (backup): 8 items ok in 2.00 s",
        "vehicle 1 mission upload: 30 items ok in 3.00 s",
        "vehicle 1 mission verify (download): 30 items ok in 1.00 s",
        "vehicle 1 fence upload: 8 items ok in 1.00 s",
        "vehicle 1 fence verify (download): 8 items ok in 1.00 s",
        "vehicle 1 start: done in 2.00 s",
        "vehicle 1: ok in 12.00 s",
    ]


def test_piped_progress_says_where_a_failure_stopped() -> None:
    out = io.StringIO()
    now = [0.0]
    with UploadProgress(Console(file=out, width=200), ["2"], clock=lambda: now[0]) as p:
        now[0] = 1.0
        p(_phase("mission", 0, 30, "2"))
        now[0] = 2.5
        p(_phase("mission", 12, 30, "2"))
        now[0] = 4.0
        p(UploadEvent(EventKind.FINISHED, "2", ok=False, text="NACK"))
    assert out.getvalue().splitlines() == [
        "vehicle 2 mission upload: 12 of 30 items, stopped in 3.00 s",
        "vehicle 2: FAILED in 4.00 s",
    ]


def test_terminal_progress_ends_on_the_missions_own_bar() -> None:
    out = io.StringIO()
    progress = _run(Console(file=out, force_terminal=True, width=120))
    (task,) = progress.progress.tasks
    # the bar is the mission's (30 items), not the fence's (8) nor --start's (1)
    assert (task.completed, task.total, task.description) == (30, 30, "ok")
    last = out.getvalue().rsplit("\r", 1)[-1]
    assert "ok" in last and "30/30" in last and "0/1" not in last


def test_upload_module_draws_nothing() -> None:
    """rich lives in the commands: upload.py reports events only."""
    source = Path(groundstation.upload.__file__).read_text()
    assert "rich" not in source


def test_cli_upload_piped_prints_the_phases(tmp_path) -> None:
    path = tmp_path / "vehicle-1.waypoints"
    write_waypoints(path, file_items(12))
    with Fleet(1, base_port=None) as fleet:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f"1={fleet.connection(1)}", "--start"]
        )
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    phases = [line.split(":")[0] for line in lines if line.startswith("vehicle 1 ")]
    assert phases == [
        "vehicle 1 read current list (backup)",
        "vehicle 1 mission upload",
        "vehicle 1 mission verify (download)",
        "vehicle 1 start",
    ], res.output
    assert any(line.startswith("vehicle 1 mission upload: 13 items ok in ") for line in lines)
    assert any(line.startswith("vehicle 1: ok in ") for line in lines)
    assert "0/1" not in res.output
