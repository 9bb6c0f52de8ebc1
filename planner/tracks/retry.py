"""When a vehicle's track is built again, and how: the one retry policy of the tracks layer.

Two kinds of retry, both decided here and nowhere else:

- **Fallbacks** (:func:`fallbacks`), when no track meets every bound with what was asked for.
  For each clearance level in order (the pipeline's: the safety distance plus room for the
  waypoint chords, then the safety distance alone, noted), for the route as predicted and then
  re-planned with clearance ``safety + min(r_min, safety)`` (more room to turn, noted): the
  designed geometry (planned turn radius and run-ins), then without run-ins (noted), then at
  the minimum radius (noted). The first build that meets every bound is the track; when none
  does, the error is the first build's of the last level (the plainest thing asked for).
- **The closed loop** (:class:`RetryPolicy`), after the track's waypoints have been flown by
  the vehicle's guidance: a task flown farther off than ``RETRY_MISS_FRACTION`` of its
  acceptance radius gets a run-in ``RETRY_RUN_IN_FACTOR`` times longer; a zone flown inside
  the clearance floor gets a track that keeps more clearance (its clearance where the flight
  cut plus ``RETRY_CLEARANCE_FACTOR`` times the shortfall, at least ``LOOP_CLEARANCE_MARGIN``
  more each round, as far as the stops leave room). At most ``MAX_RETRIES`` rounds after the
  first; the best attempt (:meth:`RetryPolicy.score`) is kept.

Pure decisions: this module builds and flies nothing (:mod:`planner.tracks.smooth` builds,
:mod:`planner.tracks.flyable` flies).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: Re-smoothings of the closed loop after its first track.
MAX_RETRIES = 3
#: A task flown farther off than this fraction of its acceptance radius gets a longer run-in.
RETRY_MISS_FRACTION = 0.8
#: Factor on such a task's run-in per round.
RETRY_RUN_IN_FACTOR = 1.6
#: A zone the loop's flight passes closer than the clearance floor plus this (m) gets more
#: clearance: the loop's coarser flight and the flight check's differ by a few metres.
LOOP_CLEARANCE_MARGIN = 10.0
#: Where the flown path cuts the floor, the track is rebuilt keeping its clearance at the cut
#: plus this factor times the shortfall (the flown path moves out by less than the track),
#: and at least LOOP_CLEARANCE_MARGIN more than the round before.
RETRY_CLEARANCE_FACTOR = 1.5

RunIn = Callable[[float], float]


@dataclass(frozen=True)
class Build:
    """One way to build a track: the clearance it keeps, the geometry of its turns, whether
    its legs are re-planned first (with clearance ``replan``), and what the track says when
    this is the build that worked."""

    safety: float
    turn_radius: float | None
    run_in: RunIn | None
    replan: float | None = None
    notes: tuple[str, ...] = ()
    reported: bool = False  # its failure is the one reported when every build fails


def fallbacks(
    levels: Sequence[tuple[float, str | None]],
    r_min: float,
    turn_radius: float | None,
    run_in: RunIn | None,
) -> list[Build]:
    """The builds to try in order, for clearance levels ``(safety, note when used)``."""
    out: list[Build] = []
    for n, (safety, note) in enumerate(levels):
        wider = safety + min(r_min, safety)
        for replan in (None, wider):
            for k, (radius, runs, said) in enumerate(_geometries(turn_radius, run_in)):
                notes = list(said)
                if replan is not None:
                    notes.append(f"route re-planned with {wider:.0f} m clearance")
                if note:
                    notes.append(note)
                first_of_last = n == len(levels) - 1 and replan is None and k == 0
                out.append(Build(safety, radius, runs, replan, tuple(notes), first_of_last))
    return out


def _geometries(
    turn_radius: float | None, run_in: RunIn | None
) -> list[tuple[float | None, RunIn | None, tuple[str, ...]]]:
    """The designed geometry, then without run-ins, then at the minimum radius, with notes."""
    no_run_in = ("built without run-ins to its tasks (no room)",)
    tries: list[tuple[float | None, RunIn | None, tuple[str, ...]]] = [(turn_radius, run_in, ())]
    if run_in is not None:
        tries.append((turn_radius, None, no_run_in))
    if turn_radius is not None:
        at_r_min = (f"turns at its tasks planned at r_min, not {turn_radius:.0f} m (no room)",)
        tries.append((None, None, (no_run_in if run_in is not None else ()) + at_r_min))
    return tries


@dataclass(frozen=True)
class Round:
    """What one round of the closed loop asks of the smoothing: each task's run-in scale, and
    the clearance ``extra`` (m) beyond the safety distance plus the waypoint chords' room."""

    run_in_scale: tuple[float, ...]
    extra: float = 0.0


@dataclass(frozen=True)
class RetryPolicy:
    """The closed loop's decisions for one vehicle.

    ``floor`` is the loop's clearance floor (the flight check's plus ``LOOP_CLEARANCE_MARGIN``),
    ``margin`` the waypoint chords' room (``mission.max_deviation``), ``room`` the most extra
    clearance the stops leave (inf without zones), ``closest`` the distance of the stop nearest
    a zone (inf without zones).
    """

    acceptance_radius: float
    safety: float
    margin: float
    floor: float
    room: float
    closest: float
    max_retries: int = MAX_RETRIES

    def first(self, n_tasks: int) -> Round:
        """The first round: run-ins as designed, no extra clearance."""
        return Round((1.0,) * n_tasks)

    def levels(self, rnd: Round, has_zones: bool) -> list[tuple[float, str | None]]:
        """The clearance levels of round ``rnd``: the safety distance plus the chords' room
        (and ``extra``) where the stops leave it, then, in a round without ``extra``, the
        safety distance alone (noted). Empty: the round asks for more than the stops allow."""
        if not has_zones or self.margin + rnd.extra <= 0:
            return [(self.safety, None)]
        wide = self.safety + self.margin + rnd.extra
        out: list[tuple[float, str | None]] = [(wide, None)] if self.closest >= wide else []
        if rnd.extra <= 0:
            note = (
                f"track keeps {self.safety:g} m from the zones but not the extra "
                f"{self.margin:g} m for waypoint chords: the waypoint line may pass up to "
                f"{self.margin:g} m inside the safety distance"
            )
            out.append((self.safety, note))
        return out

    def score(self, miss: np.ndarray, cuts: Mapping[str, tuple[float, float]]) -> tuple:
        """Lower is better: tasks outside the radius plus zones flown inside the floor, then
        the shortfall below the floor (m), then the worst miss (m)."""
        return (
            int((miss > self.acceptance_radius).sum()) + len(cuts),
            float(sum(self.floor - flown for flown, _ in cuts.values())),
            float(miss.max(initial=0.0)),
        )

    def next_round(
        self, rnd: Round, miss: np.ndarray, cuts: Mapping[str, tuple[float, float]]
    ) -> Round | None:
        """The round after ``rnd`` given each task's miss (m) and, per zone flown inside the
        floor, (flown clearance, the track's clearance there); None when nothing is to fix."""
        late = miss > RETRY_MISS_FRACTION * self.acceptance_radius
        wider = rnd.extra
        if cuts:
            # The track's own clearance where the flown path cuts, plus the shortfall: the
            # cut may be an overshoot on a turn that passes the zone with room to spare.
            want = max(
                track + RETRY_CLEARANCE_FACTOR * (self.floor - flown)
                for flown, track in cuts.values()
            )
            base = self.safety + self.margin
            wider = min(self.room, max(rnd.extra + LOOP_CLEARANCE_MARGIN, want - base))
        if not late.any() and wider <= rnd.extra:
            return None
        scale = tuple(
            s * RETRY_RUN_IN_FACTOR if bad else s
            for s, bad in zip(rnd.run_in_scale, late, strict=True)
        )
        return Round(scale, max(rnd.extra, wider))
