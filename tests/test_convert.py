"""`mavplan convert` between .waypoints and .plan, through the real click command."""

from __future__ import annotations

import math
from pathlib import Path

from click.testing import CliRunner

from groundstation.cli import main
from groundstation.formats.qgc_plan import read_plan, write_plan
from groundstation.formats.waypoints import read_waypoints, write_waypoints
from mavproto.items import Command, Frame, MissionItem
from tests.mavwp_load import mavwp_items

ZONE = ((45.80, 126.70), (45.80, 126.80), (45.90, 126.75))


def mission() -> list[MissionItem]:
    return [
        MissionItem(0, Command.NAV_WAYPOINT, Frame.GLOBAL, current=1, x=45.75, y=126.63, z=150.0),
        MissionItem(1, Command.NAV_WAYPOINT, param2=100.0, x=45.912345678, y=126.123456789, z=1000),
        MissionItem(2, Command.NAV_LOITER_UNLIM, param3=1910.0, x=45.95, y=126.2, z=1000.0),
    ]


def run(*args: str):
    return CliRunner().invoke(main, ["convert", *args])


def test_waypoints_to_plan_and_back(tmp_path: Path) -> None:
    src = write_waypoints(tmp_path / "a.waypoints", mission())
    result = run(str(src), str(tmp_path / "b.plan"))
    assert result.exit_code == 0, result.output
    assert "3 items" in result.output
    plan = read_plan(tmp_path / "b.plan")
    assert plan.home == (45.75, 126.63, 150.0)
    result = run(str(tmp_path / "b.plan"), str(tmp_path / "c.waypoints"))
    assert result.exit_code == 0, result.output
    assert (tmp_path / "c.waypoints").read_text() == src.read_text()
    theirs = mavwp_items(tmp_path / "c.waypoints")
    assert len(theirs) == 3
    assert math.isclose(theirs[1].x, 45.912345678, abs_tol=1e-7)


def test_plan_fence_is_reported_as_dropped(tmp_path: Path) -> None:
    write_plan(tmp_path / "a.plan", mission(), [ZONE])
    result = CliRunner().invoke(
        main, ["convert", str(tmp_path / "a.plan"), str(tmp_path / "b.waypoints")]
    )
    assert result.exit_code == 0
    assert "1 geofence polygon(s) not written" in result.output
    items = read_waypoints(tmp_path / "b.waypoints")
    assert [i.command for i in items] == [16, 16, 17]


def test_errors_are_one_line_and_write_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tx\t2\t3\t1\n")
    cases = [
        ([str(bad), str(tmp_path / "out.plan")], "line 2"),
        ([str(tmp_path / "none.plan"), str(tmp_path / "out.waypoints")], "cannot read"),
        ([str(bad), str(tmp_path / "out.kml")], "unknown mission file type '.kml'"),
        ([str(bad), str(tmp_path / "no" / "dir" / "out.plan")], "line 2"),
    ]
    write_waypoints(tmp_path / "good.waypoints", mission())
    cases.append(
        ([str(tmp_path / "good.waypoints"), str(tmp_path / "no" / "out.plan")], "does not exist")
    )
    for args, what in cases:
        result = run(*args)
        assert result.exit_code == 1, args
        assert what in result.output, (args, result.output)
        assert "Traceback" not in result.output
        assert len(result.output.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.waypoints", "good.waypoints"]
