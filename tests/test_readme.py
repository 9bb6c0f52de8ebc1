"""The README's commands are the ones CI and users run."""

from __future__ import annotations

from tests.conftest import ROOT


def _ci_command() -> str:
    """The command .ci/run runs: its last line (before it, only comments, `set`, `cd` and
    the `export` of the firmware directories)."""
    lines = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line.strip()]
    assert all(line.startswith(("#", "set ", "cd ", "export MAVPLAN_")) for line in lines[:-1]), (
        lines
    )
    return lines[-1]


def test_ci_runs_the_readme_test_command_exactly():
    readme = (ROOT / "README.md").read_text()
    blocks = readme.split("```sh\n")[1:3]
    demo, tests = (b.split("\n```", 1)[0].strip() for b in blocks)
    assert tests == _ci_command()
    assert demo.endswith("mavplan demo")


def test_the_test_command_installs_chromium_on_a_fresh_machine():
    """tests/test_plan_html.py drives Debian's /usr/bin/chromium: the command installs it
    (and the package lists first, empty on a fresh machine) before the tests run."""
    command = _ci_command()
    install = "apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium"
    assert command.startswith(f"(test -x /usr/bin/chromium || ({install} chromium-driver)) && ")
    assert command.index("apt-get install") < command.index("python -m pytest")
    assert "sudo" not in command  # CI runs as root; a fresh container has no sudo
