"""The README's examples print what the commands print (issue 13).

Every ``$ mavplan ...`` line of a ```console block in README.md is run (offline, in a
scratch directory holding the repository's ``missions/`` and the inputs the README names),
and the lines the README shows under it must appear in the command's output in that order,
``...`` in a line standing for any text. Commands that need vehicles or serve forever are
listed in NOT_RUN with the reason; a command neither run nor listed fails the test, so a new
example is never silently unchecked.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from tests.conftest import ROOT

README = ROOT / "README.md"

#: Sub-commands the README shows but this test does not run, and why.
NOT_RUN = {
    "sitl": "serves simulated vehicles on fixed UDP ports until stopped",
    "upload": "needs vehicles (mavplan sitl) to upload to",
    "download": "needs a vehicle to download from",
    "clear": "needs a vehicle to clear",
}

#: The input files the README's examples name besides missions/, as the README describes them.
FILES = {
    # "speed" misspelt "spead" in the first vehicle
    "bad.yaml": (
        "name: bad\n"
        "origin: {lat: 45.75, lon: 126.63}\n"
        "safety_distance: 3000\n"
        "vehicles:\n"
        "  - {id: 1, position: [4000, 8000], spead: 200, max_turn_rate: 6}\n"
        "tasks:\n"
        "  - {id: 1, position: [55000, 20000], score: 100}\n"
    ),
}


@dataclass(frozen=True)
class Example:
    command: str  # as written after "$ ", continuation lines joined
    expected: tuple[str, ...]  # the lines shown under it

    @property
    def argv(self) -> list[str]:
        return shlex.split(self.command)[1:]

    @property
    def exit_code(self) -> int:
        """What the example shows: 2 for a usage error (click's usage line above the error),
        1 for another error, else 0."""
        if not any(line.startswith("Error:") for line in self.expected):
            return 0
        return 2 if any(line.startswith("Usage:") for line in self.expected) else 1


def blocks(text: str) -> list[list[Example]]:
    """The ``$ mavplan`` commands of each ```console block, with the lines under each."""
    return [_block(b) for b in re.findall(r"```console\n(.*?)```", text, flags=re.S)]


def _block(block: str) -> list[Example]:
    found: list[Example] = []
    command: str | None = None
    expected: list[str] = []
    lines = iter(block.splitlines())
    for line in lines:
        if line.startswith("$ "):
            if command is not None:
                found.append(Example(command, tuple(expected)))
            command, expected = line[2:], []
            while command.endswith("\\"):
                command = command[:-1].rstrip() + " " + next(lines).strip()
        elif command is not None:
            expected.append(line)
    if command is not None:
        found.append(Example(command, tuple(expected)))
    return [e for e in found if e.command.startswith("mavplan ")]


def matches(expected: tuple[str, ...], output: str) -> bool:
    """Whether the ``expected`` lines appear in ``output``'s lines in order (``...``: any
    text), trailing blanks ignored."""
    pending = [
        re.compile("^" + ".*".join(map(re.escape, line.rstrip().split("..."))) + "$")
        for line in expected
    ]
    for line in output.splitlines():
        if pending and pending[0].match(line.rstrip()):
            pending.pop(0)
    return not pending


BLOCKS = blocks(README.read_text())
ALL = [e for block in BLOCKS for e in block]
#: Each block's examples run in order in one scratch directory (a later one may read what
#: an earlier one wrote).
#: Examples on real firmware (``--firmware ../shared/...``) are run, and their lines checked,
#: by tests/firmware/test_sitl_firmware_cli.py.
FIRMWARE = [e for e in ALL if "--firmware" in e.argv]
RUN = [[e for e in b if e.argv[0] not in NOT_RUN and e not in FIRMWARE] for b in BLOCKS]
RUN = [b for b in RUN if b]


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    (tmp_path / "missions").symlink_to(ROOT / "missions")
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_every_example_is_run_or_says_why_not() -> None:
    shown = {e.argv[0] for e in ALL}
    assert shown - set(NOT_RUN) <= {"validate", "route", "plan", "convert", "demo", "valdate"}
    assert set(NOT_RUN) <= shown, "NOT_RUN names a command the README no longer shows"
    assert sum(map(len, RUN)) >= 5


@pytest.mark.parametrize("block", RUN, ids=[b[0].command for b in RUN])
def test_readme_examples_print_what_the_commands_print(block: list[Example], scratch) -> None:
    for example in block:
        result = CliRunner().invoke(main, example.argv, prog_name="mavplan", catch_exceptions=False)
        assert result.exit_code == example.exit_code, (example.command, result.output)
        assert matches(example.expected, result.output), (
            f"README shows under `$ {example.command}`:\n"
            + "\n".join(example.expected)
            + f"\n\nbut it prints:\n{result.output}"
        )


def test_the_unassigned_example_is_what_plan_prints(scratch) -> None:
    """The ```text block after "cut to 9 km": tiny-2x4 with every range 9 km."""
    text = README.read_text()
    intro = "with the ranges of `missions/tiny-2x4.yaml` cut to 9 km:"
    block = text.split(intro, 1)[1].split("```text\n", 1)[1].split("```", 1)[0]
    scenario = (ROOT / "missions" / "tiny-2x4.yaml").read_text()
    assert scenario.count("range: 40000") == 2
    (scratch / "short.yaml").write_text(scenario.replace("range: 40000", "range: 9000"))
    result = CliRunner().invoke(main, ["plan", "short.yaml", "--out", "out"])
    assert result.exit_code == 0, result.output
    assert matches(tuple(block.splitlines()), result.output), result.output


def test_matches_is_strict() -> None:
    out = "a table\nobjective 1.00 predicted\nwrote 3 files to out\n"
    assert matches(("objective ... predicted", "wrote 3 files to out"), out)
    assert not matches(("wrote 3 files to out", "objective ... predicted"), out)  # order
    assert not matches(("objective 2.00 predicted",), out)
    assert not matches(("wrote 3 files",), out)  # a whole line, not a prefix
