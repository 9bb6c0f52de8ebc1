"""QGroundControl .plan files: the documented layout, round trips, QGC's own output, errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from groundstation.fence import fence_items, zones_from_fence_items
from groundstation.formats.qgc_plan import (
    FenceCircle,
    FencePolygon,
    plan_document,
    read_plan,
    write_plan,
)
from groundstation.formats.waypoints import MissionFileError
from mavproto.items import Command, Frame, MissionItem, MissionType

ZONE = ((45.80, 126.70), (45.80, 126.80), (45.90, 126.75))
HOME = (45.75, 126.63, 150.0)


def mission() -> list[MissionItem]:
    return [
        MissionItem(
            0, Command.NAV_WAYPOINT, Frame.GLOBAL, current=1, x=HOME[0], y=HOME[1], z=HOME[2]
        ),
        MissionItem(1, Command.NAV_TAKEOFF, param1=15.0, x=45.75, y=126.63, z=1000.0),
        MissionItem(2, Command.NAV_WAYPOINT, param2=100.0, x=45.912345678, y=126.123456789, z=1000),
        MissionItem(3, Command.NAV_WAYPOINT, param4=math.nan, x=45.95, y=126.2, z=1000.0),
        MissionItem(4, Command.NAV_RETURN_TO_LAUNCH),
    ]


def test_document_follows_qgc_plan_format() -> None:
    doc = plan_document(mission(), [ZONE], cruise_speed=200.0)
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    assert doc["groundStation"] == "mavplan"
    m = doc["mission"]
    assert m["version"] == 2 and m["firmwareType"] == 3 and m["vehicleType"] == 1
    assert m["cruiseSpeed"] == 200.0
    assert m["plannedHomePosition"] == list(HOME)
    assert len(m["items"]) == len(mission()) - 1  # home lives in plannedHomePosition
    first = m["items"][0]
    assert set(first) == {"autoContinue", "command", "doJumpId", "frame", "params", "type"}
    assert first["type"] == "SimpleItem" and first["command"] == 22 and first["frame"] == 3
    assert first["params"] == [15, 0, 0, 0, 45.75, 126.63, 1000]
    assert [i["doJumpId"] for i in m["items"]] == [1, 2, 3, 4]
    assert m["items"][2]["params"][3] is None  # NaN as QGC writes it
    fence = doc["geoFence"]
    assert fence["version"] == 2 and fence["circles"] == []
    assert fence["polygons"] == [
        {"inclusion": False, "polygon": [list(v) for v in ZONE], "version": 1}
    ]
    assert doc["rallyPoints"] == {"points": [], "version": 2}
    json.dumps(doc, allow_nan=False)  # strict JSON


def test_round_trip(tmp_path: Path) -> None:
    path = write_plan(
        tmp_path / "m.plan",
        mission(),
        [ZONE],
        fence_circles=[FenceCircle((45.7, 126.6), 500.0, inclusion=True)],
        rally_points=[(45.71, 126.61, 100.0)],
        cruise_speed=200.0,
    )
    plan = read_plan(path)
    assert plan.home == HOME
    assert plan.fence_polygons == (FencePolygon(ZONE, inclusion=False),)
    assert plan.exclusion_polygons == [ZONE]
    assert plan.fence_circles == (FenceCircle((45.7, 126.6), 500.0, inclusion=True),)
    assert plan.rally_points == ((45.71, 126.61, 100.0),)
    assert plan.cruise_speed == 200.0 and plan.firmware_type == 3 and plan.vehicle_type == 1
    assert len(plan.items) == len(mission())
    for a, b in zip(mission(), plan.items, strict=True):
        assert a.seq == b.seq and a.current == b.current
        assert a.same_on_wire(b)
        assert (a.x, a.y) == (b.x, b.y)  # JSON keeps every digit
    assert math.isnan(plan.items[3].param4)


def test_explicit_home_overrides_item_zero(tmp_path: Path) -> None:
    plan = read_plan(write_plan(tmp_path / "m.plan", mission(), home=(1.0, 2.0, 3.0)))
    assert plan.home == (1.0, 2.0, 3.0)
    assert (plan.items[0].x, plan.items[0].y, plan.items[0].z) == (1.0, 2.0, 3.0)


def test_reads_a_plan_written_by_qgroundcontrol(tmp_path: Path) -> None:
    # Shaped like QGC 4.x output: extra keys, null params, AltitudeMode fields.
    doc = {
        "fileType": "Plan",
        "geoFence": {
            "circles": [],
            "polygons": [
                {
                    "inclusion": True,
                    "polygon": [[47.39, 8.54], [47.40, 8.54], [47.40, 8.55]],
                    "version": 1,
                }
            ],
            "version": 2,
        },
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 15,
            "firmwareType": 12,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": 5,
            "items": [
                {
                    "AMSLAltAboveTerrain": None,
                    "Altitude": 50,
                    "AltitudeMode": 1,
                    "autoContinue": True,
                    "command": 22,
                    "doJumpId": 1,
                    "frame": 3,
                    "params": [15, 0, 0, None, 47.3985099, 8.5451002, 50],
                    "type": "SimpleItem",
                },
            ],
            "plannedHomePosition": [47.3977419, 8.545594, 487.989],
            "vehicleType": 2,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    path = tmp_path / "qgc.plan"
    path.write_text(json.dumps(doc, indent=4))
    plan = read_plan(path)
    assert plan.home == (47.3977419, 8.545594, 487.989)
    assert plan.items[0].frame == Frame.GLOBAL and plan.items[0].current == 1
    assert plan.items[1].command == 22 and math.isnan(plan.items[1].param4)
    assert plan.items[1].x == 47.3985099
    assert plan.fence_polygons[0].inclusion is True
    assert plan.exclusion_polygons == []
    assert plan.firmware_type == 12 and plan.vehicle_type == 2


@pytest.mark.parametrize(
    ("mutate", "what"),
    [
        (lambda d: d.update(fileType="Mission"), "fileType"),
        (lambda d: d.update(version=2), "only version 1"),
        (lambda d: d.pop("mission"), "missing key 'mission'"),
        (lambda d: d["mission"].pop("plannedHomePosition"), "plannedHomePosition"),
        (lambda d: d["mission"]["items"][0].update(type="ComplexItem"), "mission.items[0]: type"),
        (lambda d: d["mission"]["items"][1]["params"].pop(), "mission.items[1].params: 6 values"),
        (lambda d: d["mission"]["items"][1]["params"].__setitem__(4, "x"), "is not a number"),
        (lambda d: d["mission"]["items"][0].update(command=16.5), "mission.items[0].command"),
        (lambda d: d["geoFence"]["polygons"][0]["polygon"].pop(), "need at least 3"),
    ],
)
def test_malformed_plan_names_the_key(tmp_path: Path, mutate, what: str) -> None:
    doc = plan_document(mission(), [ZONE])
    mutate(doc)
    path = tmp_path / "bad.plan"
    path.write_text(json.dumps(doc))
    with pytest.raises(MissionFileError) as err:
        read_plan(path)
    assert str(path) in str(err.value) and what in str(err.value)


def test_not_json_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.plan"
    path.write_text('{\n  "fileType": "Plan",\n  oops\n}\n')
    with pytest.raises(MissionFileError, match=r"line 3: not valid JSON"):
        read_plan(path)
    path.write_text("")
    with pytest.raises(MissionFileError, match="empty file"):
        read_plan(path)


def test_fence_items_follow_the_mavlink_fence_protocol() -> None:
    square = ((1.0, 2.0), (1.0, 2.1), (1.1, 2.1), (1.1, 2.0))
    items = fence_items([ZONE, square])
    assert [i.seq for i in items] == list(range(7))
    assert all(i.command == Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION for i in items)
    assert all(i.mission_type == MissionType.FENCE and i.frame == Frame.GLOBAL for i in items)
    assert [i.param1 for i in items] == [3.0] * 3 + [4.0] * 4
    assert [(i.x, i.y) for i in items[3:]] == list(square)
    assert zones_from_fence_items(items) == [ZONE, square]


def test_zones_from_fence_items_rejects_broken_polygons() -> None:
    items = fence_items([ZONE])
    with pytest.raises(MissionFileError, match="ends after 2"):
        zones_from_fence_items(items[:2])
    bad = [*items[:2], MissionItem(2, 5002, 0, param1=4.0, x=1, y=1, mission_type=1)]
    with pytest.raises(MissionFileError, match="fence item 2"):
        zones_from_fence_items(bad)
    with pytest.raises(ValueError):
        fence_items([ZONE[:2]])
