"""Hostile scenario files: one clear line and exit 1 from every command that reads them.

One table row per class of input from issue 12 (deep nesting, huge integers, markup, NUL,
path characters, long strings, far positions, extreme turn rates, special files, sizes).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from planner.load import MAX_ID_CHARS, MAX_NAME_CHARS, MAX_TASKS
from tests._robust import TINY, assert_one_line_error, run, tiny, write_scenario


def _set(section: str, index: int, **values) -> Callable[[dict], None]:
    def mutate(doc: dict) -> None:
        doc[section][index].update(values)

    return mutate


def _top(**values) -> Callable[[dict], None]:
    return lambda doc: doc.update(values)


def _many_tasks(doc: dict) -> None:
    doc["tasks"] = [
        {"id": f"t{i}", "position": [5000 + i, 9000], "score": 1} for i in range(MAX_TASKS + 1)
    ]


# name -> (mutation of the tiny scenario, what the error line says)
DATA_CASES: dict[str, tuple[Callable[[dict], None], str]] = {
    "long name": (_top(name="x" * 50_000), f"at most {MAX_NAME_CHARS} characters"),
    "long id": (_set("tasks", 0, id="t" * 300), f"at most {MAX_ID_CHARS} characters"),
    "id with slash": (_set("tasks", 0, id="../etc"), "must not contain '/'"),
    "id dot-dot": (_set("vehicles", 0, id=".."), "must not be '.' or '..'"),
    "id with NUL": (_set("tasks", 1, id="a\0b"), "control characters"),
    "zone id with newline": (_set("no_fly_zones", 0, id="a\nb"), "control characters"),
    "markup closing tag in id": (_set("vehicles", 1, id="[/x]"), "must not contain '/'"),
    "long capability": (_set("vehicles", 0, capabilities=["c" * 65]), "at most 64"),
    "far position": (_set("tasks", 0, position=[1e20, 0]), "less than or equal to 1000000"),
    "tiny turn rate": (_set("vehicles", 0, max_turn_rate=1e-300), "greater than or equal to 0.5"),
    "huge speed": (_set("vehicles", 0, speed=1e300), "less than or equal to 400"),
    "huge score": (_set("tasks", 0, score=1e308), "less than or equal to"),
    "huge integer id": (_set("tasks", 0, id=10**1000), "an integer of about 1001 digits"),
    "too many tasks": (_many_tasks, f"at most {MAX_TASKS} items"),
}

RAW_CASES: dict[str, tuple[str, str, str]] = {
    # name -> (file suffix, file text, what the error line says)
    "deep YAML": (".yaml", "name: " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    "deep JSON": (".json", '{"name": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested too deep"),
    "huge YAML integer": (".yaml", "name: " + "9" * 5000 + "\n", "unreadable value"),
    "huge JSON integer": (".json", '{"name": ' + "9" * 5000 + "}", "unreadable value"),
    "list as mapping key": (".yaml", "? [a]\n: 1\n", "mapping key must be a plain value"),
}


def _commands(path: Path) -> list[list[str]]:
    """Every command that reads a scenario."""
    out = str(path.parent / "out")
    return [
        ["validate", str(path)],
        ["plan", str(path), "--out", out],
        ["route", str(path), "1", "a"],
    ]


@pytest.mark.parametrize("case", sorted(DATA_CASES))
def test_hostile_scenario_data(tmp_path: Path, case: str) -> None:
    mutate, what = DATA_CASES[case]
    doc = tiny()
    mutate(doc)
    path = write_scenario(tmp_path / "s.yaml", doc)
    for args in _commands(path):
        assert_one_line_error(run(*args), 1, what)
        assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", sorted(RAW_CASES))
def test_hostile_scenario_text(tmp_path: Path, case: str) -> None:
    suffix, text, what = RAW_CASES[case]
    path = tmp_path / f"s{suffix}"
    path.write_text(text)
    for args in _commands(path):
        assert_one_line_error(run(*args), 1, what)


def test_markup_in_capabilities_and_name_is_printed_as_text(tmp_path: Path) -> None:
    doc = tiny()
    doc["name"] = "[bold]n[/y]"
    doc["vehicles"][0]["capabilities"] = ["[red]cam[/z]"]
    path = write_scenario(tmp_path / "s.yaml", doc)
    result = run("validate", str(path))
    assert result.exit_code == 0, result.output
    assert "[bold]n[/y]" in result.output and "[red]cam[/z]" in result.output
    result = run("plan", str(path), "--out", str(tmp_path / "out"))
    assert result.exit_code == 0, result.output
    assert "plan [bold]n[/y]" in result.output


@pytest.mark.parametrize("special", ["/dev/zero", "fifo", "dir"])
def test_scenario_special_files_are_refused(tmp_path: Path, special: str) -> None:
    path = tmp_path / "s.yaml"
    if special == "fifo":
        os.mkfifo(path)
    elif special == "dir":
        path.mkdir()
    else:
        path.symlink_to(special)
    assert_one_line_error(run("validate", str(path)), 1)


def test_long_name_is_refused_in_linear_time(tmp_path: Path) -> None:
    # A 50 000-character name took 62 s (quadratic printing); now the schema refuses it and
    # the message quotes only its start. Bound the output, not the clock.
    doc = tiny()
    doc["name"] = "n" * 50_000
    result = run("validate", str(write_scenario(tmp_path / "s.yaml", doc)))
    assert_one_line_error(result, 1)
    assert len(result.output) < 400


@pytest.mark.parametrize(
    ("point", "what"),
    [("nan,nan", "must be finite"), ("inf,0", "must be finite"), ("1e20,0", "1e+06 m")],
)
def test_route_bad_points(point: str, what: str) -> None:
    assert_one_line_error(run("route", str(TINY), point, "a"), 1, what)


def test_summary_printing_is_linear_in_the_name_length(tmp_path: Path) -> None:
    # Rich's highlighter made printing a long str quadratic (a 50 000-character name: 62 s).
    # The schema now refuses such names; the summary prints user strings as Text anyway.
    # 100 000 characters: minutes with the old printing, milliseconds now; the bound is loose.
    code = (
        "import dataclasses, io, sys\n"
        "from rich.console import Console\n"
        "from groundstation.summary import print_summary\n"
        "from planner.load import load_scenario\n"
        f"s = dataclasses.replace(load_scenario({str(TINY)!r}), name='n' * 100_000)\n"
        "out = io.StringIO()\n"
        "print_summary(s, Console(file=out, width=132))\n"
        "assert 'n' * 100_000 in out.getvalue().replace('\\n', '')\n"
    )
    root = Path(__file__).resolve().parents[1]
    subprocess.run(
        [sys.executable, "-c", code],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        timeout=60,
        check=True,
    )
