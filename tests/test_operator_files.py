"""Mission files as an operator meets them: format by extension, ordinary permissions."""

from __future__ import annotations

import os
import stat

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from groundstation.formats.qgc_plan import read_plan
from groundstation.formats.registry import FORMATS, read_mission
from groundstation.formats.waypoints import read_waypoints, write_waypoints
from sitl_mock.faults import Faults
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import VehicleConfig
from tests.transfer_helpers import file_items


def _fleet(n: int) -> Fleet:
    return Fleet(n, base_port=None, config=VehicleConfig(faults=Faults()))


@pytest.mark.timeout(60)
def test_download_to_a_plan_writes_plan_json_that_convert_reads(tmp_path):
    sent = tmp_path / "v1.waypoints"
    write_waypoints(sent, file_items(6))
    runner = CliRunner(env={"COLUMNS": "250"})
    with _fleet(1) as f:
        res = runner.invoke(main, ["upload", str(sent), "--to", f"1={f.connection(1)}"])
        assert res.exit_code == 0, res.output
        res = runner.invoke(main, ["download", f.connection(1), "-o", str(tmp_path / "v3.plan")])
        assert res.exit_code == 0, res.output
    plan = read_plan(tmp_path / "v3.plan")  # JSON, not .waypoints text
    assert len(plan.items) == 7
    back = tmp_path / "back.waypoints"
    res = runner.invoke(main, ["convert", str(tmp_path / "v3.plan"), str(back)])
    assert res.exit_code == 0, res.output
    assert [it.command for it in read_waypoints(back)] == [it.command for it in plan.items]


@pytest.mark.parametrize(
    "args",
    [
        ["download", "udpout:127.0.0.1:9", "-o", "m.txt", "--timeout", "0.1"],
        ["convert", "in.waypoints", "out.kml"],
        ["upload", "in.txt", "--to", "1=udpout:127.0.0.1:9"],
    ],
)
def test_unknown_extension_is_one_line_naming_the_known_ones(tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    write_waypoints("in.waypoints", file_items(3))
    write_waypoints("in.txt", file_items(3))
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 1, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert "unknown mission file type" in lines[0]
    assert all(ext in lines[0] for ext in FORMATS), lines[0]
    assert not os.path.exists("m.txt") and not os.path.exists("out.kml")


def test_download_of_a_fence_to_a_plan_is_refused_before_any_transfer(tmp_path):
    res = CliRunner().invoke(
        main, ["download", "udpout:127.0.0.1:9", "-o", str(tmp_path / "f.plan"), "--type", "fence"]
    )
    assert res.exit_code == 1 and ".waypoints file only" in res.output, res.output
    assert not (tmp_path / "f.plan").exists()


def test_every_registered_format_reads_back_what_it_writes(tmp_path):
    from groundstation.formats.registry import MissionDocument, write_mission

    items = tuple(file_items(4))
    for ext in FORMATS:
        path = write_mission(tmp_path / f"m{ext}", MissionDocument(items))
        back = read_mission(path).items
        assert [it.command for it in back] == [it.command for it in items]


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_mission_files_follow_the_umask_like_any_other_file(tmp_path, umask_022):
    write_waypoints(tmp_path / "a.waypoints", file_items(3))
    res = CliRunner().invoke(
        main, ["convert", str(tmp_path / "a.waypoints"), str(tmp_path / "a.plan")]
    )
    assert res.exit_code == 0, res.output
    (tmp_path / "plain.txt").write_text("x")
    assert _mode(tmp_path / "plain.txt") == 0o644
    assert _mode(tmp_path / "a.waypoints") == 0o644
    assert _mode(tmp_path / "a.plan") == 0o644


def test_replacing_a_file_keeps_the_umask_mode_not_the_old_one(tmp_path):
    old = os.umask(0o077)
    try:
        write_waypoints(tmp_path / "a.waypoints", file_items(3))
        assert _mode(tmp_path / "a.waypoints") == 0o600
    finally:
        os.umask(old)
    os.umask(0o022)
    try:
        write_waypoints(tmp_path / "a.waypoints", file_items(3))
        assert _mode(tmp_path / "a.waypoints") == 0o644
    finally:
        os.umask(old)
