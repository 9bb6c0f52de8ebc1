"""The bounds a scenario file must keep its values in, declared on the scenario's dataclasses.

Each bound is ``Annotated`` metadata on a field of :mod:`planner.scenario` (or
:mod:`planner.guidance`), so the values declare the scenario once; :mod:`planner.load` turns
the markers into its file schema. Plain values, no validation library: importing the scenario
costs nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Number:
    """A finite number, at least ``ge`` / more than ``gt``, at most ``le`` (each optional)."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None


@dataclass(frozen=True)
class Size:
    """A string's or a list's length: at least ``min``, at most ``max`` (each optional)."""

    min: int | None = None
    max: int | None = None


@dataclass(frozen=True)
class Check:
    """A check of the file's value before its type's: ``fn`` raises ValueError (its message
    says why) or returns the value."""

    fn: Callable[[Any], Any]


@dataclass(frozen=True)
class Exact:
    """The file's value must have the type already (a boolean is true or false, not 1)."""
