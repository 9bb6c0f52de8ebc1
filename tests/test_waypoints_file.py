"""QGC WPL 110 files: our writer against pymavlink's loader, its writer against our reader."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.formats.waypoints import (
    MissionFileError,
    format_waypoints,
    read_waypoints,
    write_waypoints,
)
from mavproto.items import Command, Frame, MissionItem, MissionType
from tests.mavwp_load import mavwp_items, mavwp_save


def sample_mission() -> list[MissionItem]:
    return [
        MissionItem(0, Command.NAV_WAYPOINT, Frame.GLOBAL, current=1, x=45.75, y=126.63, z=150.0),
        MissionItem(1, Command.NAV_TAKEOFF, param1=15.0, x=45.75, y=126.63, z=1000.0),
        MissionItem(2, Command.NAV_WAYPOINT, param2=100.0, x=45.912345678, y=126.123456789, z=1000),
        MissionItem(3, Command.NAV_WAYPOINT, x=-33.000000051, y=-70.123456749, z=1000.0),
        MissionItem(4, Command.NAV_LOITER_UNLIM, param3=1910.0, x=-33.5, y=-70.5, z=1000.0),
        MissionItem(5, Command.NAV_RETURN_TO_LAUNCH),
    ]


def assert_same_items(ours: MissionItem, theirs, *, latlon_tol: float = 1e-7) -> None:
    """``theirs`` is a pymavlink MISSION_ITEM message."""
    assert theirs.seq == ours.seq
    assert theirs.current == ours.current
    assert theirs.frame == ours.frame
    assert theirs.command == ours.command
    assert theirs.autocontinue == ours.autocontinue
    for name in ("param1", "param2", "param3", "param4", "z"):
        assert getattr(theirs, name) == pytest.approx(getattr(ours, name), abs=1e-9), name
    assert theirs.x == pytest.approx(ours.x, abs=latlon_tol)
    assert theirs.y == pytest.approx(ours.y, abs=latlon_tol)


def test_format_is_tab_separated_with_home_first_and_eight_decimals() -> None:
    text = format_waypoints(sample_mission())
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110"
    assert len(lines) == 1 + len(sample_mission())
    home = lines[1].split("\t")
    assert home[:4] == ["0", "1", "0", "16"]
    assert home[8] == "45.75000000" and home[9] == "126.63000000"
    assert all(len(line.split("\t")) == 12 for line in lines[1:])
    assert lines[3].split("\t")[8] == "45.91234568"


def test_pymavlink_loads_our_file_with_identical_values(tmp_path: Path) -> None:
    path = write_waypoints(tmp_path / "m.waypoints", sample_mission())
    theirs = mavwp_items(path)
    assert len(theirs) == len(sample_mission())
    for ours in sample_mission():
        assert_same_items(ours, theirs[ours.seq])


def test_we_read_what_pymavlink_writes(tmp_path: Path) -> None:
    path = write_waypoints(tmp_path / "ours.waypoints", sample_mission())
    theirs = mavwp_items(path)
    theirs_path = tmp_path / "theirs.waypoints"
    mavwp_save(theirs, theirs_path)
    items = read_waypoints(theirs_path)
    assert len(items) == len(theirs)
    for item in items:
        # mavwp.save writes %f (6 decimals): compare at that precision.
        assert_same_items(item, theirs[item.seq], latlon_tol=5e-7)


def test_round_trip_is_exact_to_the_written_precision(tmp_path: Path) -> None:
    path = write_waypoints(tmp_path / "m.waypoints", sample_mission())
    back = read_waypoints(path)
    for a, b in zip(sample_mission(), back, strict=True):
        assert (a.seq, a.command, a.frame, a.current, a.autocontinue) == (
            b.seq,
            b.command,
            b.frame,
            b.current,
            b.autocontinue,
        )
        assert (a.param1, a.param2, a.param3, a.param4, a.z) == (
            b.param1,
            b.param2,
            b.param3,
            b.param4,
            b.z,
        )
        assert abs(a.x - b.x) <= 5e-9 and abs(a.y - b.y) <= 5e-9
        assert b.mission_type == MissionType.MISSION


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(
        st.tuples(
            st.sampled_from([16, 17, 20, 22, 178, 5002]),
            st.sampled_from([0, 3, 6]),
            finite,
            finite,
            st.floats(-90, 90),
            st.floats(-180, 180),
            finite,
            st.sampled_from([0, 1]),
        ),
        min_size=1,
        max_size=8,
    )
)
def test_round_trip_property(tmp_path_factory, rows) -> None:
    items = [
        MissionItem(
            i,
            cmd,
            frame,
            current=int(i == 0),
            autocontinue=ac,
            param1=p1,
            param4=p4,
            x=lat,
            y=lon,
            z=alt,
        )
        for i, (cmd, frame, p1, p4, lat, lon, alt, ac) in enumerate(rows)
    ]
    path = write_waypoints(tmp_path_factory.mktemp("wp") / "m.waypoints", items)
    back = read_waypoints(path)
    assert len(back) == len(items)
    for a, b in zip(items, back, strict=True):
        assert (a.command, a.frame, a.autocontinue, a.param1, a.param4, a.z) == (
            b.command,
            b.frame,
            b.autocontinue,
            b.param1,
            b.param4,
            b.z,
        )
        assert math.isclose(a.x, b.x, abs_tol=5e-9) and math.isclose(a.y, b.y, abs_tol=5e-9)
        assert a.same_on_wire(b) or abs(a.wire_x - b.wire_x) <= 1


def test_nan_param_round_trips(tmp_path: Path) -> None:
    item = MissionItem(0, Command.NAV_WAYPOINT, param4=math.nan, x=1.0, y=2.0)
    (back,) = read_waypoints(write_waypoints(tmp_path / "m.waypoints", [item]))
    assert math.isnan(back.param4)


def test_accepts_spaces_comments_blank_lines_and_crlf(tmp_path: Path) -> None:
    path = tmp_path / "m.waypoints"
    path.write_bytes(
        b"QGC WPL 110\r\n# home\r\n0 1 0 16 0 0 0 0 47.1 8.5 400 1\r\n\r\n"
        b"1\t0\t3\t16\t0\t5\t0\t0\t47.2\t8.6\t100\t1\r\n"
    )
    items = read_waypoints(path)
    assert [i.seq for i in items] == [0, 1]
    assert items[1].param2 == 5.0 and items[1].x == 47.2


def test_reads_qgc_wpl_100(tmp_path: Path) -> None:
    path = tmp_path / "old.waypoints"
    # seq frame action p3 p4 p1 p2 current lon lat alt ... autocontinue (pymavlink's layout)
    path.write_text("QGC WPL 100\n0\t0\t25\t0\t0\t0\t0\t1\t8.5\t47.1\t400\t0\t1\n")
    (item,) = read_waypoints(path)
    assert_same_items(item, mavwp_items(path)[0])
    assert item.command == Command.NAV_WAYPOINT


def test_header_only_is_an_empty_mission(tmp_path: Path) -> None:
    path = tmp_path / "empty.waypoints"
    mavwp_save([], path)
    assert read_waypoints(path) == []


GOOD = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n"


@pytest.mark.parametrize(
    ("content", "where", "what"),
    [
        ("", "", "empty file"),
        ("QGC WPL 120\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", "line 1", "header"),
        (
            GOOD + "1\t0\t3\t16\t0\t0\t0\t1\t2\t3\t1\n",
            "line 3",
            "11 columns, expected 12",
        ),
        (
            GOOD + "1\t0\t3\t16\t0\t0\t0\t0\tabc\t2\t3\t1\n",
            "line 3",
            "'abc' is not a number",
        ),
        ("QGC WPL 110\n0\t1\t0\t16.5\t0\t0\t0\t0\t1\t2\t3\t1\n", "line 2", "not an integer"),
        (
            GOOD + "\n2\t0\t3\t16\t0\t0\t0\t0\t1\t2\t3\t1\n",
            "line 4",
            "sequence number 2 out of order (expected 1)",
        ),
        ("QGC WPL 110\n1\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", "line 2", "out of order"),
        ("QGC WPL 110\n0\t2\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", "line 2", "current is 2"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tnan\t2\t3\t1\n", "line 2", "finite"),
    ],
)
def test_corrupt_file_names_file_and_line(
    tmp_path: Path, content: str, where: str, what: str
) -> None:
    path = tmp_path / "bad.waypoints"
    path.write_text(content)
    with pytest.raises(MissionFileError) as err:
        read_waypoints(path)
    message = str(err.value)
    assert str(path) in message and where in message and what in message
    assert "\n" not in message


def test_unreadable_and_binary_files(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match="cannot read"):
        read_waypoints(tmp_path / "missing.waypoints")
    binary = tmp_path / "bin.waypoints"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(MissionFileError, match="not a text file"):
        read_waypoints(binary)


def test_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path: Path, monkeypatch) -> None:
    path = write_waypoints(tmp_path / "m.waypoints", sample_mission())
    before = path.read_text()

    def disk_full(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("groundstation.formats.atomic_file.os.fsync", disk_full)
    with pytest.raises(OSError):
        write_waypoints(path, sample_mission()[:2])
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.waypoints"]
