"""Scenario files (YAML or JSON) -> :class:`planner.scenario.Scenario`, strictly validated.

Two passes. The first (pydantic) checks the shape: known keys, required
fields, types, finite numbers, positive speeds. The second checks what only the
whole scenario can tell: duplicate ids, polygon validity, points inside or too
close to a zone, time windows. Every problem is collected, each as one line
naming its entry (``tasks[3].position``), and reported together as a
:class:`planner.errors.ScenarioError`; nothing downstream runs on a bad file.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import shapely
import yaml
from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationError, field_validator
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from planner.errors import ScenarioError
from planner.files import FileReadError, read_bounded
from planner.frame import LocalFrame
from planner.scenario import MissionSettings, NoFlyZone, Origin, Scenario, Task, Vehicle
from planner.tracks.flight import Guidance

# -- limits ---------------------------------------------------------------------
# Every number and string is bounded, so nothing downstream sees a value that breaks file
# names, overflows an array or makes the work unbounded. Each limit is said in the message.

#: Longest id (vehicle, task, zone) and capability: ids become file names.
MAX_ID_CHARS = 64
#: Longest scenario name and connection string.
MAX_NAME_CHARS = 200
#: Largest |x|, |y| in local metres (and largest distance of a geodetic point from the origin).
MAX_COORD_M = 1_000_000.0
#: Largest sizes planned in reasonable time and memory on a small machine (2 000 tasks plan in
#: about 25 s and 0.5 GB with `mavplan plan` on this 2-core machine; 5 000 took over 2 min).
MAX_VEHICLES = 100
MAX_TASKS = 2_000
MAX_ZONES = 2_000
MAX_ZONE_VERTICES = 10_000  # per zone
MAX_TOTAL_ZONE_VERTICES = 50_000
MAX_CAPABILITIES = 64  # per vehicle
#: Bounds of the physical quantities (generous; they only keep arrays and floats sane).
MAX_DISTANCE_M = 1.0e6  # safety distance, deviation, acceptance radius
MAX_RANGE_M = 1.0e8
MAX_SPEED = 400.0  # m/s
MIN_SPEED = 0.1  # m/s: below it turn radii vanish and the turn model's numbers overflow
MIN_TURN_RATE, MAX_TURN_RATE = 0.5, 360.0  # deg/s: a turn radius of at most speed / 0.5 deg/s
MAX_ALTITUDE_M = 100_000.0
MAX_SECONDS = 1.0e7  # time windows, service times
MAX_SCORE = 1.0e9
MAX_WEIGHT = 1.0e6  # cost weight, discount
MAX_INT_ID = 10**18  # integer ids (their text is an id, so also at most MAX_ID_CHARS)

Distance = Annotated[float, Field(ge=0, le=MAX_DISTANCE_M, allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-MAX_COORD_M, le=MAX_COORD_M, allow_inf_nan=False)]
Altitude = Annotated[float, Field(ge=-MAX_ALTITUDE_M, le=MAX_ALTITUDE_M, allow_inf_nan=False)]
Seconds = Annotated[float, Field(ge=0, le=MAX_SECONDS, allow_inf_nan=False)]
Weight = Annotated[float, Field(ge=0, le=MAX_WEIGHT, allow_inf_nan=False)]
IdText = Annotated[str, Field(min_length=1, max_length=MAX_ID_CHARS)]
Ident = Annotated[
    Annotated[int, Field(ge=-MAX_INT_ID, le=MAX_INT_ID)] | IdText,
    Field(union_mode="left_to_right"),
]
Position = tuple[Coordinate, Coordinate]


def id_problem(text: str) -> str | None:
    """Why ``text`` cannot be an id (they become file names and table cells), or None.

    Printable, at most MAX_ID_CHARS characters, no path separator, not '.' or '..'.
    """
    if len(text) > MAX_ID_CHARS:
        return f"must be at most {MAX_ID_CHARS} characters"
    if any(not ch.isprintable() for ch in text):
        return "must not contain control characters (NUL, newline, ...)"
    if "/" in text or "\\" in text:
        return "must not contain '/' or '\\' (ids name files)"
    if text.strip(".") == "":
        return "must not be '.' or '..' (ids name files)"
    return None


def _check_id(v: Any) -> Any:
    if isinstance(v, bool):
        raise ValueError("must be an integer or a string")
    if isinstance(v, str) and v and len(v) <= MAX_ID_CHARS and (why := id_problem(v)):
        raise ValueError(why)  # (too long or empty: the schema's own message)
    return v


def _check_text(v: Any) -> Any:
    if isinstance(v, str) and any(not ch.isprintable() for ch in v):
        raise ValueError("must not contain control characters (NUL, newline, ...)")
    return v


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Origin(_Strict):
    lat: Annotated[float, Field(ge=-90, le=90, allow_inf_nan=False)]
    lon: Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)]
    alt: Altitude = 0.0


class _Mission(_Strict):
    altitude: Altitude = 100.0
    max_deviation: Annotated[float, Field(gt=0, le=MAX_DISTANCE_M, allow_inf_nan=False)] = 50.0
    acceptance_radius: Distance = 100.0
    end: Literal["none", "rtl", "loiter"] = "none"
    return_home: StrictBool = False
    takeoff: StrictBool = False


class _Guidance(_Strict):
    # ArduPlane's NAVL1_PERIOD / NAVL1_DAMPING / WP_RADIUS (AP_L1_Control var_info ranges);
    # the defaults are planner.tracks.flight.Guidance's.
    law: Literal["l1"] = Guidance.law
    period: Annotated[float, Field(gt=0, le=60, allow_inf_nan=False)] = Guidance.period
    damping: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = Guidance.damping
    wp_radius: Annotated[float, Field(gt=0, le=10000, allow_inf_nan=False)] = Guidance.wp_radius


class _Vehicle(_Strict):
    id: Ident
    position: Position
    heading: Annotated[float, Field(ge=-3600, le=3600, allow_inf_nan=False)] | None = None
    speed: Annotated[float, Field(ge=MIN_SPEED, le=MAX_SPEED, allow_inf_nan=False)]
    max_turn_rate: Annotated[float, Field(ge=MIN_TURN_RATE, le=MAX_TURN_RATE, allow_inf_nan=False)]
    range: Annotated[float, Field(gt=0, le=MAX_RANGE_M, allow_inf_nan=False)] | None = None
    cost_weight: Weight = 0.0
    capabilities: Annotated[list[IdText], Field(max_length=MAX_CAPABILITIES)] = []
    connection: Annotated[str, Field(max_length=MAX_NAME_CHARS)] | None = None
    system_id: Annotated[int, Field(ge=1, le=255)] | None = None
    guidance: _Guidance = _Guidance()

    _id = field_validator("id", mode="before")(_check_id)
    _text = field_validator("connection", mode="before")(_check_text)

    @field_validator("capabilities", mode="after")
    @classmethod
    def _capability_text(cls, v: list[str]) -> list[str]:
        for c in v:
            _check_text(c)
        return v


class _Task(_Strict):
    id: Ident
    position: Position
    score: Annotated[float, Field(ge=-MAX_SCORE, le=MAX_SCORE, allow_inf_nan=False)]
    discount: Weight = 0.0
    time_window: tuple[Seconds, Seconds] | None = None
    requires: IdText | None = None
    service_time: Seconds = 0.0

    _id = field_validator("id", mode="before")(_check_id)
    _text = field_validator("requires", mode="before")(_check_text)


class _Zone(_Strict):
    id: Ident
    polygon: Annotated[list[Position], Field(max_length=MAX_ZONE_VERTICES)]

    _id = field_validator("id", mode="before")(_check_id)


class _Scenario(_Strict):
    name: Annotated[str, Field(max_length=MAX_NAME_CHARS)]
    origin: _Origin
    frame: Literal["local", "geodetic"] = "local"
    safety_distance: Distance = 0.0
    mission: _Mission = _Mission()
    vehicles: Annotated[list[_Vehicle], Field(max_length=MAX_VEHICLES)]
    tasks: Annotated[list[_Task], Field(max_length=MAX_TASKS)] = []
    no_fly_zones: Annotated[list[_Zone], Field(max_length=MAX_ZONES)] = []

    _text = field_validator("name", mode="before")(_check_text)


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


def _build(model: _Scenario, path: Path | None, problems: list[str]) -> Scenario:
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

    vehicles = tuple(
        Vehicle(
            id=str(v.id),
            position=local(v.position, f"vehicles[{i}].position"),
            speed=v.speed,
            max_turn_rate=v.max_turn_rate,
            cost_weight=v.cost_weight,
            heading=None if v.heading is None else v.heading % 360.0,
            range=math.inf if v.range is None else v.range,
            capabilities=frozenset(v.capabilities),
            connection=v.connection,
            system_id=v.system_id
            if v.system_id is not None
            else (v.id if isinstance(v.id, int) and 1 <= v.id <= 255 else None),
            guidance=Guidance(**v.guidance.model_dump()),
        )
        for i, v in enumerate(model.vehicles)
    )
    tasks = tuple(
        Task(
            id=str(t.id),
            position=local(t.position, f"tasks[{i}].position"),
            score=t.score,
            discount=t.discount,
            time_window=None if t.time_window is None else (t.time_window[0], t.time_window[1]),
            requires=t.requires,
            service_time=t.service_time,
        )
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
    m = model.mission
    return Scenario(
        name=model.name,
        origin=Origin(model.origin.lat, model.origin.lon, model.origin.alt),
        safety_distance=model.safety_distance,
        mission=MissionSettings(
            altitude=m.altitude,
            max_deviation=m.max_deviation,
            acceptance_radius=m.acceptance_radius,
            end=m.end,
            return_home=m.return_home,
            takeoff=m.takeoff,
        ),
        vehicles=vehicles,
        tasks=tasks,
        zones=zones,
        frame_kind=model.frame,
        source=path,
    )


# -- semantic problems ---------------------------------------------------------


def _semantic_problems(s: Scenario) -> list[str]:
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

    if polygons:
        shapes = [p for _, _, p in polygons]
        tree = shapely.STRtree(shapes)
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
                    else:
                        d = poly.distance(pt)
                        if d < s.safety_distance:
                            problems.append(
                                f"{section}[{i}].position: {section[:-1]} '{item.id}' {word} "
                                f"{d:.0f} m from no-fly zone '{zone.id}', closer than "
                                f"safety_distance {s.safety_distance:g} m"
                            )
    return problems


def scenario_warnings(s: Scenario) -> list[str]:
    """What is valid but probably not meant: tasks no vehicle is able to do."""
    have = set().union(*(v.capabilities for v in s.vehicles))
    return [
        f"tasks[{i}].requires: no vehicle has capability '{t.requires}'; task '{t.id}' "
        "will stay unassigned"
        for i, t in enumerate(s.tasks)
        if t.requires is not None and t.requires not in have
    ]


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
