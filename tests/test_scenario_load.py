"""Scenario loading: the examples load, and every kind of bad input is named precisely."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from groundstation.cli import main
from planner.errors import ScenarioError
from planner.load import load_scenario, parse_scenario
from tests.conftest import MISSIONS

BASE = yaml.safe_load((MISSIONS / "tiny-2x4.yaml").read_text())


def test_examples_load(paper_scenario, tiny_scenario, geodetic_scenario):
    assert (len(paper_scenario.vehicles), len(paper_scenario.tasks)) == (4, 12)
    assert len(paper_scenario.zones) == 5
    v = paper_scenario.vehicles[0]
    assert v.id == "1" and v.system_id == 1
    assert v.r_min == pytest.approx(200 / math.radians(6))
    assert tiny_scenario.mission.return_home is True
    assert geodetic_scenario.frame_kind == "geodetic"
    assert geodetic_scenario.mission.takeoff is True


def test_geodetic_positions_become_local(geodetic_scenario):
    v1 = geodetic_scenario.vehicles[0]
    # vehicle 1 sits on the origin
    assert v1.position == pytest.approx((0.0, 0.0), abs=0.05)
    t1 = geodetic_scenario.task("T1")
    assert t1.position == pytest.approx((-2000.0, 9000.0), abs=0.05)
    assert geodetic_scenario.task("T4").requires == "drop"
    assert geodetic_scenario.vehicles[2].capabilities == frozenset({"camera", "drop"})


def test_json_is_the_same_structure(tmp_path: Path, tiny_scenario):
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(BASE))
    loaded = load_scenario(path)
    assert loaded == tiny_scenario


def _problems(mutate) -> list[str]:
    data = copy.deepcopy(BASE)
    mutate(data)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, source="s.yaml")
    return info.value.problems


def _set(section: str, index: int, **fields):
    def mutate(d):
        d[section][index].update(fields)

    return mutate


def _pop(section: str, index: int, key: str):
    def mutate(d):
        d[section][index].pop(key)

    return mutate


CASES = {
    "unknown key": (
        _set("vehicles", 0, spead=3),
        "vehicles[0]: unknown key 'spead' (did you mean 'speed'?)",
    ),
    "unknown top-level key": (lambda d: d.update(zones=[]), "unknown key 'zones' (did you mean"),
    "missing field": (_pop("tasks", 2, "score"), "tasks[2]: missing field 'score'"),
    "wrong type": (
        _set("vehicles", 1, speed="fast"),
        "vehicles[1].speed: input should be a valid number",
    ),
    "non-finite": (_set("tasks", 0, score=float("inf")), "tasks[0].score: must be a finite number"),
    "nan position": (
        _set("tasks", 1, position=[float("nan"), 0]),
        "tasks[1].position[0]: must be a finite number",
    ),
    "speed zero": (
        _set("vehicles", 0, speed=0),
        "vehicles[0].speed: input should be greater than or equal to 0.1",
    ),
    "turn rate negative": (
        _set("vehicles", 0, max_turn_rate=-2),
        "vehicles[0].max_turn_rate: input should be greater than or equal to 0.5",
    ),
    "range zero": (
        _set("vehicles", 1, range=0),
        "vehicles[1].range: input should be greater than 0",
    ),
    "duplicate task id": (
        _set("tasks", 3, id="a"),
        "tasks[3].id: duplicate id 'a' (also tasks[0])",
    ),
    "duplicate vehicle id": (
        _set("vehicles", 1, id=1),
        "vehicles[1].id: duplicate id '1' (also vehicles[0])",
    ),
    "polygon too small": (
        _set("no_fly_zones", 0, polygon=[[0, 0], [1, 1]]),
        "no_fly_zones[0].polygon: needs at least 3 vertices, got 2",
    ),
    "self-intersecting": (
        _set("no_fly_zones", 0, polygon=[[0, 5000], [1000, 6000], [1000, 5000], [0, 6000]]),
        "no_fly_zones[0].polygon: self-intersecting (edges cross near x 500.0, y 5500.0)",
    ),
    "task inside zone": (
        _set("tasks", 0, position=[1500, 2000]),
        "tasks[0].position: task 'a' lies inside no-fly zone 'lake'",
    ),
    "vehicle inside zone": (
        _set("vehicles", 0, position=[1500, 2000]),
        "vehicles[0].position: vehicle '1' starts inside no-fly zone 'lake'",
    ),
    "task within safety distance": (
        _set("tasks", 1, position=[2500, 2800]),
        "tasks[1].position: task 'b' lies 224 m from no-fly zone 'lake', "
        "closer than safety_distance 300 m",
    ),
    "time window reversed": (
        _set("tasks", 0, time_window=[100, 50]),
        "tasks[0].time_window: end 50 s is before start 100 s",
    ),
    "unknown frame": (
        lambda d: d.update(frame="utm"),
        "frame: unknown frame 'utm' (expected 'local' or 'geodetic')",
    ),
    "no vehicles": (
        lambda d: d.update(vehicles=[]),
        "vehicles: no vehicles (at least one is needed)",
    ),
    "vehicles missing": (lambda d: d.pop("vehicles"), "missing field 'vehicles'"),
    "position of three numbers": (
        _set("tasks", 0, position=[1, 2, 3]),
        "tasks[0].position: must be [x, y] (or [lat, lon]): 2 numbers",
    ),
    "boolean id": (
        _set("tasks", 0, id=True),
        "tasks[0].id: must be an integer or a string, got a boolean (true)",
    ),
    "bad end action": (
        lambda d: d["mission"].update(end="glide"),
        "mission.end: input should be 'none', 'rtl', 'loiter' or 'land', got 'glide'",
    ),
    "latitude out of range": (
        lambda d: d["origin"].update(lat=95),
        "origin.lat: input should be less than or equal to 90",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_named(case):
    mutate, expected = CASES[case]
    problems = _problems(mutate)
    assert any(expected in p for p in problems), problems


def test_several_problems_are_all_reported():
    def mutate(d):
        d["vehicles"][0]["speed"] = -1
        d["tasks"][0]["scoer"] = 1
        d["tasks"][1]["position"] = [1500, 2000]

    problems = _problems(mutate)
    assert len(problems) == 2  # shape errors stop before geometry checks
    assert any("vehicles[0].speed" in p for p in problems)
    assert any("unknown key 'scoer'" in p for p in problems)

    def geometric(d):
        d["tasks"][0]["position"] = [1500, 2000]
        d["tasks"][1]["time_window"] = [9, 1]
        d["tasks"][2]["id"] = "a"

    assert len(_problems(geometric)) == 3


def test_geodetic_out_of_range_position():
    data = yaml.safe_load((MISSIONS / "zurich-3x6-geodetic.yaml").read_text())
    data["tasks"][0]["position"] = [123.0, 8.5]
    with pytest.raises(ScenarioError, match=r"tasks\[0\]\.position: \[lat, lon\] out of range"):
        parse_scenario(data)


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"", "file is empty"),
        (b"   \n\n", "file is empty"),
        (b"\xff\xfe\x00bad", "not UTF-8 text"),
        (b"name: x\nvehicles: [\n  {id: 1\n", "YAML syntax error at line 4"),
        (b"name: x\nname: y\n", "line 2: duplicate key 'name' (first at line 1)"),
        (b"- 1\n- 2\n", "top level must be a mapping, got a list"),
    ],
)
def test_unreadable_files(tmp_path: Path, content: bytes, expected: str):
    path = tmp_path / "s.yaml"
    path.write_bytes(content)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert expected in str(info.value)
    assert str(path) in str(info.value)


def test_json_syntax_error_names_line(tmp_path: Path):
    path = tmp_path / "s.json"
    path.write_text('{\n  "name": "x",\n  "vehicles": [,]\n}')
    with pytest.raises(ScenarioError, match="JSON syntax error at line 3"):
        load_scenario(path)


def test_missing_file_and_directory(tmp_path: Path):
    with pytest.raises(ScenarioError, match="file not found"):
        load_scenario(tmp_path / "nope.yaml")
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)


def test_cli_validate_ok_and_bad(tmp_path: Path):
    runner = CliRunner()
    ok = runner.invoke(main, ["validate", *(str(p) for p in sorted(MISSIONS.glob("*.yaml")))])
    assert ok.exit_code == 0, ok.output
    assert "paper-4x12" in ok.output and "r_min" in ok.output

    bad = tmp_path / "bad.yaml"
    data = copy.deepcopy(BASE)
    data["vehicles"][0]["speed"] = 0
    bad.write_text(yaml.safe_dump(data))
    result = runner.invoke(main, ["validate", str(bad)])
    assert result.exit_code == 1
    assert "vehicles[0].speed" in result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_cli_version():
    result = CliRunner().invoke(main, ["--version"])
    assert result.exit_code == 0
    assert result.output.startswith("mavplan, version ")


def test_validate_warns_about_capabilities_nobody_has(tmp_path: Path):
    data = copy.deepcopy(BASE)
    data["tasks"][1]["requires"] = "laser"
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 0
    assert "tasks[1].requires: no vehicle has capability 'laser'" in result.output
    clean = CliRunner().invoke(main, ["validate", str(MISSIONS / "tiny-2x4.yaml")])
    assert "warning" not in clean.output
