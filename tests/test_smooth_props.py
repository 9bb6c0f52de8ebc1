"""Property tests: on random scenes every track meets the guarantees, or a clear error says why."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.errors import PlanningError
from planner.tracks.smooth import smooth_route
from tests.smooth_scenes import Scene, assert_measured_flyable, random_scene


def _smooth(scene: Scene, vehicle_id: str, designed: bool = False):
    # designed: the autopilot's geometry (planner.tracks.turns) for a vehicle whose L1 distance is
    # 0.5 r_min (the paper's 200 m/s, 6 deg/s): turns at 1.5 r_min, run-ins of 0.75 r_min.
    extra = {}
    if designed:
        extra = {
            "turn_radius": 1.5 * scene.r_min,
            "run_in": lambda a: 0.75 * scene.r_min * min(1.0, a / math.radians(30.0)),
        }
    return smooth_route(
        scene.legs,
        vehicle_id=vehicle_id,
        r_min=scene.r_min,
        safety_distance=scene.safety,
        zones=scene.zones,
        start_heading=scene.heading,
        return_home=scene.return_home,
        **extra,
    )


def _tasks(scene: Scene) -> np.ndarray:
    n_tasks = len(scene.stops) - 1 - int(scene.return_home)
    return scene.stops[1 : 1 + n_tasks]


def _outcome(scene: Scene, vehicle_id: str, designed: bool = False) -> bool:
    """True when a flyable track came out, False for a PlanningError naming the vehicle."""
    try:
        track = _smooth(scene, vehicle_id, designed)
    except PlanningError as exc:
        assert str(exc).startswith(f"vehicle {vehicle_id}: "), str(exc)
        return False
    tasks = _tasks(scene)
    # re-measured here, not by check_track (which smooth_route has already passed)
    assert_measured_flyable(
        track.points, scene.r_min, scene.safety, scene.zones, tasks, scene.heading
    )
    assert np.allclose(track.points[0], scene.stops[0])
    assert np.allclose(track.points[-1], scene.stops[-1])
    assert np.allclose(track.points[list(track.task_indices)], tasks, atol=1e-6)
    return True


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), wide=st.booleans(), designed=st.booleans())
def test_random_scene_gives_a_flyable_track_or_a_clear_error(seed, wide, designed):
    scene = random_scene(seed, (1.0, 2.5) if wide else (0.2, 1.0))
    if scene is not None:
        _outcome(scene, f"v{seed}", designed)


@pytest.mark.parametrize("designed", [False, True])
def test_almost_every_random_scene_is_smoothed(designed):
    # Failures are scenes that truly leave no room (a task in a notch between two zones'
    # margins), but they must stay rare: count them over fixed seeds.
    results = {}
    for rmin_factor in ((0.2, 1.0), (1.0, 2.5)):
        scenes = [random_scene(seed, rmin_factor) for seed in range(200, 230)]
        ok = [_outcome(s, f"s{i}", designed) for i, s in enumerate(scenes) if s is not None]
        results[rmin_factor] = sum(ok) / len(ok)
    # Measured over 150 seeds each: 149 / 150 in both ranges.
    assert results[(0.2, 1.0)] >= 0.93, results
    assert results[(1.0, 2.5)] >= 0.93, results
