"""Small things an operator meets at the command line: hints, help, exit codes."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from groundstation.cli import main

pytestmark = pytest.mark.timeout(60)


def _run(*args: str):
    return CliRunner().invoke(main, list(args))


@pytest.mark.parametrize(
    ("typed", "meant"), [("uplaod", "upload"), ("plna", "plan"), ("down", "download")]
)
def test_mistyped_command_is_a_usage_error_with_did_you_mean(typed, meant):
    res = _run(typed)
    assert res.exit_code == 2, res.output
    assert f"No such command '{typed}'. Did you mean '{meant}'?" in res.output


def test_unlike_command_lists_the_commands_without_a_guess():
    res = _run("xyzzy")
    assert res.exit_code == 2
    assert "Did you mean" not in res.output and "Commands: validate, route, plan" in res.output


def test_nack_with_an_unknown_code_lists_the_valid_ones():
    res = _run("sitl", "--nack", "FOO@2", "--duration", "0")
    assert res.exit_code == 1, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert "'FOO' is not a MAV_MISSION_RESULT; valid codes:" in lines[0]
    assert "NO_SPACE (4)" in lines[0] and "DENIED (14)" in lines[0]
    assert "ACCEPTED" not in lines[0] and "ENUM_END" not in lines[0]


def test_a_valid_nack_code_parses_by_name_or_number():
    from sitl_mock.faults import parse_nack

    assert parse_nack("DENIED@2") == (14, 2)
    assert parse_nack("4@0") == (4, 0)


@pytest.mark.parametrize("cmd", ["download", "clear"])
def test_type_option_has_help(cmd):
    res = _run(cmd, "--help")
    assert res.exit_code == 0
    block = res.output.split("--type", 1)[1].split("\n  -", 1)[0]
    assert "Which list" in block, block
