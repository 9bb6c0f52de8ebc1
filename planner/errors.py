"""Errors a user can act on. The CLI prints their message on one line and exits 1."""

from __future__ import annotations


class MavplanError(Exception):
    """Base of every error that reaches the user as a one-line message."""


class ScenarioError(MavplanError):
    """A scenario file is unreadable or invalid; ``problems`` lists every problem found."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = source
        self.problems = list(problems)
        if len(self.problems) == 1:
            super().__init__(f"{source}: {self.problems[0]}")
        else:
            lines = "\n".join(f"  {source}: {p}" for p in self.problems)
            super().__init__(f"{source}: {len(self.problems)} problems\n{lines}")


class UnreachableError(MavplanError):
    """No safe path exists between two points."""


class PlanningError(MavplanError):
    """A plan cannot meet its constraints (says which vehicle, where and why)."""
