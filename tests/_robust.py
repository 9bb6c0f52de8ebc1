"""Shared helpers of the tests/test_robust_*.py files: run the CLI, check the error contract."""

from __future__ import annotations

import copy
from pathlib import Path

import yaml
from click.testing import CliRunner

from groundstation.cli import main
from tests.conftest import MISSIONS

TINY = MISSIONS / "tiny-2x4.yaml"


def run(*args: str):
    """``mavplan ARGS`` in-process; exceptions are caught by click's runner, not re-raised."""
    return CliRunner().invoke(main, list(args))


def assert_one_line_error(result, code: int = 1, what: str | None = None) -> None:
    """Exit ``code``, exactly one ``Error:`` line (usage errors add click's usage lines), no
    traceback and no exception escaping the command."""
    out = result.output
    assert result.exit_code == code, (result.exit_code, out, result.exception)
    assert "Traceback" not in out
    if result.exception is not None:
        assert isinstance(result.exception, SystemExit), repr(result.exception)
    lines = [line for line in out.strip().splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("Error")]
    assert len(errors) == 1, out
    if code == 1:
        assert len(lines) == 1, out
    if what is not None:
        assert what in errors[0], (what, errors[0])


def tiny() -> dict:
    """The tiny scenario as data (a fresh copy to mutate)."""
    return copy.deepcopy(yaml.safe_load(TINY.read_text()))


def write_scenario(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc))
    return path
