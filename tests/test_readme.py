"""The README's commands are the ones CI and users run."""

from __future__ import annotations

from tests.conftest import ROOT


def _ci_command() -> str:
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    return next(line for line in lines if line.startswith("python3 -m venv"))


def test_ci_runs_the_readme_test_command_exactly():
    readme = (ROOT / "README.md").read_text()
    blocks = readme.split("```sh\n")[1:3]
    demo, tests = (b.split("\n```", 1)[0].strip() for b in blocks)
    assert tests == _ci_command()
    assert demo.endswith("mavplan demo")
