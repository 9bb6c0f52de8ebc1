"""plan.json: written and read by one schema, versioned, refused in one line when foreign."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from groundstation.formats.plan_json import (
    PLAN_FORMAT,
    PLAN_VERSION,
    PlanDocument,
    PlanIndexError,
    read_plan_document,
    read_plan_index,
)
from groundstation.formats.waypoints import format_waypoints
from mavproto.items import Command, Frame, MissionItem
from tests._robust import assert_one_line_error
from tests.conftest import MISSIONS

pytestmark = pytest.mark.timeout(120)

TINY = MISSIONS / "tiny-2x4.yaml"


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "out"
    result = CliRunner().invoke(main, ["plan", str(TINY), "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


def test_written_document_reads_back_equal_through_the_schema(out: Path) -> None:
    raw = json.loads((out / "plan.json").read_text())
    assert (raw["format"], raw["version"]) == (PLAN_FORMAT, PLAN_VERSION)
    doc = read_plan_document(out / "plan.json")
    assert doc.model_dump(mode="json") == raw  # every key written is declared, none lost
    assert set(raw["solver"]) == {
        "name",
        "seed",
        "time_limit_s",
        "objective",
        "bound",
        "bound_kind",
    }
    with_tasks = [v for v in doc.vehicles if v.tasks]
    assert with_tasks and all(v.file == f"vehicle-{v.id}.waypoints" for v in with_tasks)
    assert [e.id for e in read_plan_index(out / "plan.json")] == [v.id for v in doc.vehicles]


def _write(tmp_path: Path, doc: object) -> Path:
    path = tmp_path / "plan.json"
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def _tampered(out: Path, **changes: object) -> dict:
    doc = json.loads((out / "plan.json").read_text())
    doc.update(changes)
    return doc


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"format": "something-else"}, "format 'something-else', expected 'mavplan-plan'"),
        ({"version": PLAN_VERSION + 1}, f"version {PLAN_VERSION + 1} was written by a newer"),
        ({"version": "1"}, "version '1' is not a positive integer"),
        ({"version": 0}, "version 0 is not a positive integer"),
        ({"solver": {"name": "x"}}, "solver.seed: Field required"),
        ({"objective": {"predicted": "1", "flown": 0.0}}, "objective.predicted"),
    ],
)
def test_foreign_newer_or_corrupt_documents_are_refused_in_one_line(
    out: Path, tmp_path: Path, changes: dict, message: str
) -> None:
    path = _write(tmp_path, _tampered(out, **changes))
    for reader in (read_plan_index, read_plan_document):
        with pytest.raises(PlanIndexError, match=r"plan\.json") as info:
            reader(path)
        assert message in str(info.value)
        assert "\n" not in str(info.value)


def test_a_vehicle_entry_with_a_wrong_type_is_named(out: Path, tmp_path: Path) -> None:
    doc = _tampered(out)
    doc["vehicles"][1]["waypoints"] = 2.5
    with pytest.raises(PlanIndexError, match=r"vehicles\[1\]\.waypoints: Input should be"):
        read_plan_index(_write(tmp_path, doc))


def test_keys_a_later_mavplan_adds_are_ignored(out: Path, tmp_path: Path) -> None:
    doc = _tampered(out, html="plan.html")
    doc["vehicles"][0]["colour"] = "#123456"
    assert read_plan_document(_write(tmp_path, doc)).scenario == doc["scenario"]


def test_an_index_written_by_hand_is_read_for_what_upload_needs(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        {"vehicles": [{"id": 7, "file": "a.waypoints", "system_id": 3}, {"id": "b"}]},
    )
    entries = read_plan_index(path)
    assert [(e.id, e.file, e.system_id, e.connection) for e in entries] == [
        ("7", "a.waypoints", 3, None),
        ("b", None, None, None),
    ]
    with pytest.raises(PlanIndexError, match="no 'format'"):
        read_plan_document(path)  # the whole document needs mavplan's header


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"id": 1, "system_id": 256}, "system_id: Input should be less than or equal to 255"),
        ({"id": 1, "system_id": True}, "system_id: Input should be a valid integer"),
        ({"id": 1, "file": "../x.waypoints"}, "file: must be a file name"),
        ({"id": True}, "id: must be a string or integer"),
        ({"id": 1, "connection": 5}, "connection: Input should be a valid string"),
    ],
)
def test_index_entries_are_checked(tmp_path: Path, entry: dict, message: str) -> None:
    with pytest.raises(PlanIndexError, match="not a mavplan plan") as info:
        read_plan_index(_write(tmp_path, {"vehicles": [entry]}))
    assert f"vehicles[0].{message}" in str(info.value)


def test_upload_of_a_plan_from_a_newer_mavplan_says_so(out: Path, tmp_path: Path) -> None:
    d = tmp_path / "plan"
    d.mkdir()
    home = MissionItem(0, Command.NAV_WAYPOINT, Frame.GLOBAL, x=47.0, y=8.0, current=True)
    wp = MissionItem(1, Command.NAV_WAYPOINT, Frame.GLOBAL_RELATIVE_ALT, x=47.001, y=8.0, z=50)
    (d / "vehicle-1.waypoints").write_text(format_waypoints([home, wp]))
    _write(d, _tampered(out, version=PLAN_VERSION + 1))
    result = CliRunner().invoke(main, ["upload", str(d), "--to", "1=udpout:127.0.0.1:9"])
    assert_one_line_error(result, 1, "newer mavplan")


def test_the_schema_is_the_one_declaration_of_the_keys() -> None:
    # SPEC's keys are declared by the model (so a writer cannot leave one out silently)
    spec = {"scenario", "objective", "vehicles", "unassigned", "solver", "timings_s"}
    assert spec <= set(PlanDocument.model_fields)
    assert {"format", "version"} <= set(PlanDocument.model_fields)
