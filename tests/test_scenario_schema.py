"""The scenario is declared once (planner/scenario.py); the file's schema is derived from it."""

from __future__ import annotations

import dataclasses
import typing

import pytest
from pydantic.fields import FieldInfo

from planner import load
from planner.bounds import Number
from planner.errors import ScenarioError
from planner.guidance import Guidance
from planner.scenario import MissionSettings, NoFlyZone, Origin, Scenario, Task, Vehicle

# The file's schema for each value, and where the file names or leaves out a field.
SCHEMAS = [
    (Origin, load._Origin, {}, set()),
    (MissionSettings, load._Mission, {}, set()),
    (Guidance, load._Guidance, {}, {"xtrack_i", "roll_tau"}),
    (Vehicle, load._Vehicle, {}, set()),
    (Task, load._Task, {}, set()),
    (NoFlyZone, load._Zone, {}, set()),
    (Scenario, load._Scenario, {"frame_kind": "frame", "zones": "no_fly_zones"}, {"source"}),
]


@pytest.mark.parametrize(("cls", "model", "keys", "skip"), SCHEMAS)
def test_every_field_of_a_value_is_a_key_of_its_file_schema(cls, model, keys, skip):
    fields = [f.name for f in dataclasses.fields(cls) if f.name not in skip]
    assert list(model.model_fields) == [keys.get(name, name) for name in fields]


@pytest.mark.parametrize(("cls", "model", "keys", "skip"), SCHEMAS)
def test_the_file_schema_keeps_the_declared_types_and_defaults(cls, model, keys, skip):
    hints = typing.get_type_hints(cls, include_extras=True)
    overridden = {"id", "range", "capabilities", "guidance", "polygon", "origin", "mission"}
    overridden |= {"safety_distance", "vehicles", "tasks", "zones"}
    for f in dataclasses.fields(cls):
        if f.name in skip or f.name in overridden:
            continue
        field = model.model_fields[keys.get(f.name, f.name)]
        declared = FieldInfo.from_annotation(load.schema_type(hints[f.name]))
        # (FieldInfo compares by identity inside Optional: compare what they say)
        assert repr((field.annotation, field.metadata)) == repr(
            (declared.annotation, declared.metadata)
        )
        if f.default is not dataclasses.MISSING:
            assert field.default == f.default, f.name


def _doc(**vehicle) -> dict:
    return {
        "name": "s",
        "origin": {"lat": 45.0, "lon": 7.0},
        "vehicles": [{"id": 1, "position": [0, 0], "speed": 20, "max_turn_rate": 10, **vehicle}],
    }


def test_a_bound_declared_on_the_dataclass_is_what_the_loader_enforces():
    hints = typing.get_type_hints(Vehicle, include_extras=True)
    (bound,) = [m for m in hints["speed"].__metadata__ if isinstance(m, Number)]
    low = bound.ge
    assert load.parse_scenario(_doc(speed=low)).vehicles[0].speed == low
    with pytest.raises(ScenarioError, match=f"greater than or equal to {low:g}"):
        load.parse_scenario(_doc(speed=low / 2))


def test_values_are_built_from_the_file_field_by_field():
    s = load.parse_scenario(_doc(heading=370, range=None, capabilities=["cam", "cam"]))
    v = s.vehicles[0]
    assert (v.id, v.heading, v.range, v.capabilities, v.system_id) == (
        "1",
        10.0,
        float("inf"),
        frozenset({"cam"}),
        1,
    )
    assert v.guidance == Guidance()
    assert s.mission == MissionSettings() and s.zones == () and s.safety_distance == 0.0


def test_bound_markers_become_the_schema_constraints():
    from typing import Annotated, Optional

    from planner.bounds import Check, Exact, Size

    t = load.schema_type(Optional[Annotated[float, Number(gt=0, le=5)]])  # noqa: UP045
    (inner, _none) = typing.get_args(t)
    (field,) = inner.__metadata__
    assert (field.metadata[0].gt, field.metadata[1].le) == (0, 5)
    text = load.schema_type(Annotated[str, Size(min=1, max=3), Check(str.strip)])
    assert [type(m).__name__ for m in text.__metadata__] == ["FieldInfo", "BeforeValidator"]
    assert type(load.schema_type(Annotated[bool, Exact()]).__metadata__[0]).__name__ == "Strict"


def test_the_scenario_values_import_no_validation_library():
    import subprocess
    import sys

    code = "import sys, planner.scenario, planner.tracks.flight; print('pydantic' in sys.modules)"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert done.stdout.strip() == "False"
