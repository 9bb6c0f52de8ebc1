"""`mavplan sitl`: the simulator's own command (:mod:`sitl_mock.cli`), one definition."""

from __future__ import annotations

from sitl_mock.cli import command

__all__ = ["command"]
