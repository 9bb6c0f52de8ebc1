"""build_mission: home, takeoff, waypoints with acceptance radius on tasks, the end item."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from groundstation.mission_build import build_mission
from mavproto.items import Command, Frame
from planner.scenario import Scenario


def track_points(scenario: Scenario) -> tuple[np.ndarray, list[int]]:
    vehicle = scenario.vehicles[0]
    a, b = scenario.tasks[0].position, scenario.tasks[1].position
    wps = np.array([vehicle.position, (-400.0, 1500.0), a, (500.0, 3800.0), b])
    return wps, [2, 4]


@pytest.mark.parametrize("end", ["rtl", "loiter", "none"])
@pytest.mark.parametrize("takeoff", [False, True])
def test_mission_layout(tiny_scenario: Scenario, end: str, takeoff: bool) -> None:
    scenario = replace(
        tiny_scenario, mission=replace(tiny_scenario.mission, end=end, takeoff=takeoff)
    )
    vehicle = scenario.vehicles[0]
    wps, on_task = track_points(scenario)
    items = build_mission(scenario, vehicle, wps, on_task)
    assert [i.seq for i in items] == list(range(len(items)))
    home = items[0]
    assert (home.command, home.frame, home.current, home.z) == (16, Frame.GLOBAL, 1, 488.0)
    lat, lon = scenario.frame.to_geodetic(*vehicle.position)
    assert (home.x, home.y) == pytest.approx((lat, lon), abs=0.6e-7)
    body = items[1:]
    if takeoff:
        assert body[0].command == Command.NAV_TAKEOFF and body[0].param1 == 15.0
        assert body[0].frame == Frame.GLOBAL_RELATIVE_ALT and body[0].z == 120.0
        body = body[1:]
    if end != "none":
        *body, last = body
        if end == "rtl":
            assert last.command == Command.NAV_RETURN_TO_LAUNCH
        else:
            assert last.command == Command.NAV_LOITER_UNLIM
            assert last.param3 >= vehicle.r_min
            assert (last.x, last.y) == (body[-1].x, body[-1].y)
    assert len(body) == len(wps) - 1
    assert all(i.command == Command.NAV_WAYPOINT and i.frame == 3 and i.z == 120.0 for i in body)
    assert [i.param2 for i in body] == [0.0, 20.0, 0.0, 20.0]
    x, y = scenario.frame.to_local(np.array([i.x for i in body]), np.array([i.y for i in body]))
    assert np.allclose(np.column_stack([x, y]), wps[1:], atol=0.02)  # degE7 is about 1 cm
    assert all(i.x * 1e7 == pytest.approx(round(i.x * 1e7), abs=1e-6) for i in items)


def test_task_index_out_of_range_is_refused(tiny_scenario: Scenario) -> None:
    wps, _ = track_points(tiny_scenario)
    with pytest.raises(ValueError, match="out of range"):
        build_mission(tiny_scenario, tiny_scenario.vehicles[0], wps, [5])
