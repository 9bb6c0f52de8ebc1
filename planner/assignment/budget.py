"""The search budget: ``--time-limit`` seconds as a deterministic count of work units.

A wall-clock limit would make the plan depend on the machine's load. Instead the heuristics
count *work units*: one unit per (candidate task, route position) cell that
:func:`planner.assignment.insertion.insertion_gains` evaluates, and per route order that
:func:`planner.assignment.insertion.evaluate_orders` evaluates, plus a fixed
:data:`CALL_UNITS` per call (and per task choice of an insertion) for the interpreter's
overhead. A time limit of T seconds is ``T * UNITS_PER_SECOND`` units, a rate measured on
the reference machine, the 2-core machine CI runs on (2026-12-22: the ALNS on the 20 x 200
instance of ``benchmarks/assign.py`` ran 4.9e6 units per CPU second on the pairwise model,
5.2e6 and 4.7e6 in the two phases with the turn model; an earlier, faster machine ran
8.5e6). So the same problem, seed and time limit give the same plan on any machine, in
about T seconds of CPU on the reference one (less on a faster one, more on a slower or
busier one); construction and the final set partitioning and local search come on top
(about 0.6 s at 20 x 200 pairwise, 1.9 s with the turn model, but about 28 s at 50 x 1000
with the turn model, whose local searches are not counted against the budget). Small
problems stop earlier, once the search stalls (:mod:`.lns`).
"""

from __future__ import annotations

import math

from planner.errors import MavplanError

#: The default ``--time-limit`` (s): 20 x 200 stays within 10 s of assignment compute.
DEFAULT_TIME_LIMIT_S = 8.0
#: Work units per second of the LNS on the reference machine (calibrated, see the docstring).
UNITS_PER_SECOND = 5.0e6
#: Units charged per kernel call, whatever its size (the interpreter's fixed cost).
CALL_UNITS = 600
#: Units per cell on a turn-aware problem (its kernels cost about this much more per cell:
#: measured on the 20 x 200 pipeline instance, 1.1e6 against 8.5e6 units per CPU second).
TURN_WEIGHT = 8
#: The largest accepted time limit (one day).
MAX_TIME_LIMIT_S = 86_400.0


class TimeLimitError(MavplanError):
    """A time limit that is not a positive finite number of seconds."""


def check_time_limit(seconds: float) -> float:
    """``seconds`` as a float if it is a valid time limit; :class:`TimeLimitError` otherwise."""
    value = float(seconds)
    if not (math.isfinite(value) and 0 < value <= MAX_TIME_LIMIT_S):
        raise TimeLimitError(
            f"time limit must be a number of seconds > 0 and <= {MAX_TIME_LIMIT_S:g}, "
            f"got {seconds!r}"
        )
    return value


def units(seconds: float) -> int:
    """The work budget of a time limit of ``seconds``."""
    return int(check_time_limit(seconds) * UNITS_PER_SECOND)


class Meter:
    """A running count of work units (single-threaded: the assignment runs on one thread)."""

    def __init__(self) -> None:
        self.used = 0

    def add(self, cells: int, turns: bool = False) -> None:
        self.used += (CALL_UNITS + int(cells)) * (TURN_WEIGHT if turns else 1)


#: The one meter every kernel charges; a search reads it before and after.
meter = Meter()
