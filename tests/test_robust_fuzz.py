"""Fuzzing the three readers: any input ends in success or one line and exit 1, never a traceback.

Derandomized hypothesis (the conftest profile), a bounded number of examples. Inputs are
built from the real files (a valid scenario, a valid .waypoints, a valid .plan) by replacing
parts with hostile values, plus raw text, so most examples get past the first check.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from groundstation.formats.waypoints import format_waypoints
from mavproto.items import Command, Frame, MissionItem
from tests._robust import TINY, run

FUZZ = settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

HOSTILE_TEXT = st.sampled_from(
    ["", "[/x]", "a\0b", "../x", "x" * 300, "[bold]", "\udcff", "nan", "1e999", "-", "."]
)
NUMBERS = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e20, 1e-300, 10**400]),
)
SCALARS = st.one_of(st.none(), st.booleans(), NUMBERS, st.text(max_size=20), HOSTILE_TEXT)
VALUES = st.recursive(
    SCALARS,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=8,
)


def _paths(doc) -> list[tuple]:
    """Every (container, key) in a nested document."""
    out: list[tuple] = []
    items = (
        doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else []
    )
    for key, value in items:
        out.append((doc, key))
        out += _paths(value)
    return out


def _mutate(doc, choices: list[int], values: list) -> None:
    for pick, value in zip(choices, values, strict=False):
        spots = _paths(doc)
        container, key = spots[pick % len(spots)]
        container[key] = value


def _check(result) -> None:
    assert "Traceback" not in result.output
    if result.exception is not None:
        assert isinstance(result.exception, SystemExit), repr(result.exception)
    if result.exit_code != 0:
        assert result.exit_code == 1, result.output
        lines = result.output.strip().splitlines()
        assert lines and lines[0].startswith("Error"), result.output
        # A scenario lists every problem, one per line after the first; a mission file has one.
        assert len(lines) == 1 or "problems" in lines[0], result.output


@FUZZ
@given(
    choices=st.lists(st.integers(min_value=0, max_value=10_000), min_size=1, max_size=3),
    values=st.lists(VALUES, min_size=1, max_size=3),
    as_json=st.booleans(),
)
def test_fuzz_scenario_loader(choices: list[int], values: list, as_json: bool) -> None:
    doc = yaml.safe_load(TINY.read_text())
    _mutate(doc, choices, values)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / ("s.json" if as_json else "s.yaml")
        try:
            text = json.dumps(doc) if as_json else yaml.safe_dump(doc)
        except (ValueError, TypeError, yaml.YAMLError):
            return  # not representable in that format at all
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        _check(run("validate", str(path)))


def _waypoints_text() -> str:
    home = MissionItem(seq=0, command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL, x=47, y=8, z=400)
    wp = MissionItem(
        seq=1, command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT, x=47.01, y=8, z=100
    )
    return format_waypoints([home, wp])


@FUZZ
@given(
    line=st.integers(min_value=0, max_value=2),
    column=st.integers(min_value=0, max_value=11),
    value=st.one_of(HOSTILE_TEXT, NUMBERS.map(str), st.text(max_size=12)),
    raw=st.booleans(),
)
def test_fuzz_waypoints_reader(line: int, column: int, value: str, raw: bool) -> None:
    rows = [r.split("\t") for r in _waypoints_text().splitlines()]
    if raw:
        rows[min(line, len(rows) - 1)] = [value]
    elif line >= 1:
        rows[line][column] = value
    text = "\n".join("\t".join(r) for r in rows) + "\n"
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "in.waypoints"
        src.write_bytes(text.encode("utf-8", "surrogateescape"))
        _check(run("convert", str(src), str(Path(d) / "out.plan")))


@FUZZ
@given(
    choices=st.lists(st.integers(min_value=0, max_value=10_000), min_size=1, max_size=3),
    values=st.lists(VALUES, min_size=1, max_size=3),
)
def test_fuzz_plan_reader(choices: list[int], values: list) -> None:
    doc = {
        "fileType": "Plan",
        "version": 1,
        "geoFence": {
            "polygons": [{"inclusion": False, "polygon": [[47, 8], [47, 8.1], [47.1, 8]]}]
        },
        "rallyPoints": {"points": [[47, 8, 100]]},
        "mission": {
            "plannedHomePosition": [47.0, 8.0, 400],
            "cruiseSpeed": 20,
            "items": [
                {
                    "type": "SimpleItem",
                    "command": 16,
                    "frame": 3,
                    "autoContinue": True,
                    "params": [0, 0, 0, 0, 47.01, 8.0, 100],
                }
            ],
        },
    }
    _mutate(doc, choices, values)
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "in.plan"
        try:
            src.write_text(json.dumps(doc), encoding="utf-8", errors="surrogateescape")
        except (ValueError, TypeError):
            return
        _check(run("convert", str(src), str(Path(d) / "out.waypoints")))


# Values at and beyond the schema's bounds, for the numeric fields `plan` computes with.
EDGE_NUMBERS = st.sampled_from(
    [0, 1e-300, 0.5, 1, 359.9, 360, 400, 1e5, 999_999.0, 1e6, 1e8, -1e6, 1e300, -1e-300]
)
NUMERIC_FIELDS = [
    ("vehicles", 0, "speed"),
    ("vehicles", 0, "max_turn_rate"),
    ("vehicles", 1, "range"),
    ("vehicles", 1, "cost_weight"),
    ("tasks", 0, "score"),
    ("tasks", 1, "discount"),
    ("tasks", 2, "service_time"),
    ("mission", None, "max_deviation"),
    ("mission", None, "acceptance_radius"),
    ("mission", None, "altitude"),
    (None, None, "safety_distance"),
]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    picks=st.lists(st.tuples(st.sampled_from(NUMERIC_FIELDS), EDGE_NUMBERS), min_size=1, max_size=3)
)
def test_fuzz_plan_with_edge_numbers(picks) -> None:
    doc = yaml.safe_load(TINY.read_text())
    for (section, index, key), value in picks:
        target = doc if section is None else doc[section]
        target = target if index is None else target[index]
        target[key] = value
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "s.yaml"
        path.write_text(yaml.safe_dump(doc))
        _check(run("plan", str(path), "--out", str(Path(d) / "out")))
