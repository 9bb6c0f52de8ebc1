"""The solver registry: every assignment solver's name, one-line help and function, in one place.

A solver is one module of :mod:`planner.assignment` that decorates its entry function with
:func:`register`; :func:`solvers` imports every module of the package once, so adding a
solver is adding a module. The ``--solver`` help of ``mavplan plan`` (:func:`help_text`) and
the "unknown solver" error (:func:`get`) are derived from the registry.

A registered function takes ``(problem, *, seed, time_limit_s, **options)`` and returns a
:class:`Solution`: the routes (task indices per vehicle) and whether they are proven optimal
on the problem's own model.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache

from planner.errors import MavplanError


class UnknownSolverError(MavplanError):
    """The solver name is not registered."""


@dataclass(frozen=True)
class Solution:
    """What a solver returns: per vehicle the task indices in visiting order."""

    routes: Sequence[Sequence[int]]
    optimal: bool = False  # proven optimal on the problem's own model (turns included)


@dataclass(frozen=True)
class Solver:
    name: str
    help: str  # one line, for ``mavplan plan --help``
    fn: Callable[..., Solution]
    rank: int  # position in the help text (the default first)
    budgeted: bool  # searches within ``time_limit_s`` (else the limit is ignored)


_REGISTERED: dict[str, Solver] = {}


def register(
    name: str, help: str, rank: int = 50, budgeted: bool = False
) -> Callable[[Callable], Callable]:
    """Decorator: register the decorated function as solver ``name`` (``budgeted``: it
    searches within the time limit it is given)."""

    def decorate(fn: Callable[..., Solution]) -> Callable[..., Solution]:
        if name in _REGISTERED and _REGISTERED[name].fn is not fn:
            raise ValueError(f"solver {name!r} registered twice")
        _REGISTERED[name] = Solver(name, help, fn, rank, budgeted)
        return fn

    return decorate


@cache
def solvers() -> dict[str, Solver]:
    """Every registered solver, in help order (every module of the package imported once)."""
    package = importlib.import_module("planner.assignment")
    for info in pkgutil.iter_modules(package.__path__):
        importlib.import_module(f"planner.assignment.{info.name}")
    return dict(sorted(_REGISTERED.items(), key=lambda kv: (kv[1].rank, kv[0])))


def names() -> list[str]:
    """The solver names, in help order."""
    return list(solvers())


def get(name: str) -> Solver:
    """The solver ``name``; :class:`UnknownSolverError` naming the valid ones otherwise."""
    try:
        return solvers()[name]
    except KeyError:
        choices = ", ".join(names())
        raise UnknownSolverError(f"unknown solver {name!r}; choose one of: {choices}") from None


def help_text() -> str:
    """One line per solver: ``name: help``, the default first."""
    return "; ".join(f"{s.name}: {s.help}" for s in solvers().values())
