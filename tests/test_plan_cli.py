"""`mavplan plan`: the files SPEC.md lists, their schema, and nothing written on failure."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner
from shapely.geometry import shape

from groundstation.cli import main
from groundstation.formats.qgc_plan import read_plan
from groundstation.formats.waypoints import read_waypoints
from mavproto.items import Command
from planner.load import load_scenario
from tests.conftest import MISSIONS
from tests.mavwp_load import mavwp_items

TINY = MISSIONS / "tiny-2x4.yaml"


def plan(*args: str):
    return CliRunner().invoke(main, ["plan", *args])


@pytest.fixture(scope="module")
def tiny_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "out"
    result = plan(str(TINY), "--out", str(out))
    assert result.exit_code == 0, result.output
    return out


def test_writes_exactly_the_spec_files(tiny_out: Path) -> None:
    doc = json.loads((tiny_out / "plan.json").read_text())
    with_tasks = [v["id"] for v in doc["vehicles"] if v["tasks"]]
    expected = {"plan.json", "plan.geojson", "plan.png", "plan.html"}
    expected |= {f"vehicle-{vid}.waypoints" for vid in with_tasks}
    expected |= {f"vehicle-{vid}.plan" for vid in with_tasks}
    assert {p.name for p in tiny_out.iterdir()} == expected
    assert (tiny_out / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tiny_out / "plan.geojson").read_text())["type"] == "FeatureCollection"
    leftovers = [p.name for p in tiny_out.parent.iterdir() if p.name != "out"]
    assert leftovers == []  # no staging directory left behind


def test_plan_json_schema(tiny_out: Path) -> None:
    doc = json.loads((tiny_out / "plan.json").read_text())
    scenario = load_scenario(TINY)
    assert doc["scenario"] == scenario.name
    assert set(doc["objective"]) >= {"predicted", "flown"}
    assert all(isinstance(doc["objective"][k], float) for k in ("predicted", "flown"))
    assert [v["id"] for v in doc["vehicles"]] == [v.id for v in scenario.vehicles]
    task_ids = {t.id for t in scenario.tasks}
    seen: list[str] = []
    for v in doc["vehicles"]:
        assert set(v) >= {
            "id",
            "tasks",
            "predicted_length_m",
            "track_length_m",
            "waypoints",
            "file",
        }
        assert isinstance(v["id"], str) and all(isinstance(t, str) for t in v["tasks"])
        assert set(v["tasks"]) <= task_ids
        seen += v["tasks"]
        assert isinstance(v["predicted_length_m"], float) and isinstance(v["waypoints"], int)
        if v["tasks"]:
            assert v["file"] == f"vehicle-{v['id']}.waypoints"
            # A curve through the same stops is never shorter than the polyline (1 m task slack).
            assert v["track_length_m"] >= v["predicted_length_m"] - 2.0 * (len(v["tasks"]) + 1)
            assert v["waypoints"] >= len(v["tasks"])
        else:
            assert v["file"] is None
    assert len(seen) == len(set(seen))
    assert all(isinstance(t, str) for t in doc["unassigned"])
    assert set(doc["unassigned"]) == task_ids - set(seen)
    assert set(doc["unassigned_reasons"]) == set(doc["unassigned"])
    solver = doc["solver"]
    assert (solver["name"], solver["seed"]) == ("auto", 0)
    assert solver["objective"] == pytest.approx(doc["objective"]["predicted"], rel=1e-9)
    assert solver["bound_kind"] in ("exact", "upper", "none")
    assert (solver["bound"] is None) == (solver["bound_kind"] == "none")
    assert set(doc["timings_s"]) == {"paths", "assign", "smooth", "total"}
    assert all(isinstance(t, float) and t >= 0 for t in doc["timings_s"].values())
    total = doc["timings_s"]["total"]
    assert total >= max(doc["timings_s"][k] for k in ("paths", "assign", "smooth"))


def test_waypoints_load_in_pymavlink_with_a_waypoint_on_every_task(tiny_out: Path) -> None:
    doc = json.loads((tiny_out / "plan.json").read_text())
    scenario = load_scenario(TINY)
    for v in doc["vehicles"]:
        if not v["tasks"]:
            continue
        items = mavwp_items(tiny_out / v["file"])
        vehicle = scenario.vehicle(v["id"])
        lat0, lon0 = scenario.frame.to_geodetic(*vehicle.position)
        assert (items[0].seq, items[0].frame, items[0].current) == (0, 0, 1)
        assert math.isclose(items[0].x, lat0, abs_tol=1e-7)
        assert math.isclose(items[0].y, lon0, abs_tol=1e-7)
        assert items[0].z == scenario.origin.alt
        wps = [w for w in items[1:] if w.command == Command.NAV_WAYPOINT]
        assert len(wps) == v["waypoints"]
        assert all(w.frame == 3 and w.z == scenario.mission.altitude for w in wps)
        assert items[-1].command == Command.NAV_RETURN_TO_LAUNCH  # tiny: end rtl
        on_task = [w for w in wps if w.param2 == scenario.mission.acceptance_radius]
        assert len(on_task) == len(v["tasks"])
        for w, task_id in zip(on_task, v["tasks"], strict=True):
            lat, lon = scenario.frame.to_geodetic(*scenario.task(task_id).position)
            assert abs(w.x - lat) < 1e-6 and abs(w.y - lon) < 1e-6, task_id
        assert all(w.param2 == 0 for w in wps if w not in on_task)


def test_plan_files_carry_the_zones_as_exclusion_fence(tiny_out: Path) -> None:
    scenario = load_scenario(TINY)
    for path in tiny_out.glob("vehicle-*.plan"):
        plan_file = read_plan(path)
        waypoints = read_waypoints(path.with_suffix(".waypoints"))
        assert len(waypoints) == len(plan_file.items)
        assert all(a.same_on_wire(b) for a, b in zip(waypoints, plan_file.items, strict=True))
        assert len(plan_file.exclusion_polygons) == len(scenario.zones)
        lat, lon = scenario.frame.to_geodetic(*scenario.zones[0].polygon[0])
        assert plan_file.exclusion_polygons[0][0] == pytest.approx((lat, lon), abs=1e-9)


def test_geojson_of_a_real_plan(tiny_out: Path) -> None:
    doc = json.loads((tiny_out / "plan.geojson").read_text())
    plan_doc = json.loads((tiny_out / "plan.json").read_text())
    kinds: dict[str, int] = {}
    for feature in doc["features"]:
        assert shape(feature["geometry"]).is_valid
        kind = feature["properties"]["kind"]
        kinds[kind] = kinds.get(kind, 0) + 1
    active = [v for v in plan_doc["vehicles"] if v["tasks"]]
    assert kinds["track"] == kinds["predicted_route"] == len(active)
    assert kinds["waypoint"] == sum(v["waypoints"] + 1 for v in active)  # + the start


def test_summary_names_every_vehicle(tmp_path: Path) -> None:
    result = plan(str(TINY), "--out", str(tmp_path / "o"), "--solver", "greedy", "--seed", "3")
    assert result.exit_code == 0, result.output
    assert "objective" in result.output and "wrote" in result.output
    doc = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert (doc["solver"]["name"], doc["solver"]["seed"]) == ("greedy", 3)


def test_rerun_replaces_files_and_removes_stale_missions(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "vehicle-99.waypoints").write_text("QGC WPL 110\n")
    (out / "notes.txt").write_text("mine")
    result = plan(str(TINY), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert not (out / "vehicle-99.waypoints").exists()
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "plan.json").exists()


@pytest.mark.parametrize(
    ("scenario_text", "what"),
    [
        ("name: x\nvehicles: []\n", "x.yaml"),
        ("name: [unclosed\n", "x.yaml"),
    ],
)
def test_bad_scenario_exits_1_and_writes_nothing(tmp_path: Path, scenario_text: str, what: str):
    bad = tmp_path / "x.yaml"
    bad.write_text(scenario_text)
    out = tmp_path / "out"
    result = plan(str(bad), "--out", str(out))
    assert result.exit_code == 1
    assert what in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_unknown_solver_exits_1_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = plan(str(TINY), "--out", str(out), "--solver", "magic")
    assert result.exit_code == 1
    assert "unknown solver 'magic'" in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not out.exists()


def test_output_path_that_is_a_file_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "taken"
    target.write_text("")
    result = plan(str(TINY), "--out", str(target))
    assert result.exit_code != 0
    assert "Traceback" not in result.output


def test_failure_while_writing_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    def broken_png(path, scenario, result):
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("groundstation.plot.write_plan_png", broken_png)
    out = tmp_path / "out"
    result = plan(str(TINY), "--out", str(out))
    assert result.exit_code == 1
    assert "No space left on device" in result.output
    assert list(tmp_path.iterdir()) == []


def test_idle_vehicle_is_listed_without_files(tmp_path: Path) -> None:
    from groundstation.plan_output import write_plan_outputs
    from planner.pipeline import plan_scenario

    scenario = load_scenario(TINY)
    # Vehicle 3's cost per second outweighs any task's score: it stays home.
    idle = replace(scenario.vehicles[0], id="3", cost_weight=1000.0, connection="udpout:x:1")
    scenario = replace(scenario, vehicles=(*scenario.vehicles, idle))
    result = plan_scenario(scenario)
    paths = write_plan_outputs(result, scenario, tmp_path / "out")
    assert all(p.exists() for p in paths)
    assert not any("vehicle-3" in p.name for p in paths)
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    entry = doc["vehicles"][2]
    assert entry["id"] == "3" and entry["tasks"] == [] and entry["file"] is None
    assert entry["waypoints"] == 0 and entry["connection"] == "udpout:x:1"
    assert doc["vehicles"][0]["connection"] is None
