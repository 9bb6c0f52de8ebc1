"""Scenario files (YAML or JSON) -> :class:`planner.scenario.Scenario`, strictly validated.

Two passes. The first (pydantic) checks the shape: known keys, required
fields, types, finite numbers, positive speeds. The second checks what only the
whole scenario can tell: duplicate ids, polygon validity, points inside or too
close to a zone, time windows. Every problem is collected, each as one line
naming its entry (``tasks[3].position``), and reported together as a
:class:`planner.errors.ScenarioError`; nothing downstream runs on a bad file.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import shapely
import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    create_model,
)
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from planner.bounds import Check, Exact, Number, Size
from planner.errors import ScenarioError
from planner.files import FileReadError, read_bounded
from planner.frame import LocalFrame
from planner.guidance import Guidance
from planner.scenario import (  # noqa: F401  (the limits are part of this module's interface)
    MAX_CAPABILITIES,
    MAX_COORD_M,
    MAX_ID_CHARS,
    MAX_INT_ID,
    MAX_NAME_CHARS,
    MAX_TASKS,
    MAX_TOTAL_ZONE_VERTICES,
    MAX_VEHICLES,
    MAX_ZONE_VERTICES,
    MAX_ZONES,
    Distance,
    MissionSettings,
    NoFlyZone,
    Origin,
    Position,
    Scenario,
    Task,
    Vehicle,
    check_id,
    check_text,
    id_problem,
)

# -- the file's schema, derived from the scenario's dataclasses --------------


_IdString = Annotated[str, Field(min_length=1, max_length=MAX_ID_CHARS)]
#: An id as a file writes it: an integer or a string (the values hold its text).
Ident = Annotated[
    Annotated[int, Field(ge=-MAX_INT_ID, le=MAX_INT_ID)] | _IdString,
    Field(union_mode="left_to_right"),
    BeforeValidator(check_id),
]
#: A vehicle's capabilities as a file lists them (each checked as text, named as the list).
CapabilityList = Annotated[
    list[_IdString],
    Field(max_length=MAX_CAPABILITIES),
    AfterValidator(lambda v: [check_text(c) for c in v]),
]


def schema_type(t: Any) -> Any:
    """Type ``t`` of a scenario dataclass with its :mod:`planner.bounds` markers as pydantic
    constraints (through ``Annotated``, unions, tuples and lists)."""
    origin = typing.get_origin(t)
    args = typing.get_args(t)
    if origin is Annotated:
        return Annotated[(schema_type(args[0]), *(_constraint(m) for m in t.__metadata__))]
    if origin in (typing.Union, types.UnionType):
        return typing.Union[tuple(schema_type(a) for a in args)]  # noqa: UP007
    if origin in (tuple, list):
        return origin[tuple(a if a is Ellipsis else schema_type(a) for a in args)]
    return t


def _constraint(marker: Any) -> Any:
    if isinstance(marker, Number):
        return Field(ge=marker.ge, gt=marker.gt, le=marker.le, allow_inf_nan=False)
    if isinstance(marker, Size):
        return Field(min_length=marker.min, max_length=marker.max)
    if isinstance(marker, Check):
        return BeforeValidator(marker.fn)
    if isinstance(marker, Exact):
        return Strict()
    return marker


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def file_model(
    cls: type,
    name: str,
    *,
    form: Mapping[str, tuple[Any, Any]] | None = None,
    keys: Mapping[str, str] | None = None,
    skip: Iterable[str] = (),
) -> type[BaseModel]:
    """The schema of dataclass ``cls`` as a scenario file writes it: every field with the
    type (its bounds in the ``Annotated`` metadata) and the default the dataclass declares,
    except the fields in ``skip`` (not in the file), those in ``form`` (``(type, default)``
    where the file writes the field differently) and ``keys`` (the file's name of a field).
    Unknown keys are refused. ``name`` is the model's (messages say it, lower case)."""
    form, keys, skip = dict(form or {}), dict(keys or {}), set(skip)
    hints = typing.get_type_hints(cls, include_extras=True)
    spec: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        if f.name in form:
            spec[keys.get(f.name, f.name)] = form[f.name]
            continue
        default: Any = ...
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        spec[keys.get(f.name, f.name)] = (schema_type(hints[f.name]), default)
    return create_model(name, __base__=_Strict, **spec)


def _hint(cls: type, name: str) -> Any:
    return typing.get_type_hints(cls, include_extras=True)[name]


def _listed(model: Any, limit: int) -> Any:
    return Annotated[list[model], Field(max_length=limit)]


_Origin = file_model(Origin, "_Origin")
_Mission = file_model(MissionSettings, "_Mission")
# xtrack_i and roll_tau are the flight model's own constants, not set by a scenario
_Guidance = file_model(Guidance, "_Guidance", skip=("xtrack_i", "roll_tau"))
_Vehicle = file_model(
    Vehicle,
    "_Vehicle",
    form={
        "id": (Ident, ...),
        "range": (
            schema_type(typing.get_type_hints(Vehicle, include_extras=True)["range"]) | None,
            None,
        ),
        "capabilities": (CapabilityList, []),
        "guidance": (_Guidance, _Guidance()),
    },
)
_Task = file_model(Task, "_Task", form={"id": (Ident, ...)})
_Zone = file_model(
    NoFlyZone,
    "_Zone",
    form={"id": (Ident, ...), "polygon": (_listed(schema_type(Position), MAX_ZONE_VERTICES), ...)},
)
_Scenario = file_model(
    Scenario,
    "_Scenario",
    skip=("source",),
    keys={"frame_kind": "frame", "zones": "no_fly_zones"},
    form={
        "origin": (_Origin, ...),
        "safety_distance": (schema_type(Distance), 0.0),
        "mission": (_Mission, _Mission()),
        "vehicles": (_listed(_Vehicle, MAX_VEHICLES), ...),
        "tasks": (_listed(_Task, MAX_TASKS), []),
        "zones": (_listed(_Zone, MAX_ZONES), []),
    },
)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; raise ScenarioError listing every problem."""
    path = Path(path)
    data = _read(path)
    return parse_scenario(data, source=str(path), path=path)


def parse_scenario(data: Any, source: str = "<scenario>", path: Path | None = None) -> Scenario:
    """Validate already-parsed data (the YAML/JSON structure) into a Scenario."""
    if not isinstance(data, dict):
        raise ScenarioError(source, [f"top level must be a mapping, got {_kind(data)}"])
    try:
        model = _Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(source, _shape_problems(exc, data)) from None
    problems: list[str] = []
    scenario = _build(model, path, problems)
    problems += _semantic_problems(scenario)
    if problems:
        raise ScenarioError(source, problems)
    return scenario


# -- reading ---------------------------------------------------------------


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys (YAML silently keeps the last)."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False):
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"a mapping key must be a plain value, got {_kind(key)}",
                key_node.start_mark,
            ) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"duplicate key {key!r} (first at line {seen[key] + 1})",
                key_node.start_mark,
            )
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
    _construct_mapping,  # type: ignore[arg-type]
)


def _read(path: Path) -> Any:
    source = str(path)
    try:
        raw = read_bounded(path)
    except FileReadError as exc:
        raise ScenarioError(source, [str(exc)]) from None
    try:
        return _parse_text(raw, path)
    except RecursionError:
        raise ScenarioError(source, ["nested too deeply to read"]) from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of thousands of digits
        why = str(exc).split(";")[0].split(":")[0]
        raise ScenarioError(source, [f"unreadable value ({why})"]) from None


def _parse_text(raw: bytes, path: Path) -> Any:
    source = str(path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            source, [f"not UTF-8 text (invalid byte at offset {exc.start})"]
        ) from None
    if not text.strip():
        raise ScenarioError(source, ["file is empty"])
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioError(
                source, [f"JSON syntax error at line {exc.lineno}, column {exc.colno}: {exc.msg}"]
            ) from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        if problem.startswith("duplicate key"):
            raise ScenarioError(source, [f"line {mark.line + 1}: {problem}"]) from None
        raise ScenarioError(source, [f"YAML syntax error{where}: {problem}"]) from None


# -- shape problems (pydantic) ----------------------------------------------


def _loc(loc: Iterable[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The pydantic model class that owns the mapping at ``loc`` (for did-you-mean)."""
    model: type[BaseModel] | None = _Scenario
    for part in loc:
        if isinstance(part, int) or model is None:
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        model = _inner_model(field.annotation)
    return model


def _inner_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _inner_model(arg)
        if found is not None:
            return found
    return None


def _shape_problems(exc: ValidationError, data: Any) -> list[str]:
    problems: list[str] = []
    seen: set[str] = set()
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        # An id is int | str: report the member the input's type chose, not the other one.
        given = err.get("input")
        if isinstance(given, str) and {"int", "constrained-int"} & set(map(str, loc)):
            continue
        if (
            isinstance(given, int)
            and not isinstance(given, bool)
            and {"str", "constrained-str"} & set(map(str, loc))
        ):
            continue
        # Union members produce one error each; keep the first per location.
        loc = tuple(p for p in loc if not (isinstance(p, str) and p in _UNION_TAGS))
        kind = err["type"]
        if kind == "extra_forbidden":
            owner = _model_at(loc[:-1])
            key = str(loc[-1])
            hint = ""
            if owner is not None:
                close = _did_you_mean(key, list(owner.model_fields))
                if close:
                    hint = f" (did you mean '{close}'?)"
            where = f"{_loc(loc[:-1])}: " if loc[:-1] else ""
            message = f"{where}unknown key '{key}'{hint}"
        elif kind == "missing":
            where = f"{_loc(loc[:-1])}: " if loc[:-1] else ""
            message = f"{where}missing field '{loc[-1]}'"
        elif loc and loc[-1] == "frame" and kind == "literal_error":
            message = f"frame: unknown frame {err.get('input')!r} (expected 'local' or 'geodetic')"
        elif kind in ("too_short", "too_long") and _is_point(loc):
            message = f"{_loc(loc)}: must be [x, y] (or [lat, lon]): 2 numbers"
        elif kind == "value_error":
            why = err["msg"].removeprefix("Value error, ")
            message = f"{_loc(loc)}: {why}, got {_kind(err.get('input'))}"
        elif kind in ("finite_number",):
            message = f"{_loc(loc)}: must be a finite number, got {_short(err.get('input'))}"
        elif kind in _BOUND_ERRORS:
            message = f"{_loc(loc)}: {err['msg'].lower()}, got {_short(err.get('input'))}"
        elif kind in ("too_short", "too_long"):
            message = f"{_loc(loc)}: {err['msg'].lower()}"
        else:
            message = f"{_loc(loc)}: {err['msg'].lower()}, got {_kind(err.get('input'))}"
        if message not in seen:
            seen.add(message)
            problems.append(message)
    return _collapse_unions(problems)


def _is_point(loc: tuple[Any, ...]) -> bool:
    """``loc`` is one point (a position, or a polygon's vertex), not a list of them."""
    return bool(loc) and (
        loc[-1] == "position"
        or (len(loc) >= 2 and loc[-2] == "polygon" and isinstance(loc[-1], int))
    )


_UNION_TAGS = frozenset({"int", "str", "float", "none", "constrained-int", "constrained-str"})
_BOUND_ERRORS = frozenset(
    {"greater_than", "greater_than_equal", "less_than_equal", "less_than", "literal_error"}
)


def _did_you_mean(key: str, names: list[str]) -> str | None:
    close = difflib.get_close_matches(key, names, n=1, cutoff=0.5)
    if close:
        return close[0]
    return next((n for n in names if key.lower() in n), None)


def _collapse_unions(problems: list[str]) -> list[str]:
    """Several messages for one location come from union members; keep the first."""
    out: list[str] = []
    locs: set[str] = set()
    for p in problems:
        loc = p.split(": ", 1)[0]
        if loc in locs and ("unknown key" not in p and "missing field" not in p):
            continue
        locs.add(loc)
        out.append(p)
    return out


def _short(value: Any, limit: int = 40) -> str:
    """``repr(value)``, cut to about ``limit`` characters (messages stay one short line)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**limit:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 5]}...{text[-1]} ({len(text)} chars)"


def _kind(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, (int, float)):
        return f"a number ({_short(value)})"
    if isinstance(value, str):
        return f"a string ({_short(value)})"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


# -- building the domain objects ---------------------------------------------


def _value(cls: type, model: BaseModel, **changes: Any) -> Any:
    """The frozen ``cls`` of a validated file model: every field the file sets as it is,
    ``changes`` where the value differs from the file's form."""
    names = type(model).model_fields
    given = {f.name: getattr(model, f.name) for f in dataclasses.fields(cls) if f.name in names}
    return cls(**(given | changes))


def _build(model: BaseModel, path: Path | None, problems: list[str]) -> Scenario:
    local = _to_local(model, problems)
    vehicles = tuple(
        _value(
            Vehicle,
            v,
            id=str(v.id),
            position=local(v.position, f"vehicles[{i}].position"),
            heading=None if v.heading is None else v.heading % 360.0,
            range=math.inf if v.range is None else v.range,
            capabilities=frozenset(v.capabilities),
            system_id=_system_id(v),
            guidance=_value(Guidance, v.guidance),
        )
        for i, v in enumerate(model.vehicles)
    )
    tasks = tuple(
        _value(Task, t, id=str(t.id), position=local(t.position, f"tasks[{i}].position"))
        for i, t in enumerate(model.tasks)
    )
    zones = tuple(
        NoFlyZone(
            id=str(z.id),
            polygon=tuple(
                local(p, f"no_fly_zones[{i}].polygon[{k}]") for k, p in enumerate(z.polygon)
            ),
        )
        for i, z in enumerate(model.no_fly_zones)
    )
    return _value(
        Scenario,
        model,
        origin=_value(Origin, model.origin),
        mission=_value(MissionSettings, model.mission),
        vehicles=vehicles,
        tasks=tasks,
        zones=zones,
        frame_kind=model.frame,
        source=path,
    )


def _system_id(v: BaseModel) -> int | None:
    """The vehicle's MAVLink system id: as given, else its id when that is 1 to 255."""
    if v.system_id is not None:
        return v.system_id
    return v.id if isinstance(v.id, int) and 1 <= v.id <= 255 else None


def _to_local(model: BaseModel, problems: list[str]):
    """The file's positions in the local frame: as they are, or converted from [lat, lon]
    (a point out of range or too far from the origin is a problem, and nan)."""
    frame = LocalFrame(model.origin.lat, model.origin.lon)
    geodetic = model.frame == "geodetic"

    def local(pos: tuple[float, float], where: str) -> tuple[float, float]:
        if not geodetic:
            return (float(pos[0]), float(pos[1]))
        lat, lon = pos
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            problems.append(f"{where}: [lat, lon] out of range: [{lat}, {lon}]")
            return (math.nan, math.nan)
        x, y = frame.to_local(lat, lon)
        if max(abs(x), abs(y)) > MAX_COORD_M:
            problems.append(
                f"{where}: [{lat}, {lon}] is more than {MAX_COORD_M / 1000:g} km from the origin"
            )
            return (math.nan, math.nan)
        return (x, y)

    return local


# -- semantic problems ---------------------------------------------------------


def _semantic_problems(s: Scenario) -> list[str]:
    """What only the whole scenario can tell: ids, time windows, the zones' polygons, and
    points inside or too close to a zone."""
    problems = _id_problems(s)
    for i, t in enumerate(s.tasks):
        if t.time_window is not None and t.time_window[1] < t.time_window[0]:
            problems.append(
                f"tasks[{i}].time_window: end {t.time_window[1]:g} s is before start "
                f"{t.time_window[0]:g} s"
            )
    total = sum(len(z.polygon) for z in s.zones)
    if total > MAX_TOTAL_ZONE_VERTICES:
        problems.append(
            f"no_fly_zones: {total} polygon vertices in all, more than the limit of "
            f"{MAX_TOTAL_ZONE_VERTICES}"
        )
        return problems
    polygons = _zone_polygons(s, problems)
    if polygons:
        problems += _points_near_zones(s, polygons)
    return problems


def _id_problems(s: Scenario) -> list[str]:
    """No vehicles; duplicate ids in a section; a MAVLink system id used twice."""
    problems: list[str] = []
    if not s.vehicles:
        problems.append("vehicles: no vehicles (at least one is needed)")
    for section, items in (("vehicles", s.vehicles), ("tasks", s.tasks), ("no_fly_zones", s.zones)):
        first: dict[str, int] = {}
        for i, item in enumerate(items):
            if item.id in first:
                other = f"{section}[{first[item.id]}]"
                problems.append(f"{section}[{i}].id: duplicate id '{item.id}' (also {other})")
            else:
                first[item.id] = i
    sysids: dict[int, int] = {}
    for i, v in enumerate(s.vehicles):
        if v.system_id is None:
            continue
        if v.system_id in sysids:
            problems.append(
                f"vehicles[{i}].system_id: system id {v.system_id} also used by "
                f"vehicles[{sysids[v.system_id]}]"
            )
        sysids.setdefault(v.system_id, i)
    return problems


def _zone_polygons(s: Scenario, problems: list[str]) -> list[tuple[int, NoFlyZone, Polygon]]:
    """The zones whose polygons are valid (index, zone, polygon); the others' problems are
    added to ``problems``."""
    polygons: list[tuple[int, NoFlyZone, Polygon]] = []
    for i, z in enumerate(s.zones):
        if len(z.polygon) < 3:
            problems.append(
                f"no_fly_zones[{i}].polygon: needs at least 3 vertices, got {len(z.polygon)}"
            )
            continue
        if not np.all(np.isfinite(np.asarray(z.polygon))):
            continue  # already reported (geodetic out of range)
        poly = Polygon(z.polygon)
        if not poly.is_valid:
            reason = explain_validity(poly)
            if "Self-intersection" in reason or "Ring Self-intersection" in reason:
                problems.append(
                    f"no_fly_zones[{i}].polygon: self-intersecting ({_where(reason, s)})"
                )
            else:
                problems.append(f"no_fly_zones[{i}].polygon: invalid polygon ({reason})")
            continue
        if poly.area <= 0:
            problems.append(f"no_fly_zones[{i}].polygon: has zero area")
            continue
        polygons.append((i, z, poly))
    return polygons


def _points_near_zones(s: Scenario, polygons: list[tuple[int, NoFlyZone, Polygon]]) -> list[str]:
    """Starts and tasks inside a zone or closer to one than the safety distance."""
    problems: list[str] = []
    tree = shapely.STRtree([p for _, _, p in polygons])
    for section, items in (("vehicles", s.vehicles), ("tasks", s.tasks)):
        word = "starts" if section == "vehicles" else "lies"
        for i, item in enumerate(items):
            if not np.all(np.isfinite(item.position)):
                continue
            pt = ShapelyPoint(item.position)
            near = tree.query(pt, predicate="dwithin", distance=s.safety_distance)
            for k in sorted(near):
                _, zone, poly = polygons[k]
                if poly.covers(pt):
                    problems.append(
                        f"{section}[{i}].position: {section[:-1]} '{item.id}' {word} inside "
                        f"no-fly zone '{zone.id}'"
                    )
                    continue
                d = poly.distance(pt)
                if d < s.safety_distance:
                    problems.append(
                        f"{section}[{i}].position: {section[:-1]} '{item.id}' {word} "
                        f"{d:.0f} m from no-fly zone '{zone.id}', closer than "
                        f"safety_distance {s.safety_distance:g} m"
                    )
    return problems


def scenario_warnings(s: Scenario) -> list[str]:
    """What is valid but probably not meant: tasks no vehicle is able to do, a
    ``mission.land_start`` without ``end: land`` (it has no landing to start)."""
    have = set().union(*(v.capabilities for v in s.vehicles))
    warnings = [
        f"tasks[{i}].requires: no vehicle has capability '{t.requires}'; task '{t.id}' "
        "will stay unassigned"
        for i, t in enumerate(s.tasks)
        if t.requires is not None and t.requires not in have
    ]
    if s.mission.land_start and s.mission.end != "land":
        warnings.append(
            f"mission.land_start: ignored with end: {s.mission.end} (it marks the start of "
            "the landing that end: land adds)"
        )
    return warnings


def _where(reason: str, s: Scenario) -> str:
    """Shapely says 'Self-intersection[x y]'; in a geodetic file say lat/lon too."""
    try:
        coords = reason[reason.index("[") + 1 : reason.index("]")].split()
        x, y = float(coords[0]), float(coords[1])
    except (ValueError, IndexError):
        return reason
    if s.frame_kind == "geodetic":
        lat, lon = s.frame.to_geodetic(x, y)
        return f"edges cross near lat {lat:.6f}, lon {lon:.6f}"
    return f"edges cross near x {x:.1f}, y {y:.1f}"
