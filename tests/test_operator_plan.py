"""`mavplan plan` with tasks no vehicle takes: said at the end in an operator's words."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from tests.conftest import MISSIONS

pytestmark = pytest.mark.timeout(300)


def _scenario(tmp_path: Path, **replace: str) -> Path:
    text = (MISSIONS / "tiny-2x4.yaml").read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


SHORT_RANGE = {"range: 40000": "range: 9000"}  # b needs 9.3 km there and back from vehicle 1


def _plan(*args: str):
    return CliRunner(env={"COLUMNS": "300"}).invoke(main, ["plan", *args])


def test_unassigned_tasks_end_the_output_with_vehicle_and_shortfall(tmp_path):
    res = _plan(str(_scenario(tmp_path, **SHORT_RANGE)), "--out", str(tmp_path / "out"))
    assert res.exit_code == 0, res.output
    lines = res.output.rstrip().splitlines()
    head = next(k for k, line in enumerate(lines) if "tasks unassigned" in line)
    assert lines[head].startswith("2 of 4 tasks unassigned")
    tail = lines[head + 1 :]
    assert len(tail) == 2, lines  # the summary is the end: one line per task, nothing after
    b = next(line for line in tail if line.strip().startswith("b:"))
    assert "out of range" in b and "vehicle 1" in b
    assert "9.3 km" in b and "has 9.0 km" in b and "0.3 km short" in b
    assert "unassigned task b: range" not in res.output  # the bare code is gone


def test_time_window_says_who_arrives_first_and_how_late(tmp_path):
    scenario = _scenario(
        tmp_path,
        **{
            "{id: b, position: [1500, 4200], score: 60, discount: 0.001}": (
                "{id: b, position: [1500, 4200], score: 60, discount: 0.001, time_window: [0, 60]}"
            )
        },
    )
    res = _plan(str(scenario), "--out", str(tmp_path / "out"))
    assert res.exit_code == 0, res.output
    b = next(line for line in res.output.splitlines() if line.strip().startswith("b:"))
    assert "too late" in b and "closes at 60 s" in b and "s late" in b, b


def test_require_all_refuses_with_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    res = _plan(str(_scenario(tmp_path, **SHORT_RANGE)), "--out", str(out), "--require-all")
    assert res.exit_code == 1, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: --require-all: 2 of 4"), lines
    assert "0.3 km short" in lines[0]
    assert not out.exists()


def test_require_all_passes_a_complete_plan(tmp_path):
    out = tmp_path / "out"
    res = _plan(str(MISSIONS / "tiny-2x4.yaml"), "--out", str(out), "--require-all")
    assert res.exit_code == 0, res.output
    assert "unassigned" not in res.output and (out / "plan.json").exists()


def test_plan_help_usage_names_dir_as_the_text_does():
    res = CliRunner().invoke(main, ["plan", "--help"])
    assert res.exit_code == 0
    assert "--out DIR" in res.output and "DIR" in res.output.split("Options:")[0]


def test_readme_example_of_unassigned_tasks_is_what_plan_prints(tmp_path):
    readme = (MISSIONS.parent / "README.md").read_text()
    block = readme.split("```text\n2 of 4 tasks unassigned", 1)[1].split("```", 1)[0]
    expected = ("2 of 4 tasks unassigned" + block).rstrip("\n").splitlines()
    res = _plan(str(_scenario(tmp_path, **SHORT_RANGE)), "--out", str(tmp_path / "out"))
    assert res.exit_code == 0, res.output
    assert res.output.rstrip("\n").splitlines()[-len(expected) :] == expected
