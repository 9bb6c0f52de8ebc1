"""The tracks layer's one retry policy (planner.tracks.retry): fallbacks in order, the closed
loop's rounds bounded by MAX_RETRIES, the best attempt kept."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner.tracks.flyable as flyable
from planner.load import load_scenario
from planner.pipeline import plan_scenario
from planner.tracks.retry import (
    LOOP_CLEARANCE_MARGIN,
    MAX_RETRIES,
    RETRY_RUN_IN_FACTOR,
    RetryPolicy,
    Round,
    fallbacks,
)


def _policy(**kw) -> RetryPolicy:
    args = dict(
        acceptance_radius=100.0,
        safety=3000.0,
        margin=50.0,
        floor=2960.0,
        room=500.0,
        closest=4000.0,
    )
    args.update(kw)
    return RetryPolicy(**args)


def test_fallbacks_go_from_the_design_to_the_plainest_track_in_order():
    def run_in(a: float) -> float:
        return 100.0 * a

    builds = fallbacks([(3050.0, None), (3000.0, "plain")], 1900.0, 2850.0, run_in)
    # per level: the given route then re-planned, each: designed, no run-ins, r_min
    assert [b.safety for b in builds] == [3050.0] * 6 + [3000.0] * 6
    assert [b.replan for b in builds[:6]] == [None] * 3 + [3050.0 + 1900.0] * 3
    assert [(b.turn_radius, b.run_in) for b in builds[:3]] == [
        (2850.0, run_in),
        (2850.0, None),
        (None, None),
    ]
    assert builds[0].notes == ()
    assert builds[1].notes == ("built without run-ins to its tasks (no room)",)
    assert "planned at r_min, not 2850 m" in builds[2].notes[-1]
    assert builds[3].notes[-1] == "route re-planned with 4950 m clearance"
    assert all(b.notes[-1] == "plain" for b in builds[6:])
    # the error reported when nothing works: the plainest request's own
    assert [k for k, b in enumerate(builds) if b.reported] == [6]


def test_without_a_design_there_is_one_geometry_per_route():
    builds = fallbacks([(1000.0, None)], 500.0, None, None)
    assert [(b.turn_radius, b.run_in, b.replan) for b in builds] == [
        (None, None, None),
        (None, None, 1500.0),
    ]


def test_levels_keep_room_for_the_chords_where_the_stops_allow_it():
    policy = _policy()
    first = policy.first(3)
    assert first == Round((1.0, 1.0, 1.0), 0.0)
    assert [s for s, _ in policy.levels(first, True)] == [3050.0, 3000.0]
    assert policy.levels(first, False) == [(3000.0, None)]
    close = _policy(closest=3020.0)
    assert [s for s, _ in close.levels(first, True)] == [3000.0]
    # a round asking for extra clearance has no plain fallback: the loop keeps its best
    assert policy.levels(Round((1.0,), 20.0), True) == [(3070.0, None)]
    assert close.levels(Round((1.0,), 20.0), True) == []


def test_next_round_lengthens_late_run_ins_and_widens_cut_tracks():
    policy = _policy()
    rnd = policy.first(3)
    assert policy.next_round(rnd, np.array([10.0, 20.0, 30.0]), {}) is None
    late = policy.next_round(rnd, np.array([10.0, 85.0, 30.0]), {})
    assert late == Round((1.0, RETRY_RUN_IN_FACTOR, 1.0), 0.0)
    # flown 2950 m from Z1 where the track kept 3060 m: 3060 + 1.5 * 10 - 3050 = 25 m more
    cut = policy.next_round(rnd, np.array([10.0, 20.0, 30.0]), {"Z1": (2950.0, 3060.0)})
    assert cut is not None and cut.extra == pytest.approx(25.0)
    # at least LOOP_CLEARANCE_MARGIN more each round, never beyond the room the stops leave
    again = policy.next_round(cut, np.zeros(3), {"Z1": (2958.0, 3070.0)})
    assert again is not None and again.extra == pytest.approx(25.0 + LOOP_CLEARANCE_MARGIN)
    tight = _policy(room=30.0)
    assert tight.next_round(Round((1.0,), 30.0), np.zeros(1), {"Z1": (2950.0, 3080.0)}) is None


def test_score_prefers_fewer_failures_then_less_shortfall_then_smaller_misses():
    policy = _policy()
    clean = policy.score(np.array([50.0]), {})
    missed = policy.score(np.array([150.0]), {})
    cut = policy.score(np.array([50.0]), {"Z1": (2950.0, 3060.0)})
    assert clean < missed < cut  # one failure each; the cut also falls 10 m short
    assert policy.score(np.array([40.0]), {}) < clean
    assert math.isfinite(policy.score(np.zeros(0), {})[2])


@pytest.mark.timeout(300)
def test_no_vehicle_is_smoothed_more_than_max_retries_plus_one_times(monkeypatch):
    # Run-ins a third as long as designed: tasks are flown too far off and the loop retries.
    from planner.tracks.turns import run_in_length

    monkeypatch.setattr(flyable, "run_in_length", lambda v, a: run_in_length(v, a) / 3.0)
    calls: dict[str, int] = {}
    real = flyable.smooth_builds

    def spy(legs, builds, **kw):
        calls[kw["vehicle_id"]] = calls.get(kw["vehicle_id"], 0) + 1
        return real(legs, builds, **kw)

    monkeypatch.setattr(flyable, "smooth_builds", spy)
    scenario = load_scenario("missions/paper-4x12.yaml")
    plan_scenario(scenario)
    assert max(calls.values()) > 1  # some vehicle was re-smoothed
    assert max(calls.values()) <= MAX_RETRIES + 1
