"""plan.json: one typed schema that both writes and reads it.

The models below are the only declaration of the document. :func:`build_plan_document`
fills them from a :class:`~planner.plan_result.PlanResult`, :func:`plan_json_text` writes
them, :func:`read_plan_document` and :func:`read_plan_index` validate a file back into them.

The document starts with ``"format": "mavplan-plan", "version": 1``. A reader refuses
another ``format`` (a foreign file) and a newer ``version`` (written by a newer mavplan)
in one line. A file without either key is an index written by hand (or by a mavplan from
before the version field): only its ``vehicles`` entries' ``id``, ``file``, ``connection``
and ``system_id`` are read, which is all ``mavplan upload DIR`` needs.

Adding a key is compatible (readers ignore keys they do not know); renaming or removing
one, or changing its meaning, needs a new ``PLAN_VERSION``.
"""

from __future__ import annotations

import json
import math
import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, Literal, TypeVar

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
    field_validator,
)

from groundstation.formats.waypoints import clip
from mavproto.items import Command, MissionItem
from planner.errors import MavplanError
from planner.plan_result import PlanResult, VehicleFlight, VehiclePlan
from planner.scenario import Scenario

PLAN_FORMAT = "mavplan-plan"
PLAN_VERSION = 1  # the newest version this mavplan writes and reads

_M = TypeVar("_M", bound=BaseModel)
Number = StrictFloat  # JSON numbers (an integer is accepted; a bool or a string is not)
OptionalNumber = StrictFloat | None  # null where the value is infinite (never flown to, ...)


class PlanIndexError(MavplanError):
    """A plan.json is missing, corrupt, foreign or newer than this mavplan reads."""


class _Model(BaseModel):
    # Keys a newer mavplan of the same version added are ignored, not refused.
    model_config = ConfigDict(frozen=True, extra="ignore")


def waypoints_name(vehicle_id: str) -> str:
    return f"vehicle-{vehicle_id}.waypoints"


def plan_name(vehicle_id: str) -> str:
    return f"vehicle-{vehicle_id}.plan"


# -- the schema -------------------------------------------------------------------------


class IndexEntry(_Model):
    """What ``mavplan upload DIR`` relies on for one vehicle: who, which file, where."""

    id: StrictStr = Field(description="the vehicle id (an integer is read as its digits)")
    file: StrictStr | None = Field(None, description="its .waypoints, null without tasks")
    connection: StrictStr | None = Field(None, description="from the scenario, if it says")
    system_id: StrictInt | None = Field(None, ge=1, le=255)

    @field_validator("id", mode="before")
    @classmethod
    def _id(cls, value: Any) -> Any:
        from planner.load import id_problem

        if isinstance(value, int) and not isinstance(value, bool) and abs(value) < 10**64:
            value = str(value)
        if not isinstance(value, str) or len(value) > 64:
            raise ValueError("must be a string or integer of at most 64 characters")
        if why := id_problem(value):
            raise ValueError(why)
        return value

    @field_validator("file")
    @classmethod
    def _plain_name(cls, value: str | None) -> str | None:
        if value is not None and (Path(value).name != value or value in ("", ".", "..")):
            raise ValueError("must be a file name in the plan's directory")
        return value


class Objective(_Model):
    predicted: Number
    flown: Number


class Guidance(_Model):
    law: StrictStr
    period: Number
    damping: Number
    wp_radius: Number


class TaskFlightEntry(_Model):
    id: StrictStr
    miss_m: OptionalNumber
    time_s: OptionalNumber
    radius_m: Number
    within: StrictBool
    completed_by: StrictStr | None


class FlightEntry(_Model):
    """``vehicles[].flight``: the plan-time flight of the vehicle's waypoints."""

    guidance: Guidance
    length_m: Number
    duration_s: Number
    clearance_m: OptionalNumber
    zone_clearance_m: dict[StrictStr, OptionalNumber]
    objective: Number
    completed: StrictBool
    misses: StrictInt
    tasks: tuple[TaskFlightEntry, ...]


class VehicleEntry(IndexEntry):
    """One vehicle of the plan (every vehicle, with tasks or not)."""

    tasks: tuple[StrictStr, ...]  # visiting order
    predicted_length_m: Number
    track_length_m: Number
    waypoints: StrictInt  # NAV_WAYPOINT items after home
    plan_file: StrictStr | None
    mission_items: StrictInt  # home included
    waypoint_length_m: Number
    r_min_m: Number
    objective: Objective
    notes: tuple[StrictStr, ...]
    flight: FlightEntry | None  # null without tasks


class Solver(_Model):
    name: StrictStr
    seed: StrictInt
    time_limit_s: OptionalNumber  # the search budget it was given (null: none)
    objective: Number
    bound: OptionalNumber  # the best known bound on the optimum (null: none)
    bound_kind: Literal["exact", "upper", "none"]


class Timings(_Model):
    paths: Number
    assign: Number
    smooth: Number
    total: Number


class FlightCheck(_Model):
    """Summary of the flight check (its time is part of ``timings_s.total``)."""

    tasks: StrictInt
    within: StrictInt
    worst_miss_m: OptionalNumber
    compute_s: Number


class PlanDocument(_Model):
    """The whole plan.json."""

    format: Literal["mavplan-plan"] = PLAN_FORMAT
    version: StrictInt = PLAN_VERSION
    scenario: StrictStr
    objective: Objective
    vehicles: tuple[VehicleEntry, ...]
    unassigned: tuple[StrictStr, ...]
    unassigned_reasons: dict[StrictStr, StrictStr]
    solver: Solver
    timings_s: Timings
    flight_check: FlightCheck
    mavplan: StrictStr  # the version of mavplan that wrote it


class PlanIndex(_Model):
    """The part of a plan.json an index written by hand must have."""

    vehicles: tuple[IndexEntry, ...]


# -- writing -------------------------------------------------------------------------------


def build_plan_document(
    result: PlanResult, scenario: Scenario, missions: dict[str, list[MissionItem]]
) -> PlanDocument:
    """The plan.json of ``result``; ``missions`` are the vehicles' items (home first)."""
    a = result.assignment
    return PlanDocument(
        scenario=scenario.name,
        objective=Objective(predicted=result.predicted_objective, flown=result.flown_objective),
        vehicles=tuple(_vehicle_entry(p, missions.get(p.vehicle.id, [])) for p in result.vehicles),
        unassigned=tuple(str(t) for t in result.unassigned),
        unassigned_reasons={str(k): v for k, v in result.unassigned_reasons.items()},
        solver=Solver(
            name=a.solver,
            seed=int(a.seed),
            time_limit_s=a.time_limit_s,
            objective=a.objective,
            bound=a.bound,
            bound_kind=a.bound_kind,  # type: ignore[arg-type]  # checked by the model
        ),
        timings_s=Timings(**{k: float(result.timings_s[k]) for k in Timings.model_fields}),
        flight_check=_flight_check(result),
        mavplan=_version(),
    )


def plan_json_text(document: PlanDocument) -> str:
    """The file's text; ValueError if a number is NaN or infinite (JSON cannot hold it)."""
    data = document.model_dump(mode="json")
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def _vehicle_entry(plan: VehiclePlan, items: list[MissionItem]) -> VehicleEntry:
    vid = str(plan.vehicle.id)
    return VehicleEntry(
        id=vid,
        tasks=tuple(str(t) for t in plan.task_ids),
        predicted_length_m=_round(plan.predicted_length),
        track_length_m=_round(plan.track_length),
        waypoints=sum(1 for item in items[1:] if item.command == Command.NAV_WAYPOINT),
        file=waypoints_name(vid) if plan.has_tasks else None,
        plan_file=plan_name(vid) if plan.has_tasks else None,
        mission_items=len(items),
        waypoint_length_m=_round(plan.waypoint_length),
        r_min_m=_round(plan.vehicle.r_min),
        objective=Objective(predicted=plan.predicted_objective, flown=plan.flown_objective),
        notes=tuple(plan.notes),
        # For `mavplan upload DIR`: where the vehicle is reached, when the scenario says.
        connection=plan.vehicle.connection,
        system_id=plan.vehicle.system_id,
        flight=None if plan.flight is None else _flight_entry(plan, plan.flight),
    )


def _flight_entry(plan: VehiclePlan, flight: VehicleFlight) -> FlightEntry:
    g = plan.vehicle.guidance
    return FlightEntry(
        guidance=Guidance(law=g.law, period=g.period, damping=g.damping, wp_radius=g.wp_radius),
        length_m=_round(flight.length_m),
        duration_s=_round(flight.duration_s),
        clearance_m=_finite(flight.clearance_m),
        zone_clearance_m={str(k): _finite(v) for k, v in flight.zone_clearance_m.items()},
        objective=flight.objective,
        completed=flight.completed,
        misses=len(flight.misses),
        tasks=tuple(
            TaskFlightEntry(
                id=str(t.task_id),
                miss_m=_finite(t.miss_m),
                time_s=_finite(t.time_s),
                radius_m=t.radius_m,
                within=t.within,
                completed_by=t.completed_by or None,
            )
            for t in flight.tasks
        ),
    )


def _flight_check(result: PlanResult) -> FlightCheck:
    tasks = [t for p in result.vehicles if p.flight is not None for t in p.flight.tasks]
    return FlightCheck(
        tasks=len(tasks),
        within=sum(1 for t in tasks if t.within),
        worst_miss_m=_finite(max((t.miss_m for t in tasks), default=0.0)),
        compute_s=float(result.timings_s.get("fly", 0.0)),
    )


def _finite(value: float) -> float | None:
    """A number for JSON: rounded, or null when infinite (never flown to, no zones)."""
    return _round(value) if math.isfinite(value) else None


def _round(value: float) -> float:
    return round(float(value), 3)


def _version() -> str:
    try:
        return version("mavplan")
    except PackageNotFoundError:
        return "0+unknown"


# -- reading -------------------------------------------------------------------------------


def read_plan_document(path: str | os.PathLike[str]) -> PlanDocument:
    """The whole plan.json at ``path``, validated; :class:`PlanIndexError` if it is not one
    this mavplan wrote (a hand-written index without ``format`` is refused here too)."""
    source = Path(path)
    doc = _load(source)
    if _versioned(source, doc) is None:
        raise _bad(source, f"no 'format': {PLAN_FORMAT!r}")
    return _validate(source, PlanDocument, doc)


def read_plan_index(path: str | os.PathLike[str]) -> tuple[IndexEntry, ...]:
    """The ``vehicles`` entries of a plan.json, checked: what ``upload DIR`` may rely on.

    Each entry has an ``id``, ``file`` (None or a plain file name in the directory),
    ``connection`` (None or a string) and ``system_id`` (None or 1..255). A document
    mavplan wrote is validated whole; an index without ``format`` only for these keys.
    Raises :class:`PlanIndexError` naming the file and the first problem.
    """
    source = Path(path)
    doc = _load(source)
    model = PlanIndex if _versioned(source, doc) is None else PlanDocument
    return _validate(source, model, doc).vehicles


def _bad(source: Path, why: str) -> PlanIndexError:
    return PlanIndexError(f"{source}: not a mavplan plan ({why})")


def _load(source: Path) -> dict[str, Any]:
    from planner.files import FileReadError, read_bounded

    try:
        doc = json.loads(read_bounded(source).decode("utf-8"))
    except FileReadError as exc:
        raise _bad(source, str(exc)) from None
    except RecursionError:
        raise _bad(source, "nested too deeply") from None
    except ValueError as exc:  # JSON syntax, encoding, an integer of thousands of digits
        raise _bad(source, str(exc)[:80]) from None
    if not isinstance(doc, dict):
        raise _bad(source, "not a JSON object")
    if not isinstance(doc.get("vehicles"), list):
        raise _bad(source, "no 'vehicles' list")
    return doc


def _versioned(source: Path, doc: dict[str, Any]) -> int | None:
    """The document's version; None for an index without ``format`` and ``version``."""
    if "format" not in doc and "version" not in doc:
        return None
    fmt, ver = doc.get("format"), doc.get("version")
    if fmt != PLAN_FORMAT:
        raise _bad(source, f"format {clip(fmt)}, expected {PLAN_FORMAT!r}")
    if isinstance(ver, bool) or not isinstance(ver, int) or ver < 1:
        raise _bad(source, f"version {clip(ver)} is not a positive integer")
    if ver > PLAN_VERSION:
        raise PlanIndexError(
            f"{source}: plan.json version {ver} was written by a newer mavplan "
            f"(this one reads up to version {PLAN_VERSION}); upgrade mavplan"
        )
    return ver


def _validate(source: Path, model: type[_M], doc: dict[str, Any]) -> _M:
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in first["loc"])
        msg = str(first["msg"]).removeprefix("Value error, ")
        raise _bad(source, f"{where.lstrip('.')}: {msg}") from None
