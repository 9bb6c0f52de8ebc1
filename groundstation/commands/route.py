"""`mavplan route SCENARIO FROM TO`: the shortest safe route between two points.

FROM and TO are a vehicle id (its start), a task id, ``vehicle:ID`` / ``task:ID`` to say which
when an id names both, ``x,y`` or ``xy:X,Y`` in local metres (east, north of the origin), or
``ll:LAT,LON`` in degrees. Prints the length and the polyline, in local metres and in lat/lon.
Every label and error says which form a point was read as.
"""

from __future__ import annotations

import math

import click

from planner.errors import MavplanError, UnreachableError
from planner.load import MAX_COORD_M, load_scenario
from planner.paths import scenario_planner
from planner.scenario import Scenario


class EndpointError(MavplanError):
    """A FROM/TO argument names no vehicle, task or point, or names two."""


def resolve_endpoint(scenario: Scenario, text: str) -> tuple[str, tuple[float, float]]:
    """``(label, (x, y))`` for a FROM/TO argument (see the module docstring)."""
    kind, sep, ident = text.partition(":")
    if sep and kind in ("vehicle", "task"):
        ids = (
            [v.id for v in scenario.vehicles]
            if kind == "vehicle"
            else [t.id for t in scenario.tasks]
        )
        if ident not in ids:
            known = ", ".join(ids) or "none"
            raise EndpointError(f"{scenario.name}: no {kind} {ident!r} (known: {known})")
        item = scenario.vehicle(ident) if kind == "vehicle" else scenario.task(ident)
        return f"{kind} {ident}", item.position
    if sep and kind == "ll":
        return _latlon_point(scenario, text, ident)
    if sep and kind == "xy":
        return _xy_point(text, ident)
    if "," in text:
        return _xy_point(text, text)
    vehicles = [v for v in scenario.vehicles if v.id == text]
    tasks = [t for t in scenario.tasks if t.id == text]
    if vehicles and tasks:
        raise EndpointError(
            f"{_clip(text)} is both a vehicle and a task in {scenario.name}: "
            f"write vehicle:{text} or task:{text}"
        )
    if vehicles:
        return f"vehicle {text}", vehicles[0].position
    if tasks:
        return f"task {text}", tasks[0].position
    raise EndpointError(
        f"{_clip(text)} is no vehicle or task id of {scenario.name} and not a point x,y"
    )


def _xy_point(text: str, body: str) -> tuple[str, tuple[float, float]]:
    try:
        x, y = (float(v) for v in body.split(","))
    except ValueError:
        raise EndpointError(
            f"{_clip(text)} is not a point: write x,y (or xy:X,Y) in local metres "
            "or ll:LAT,LON in degrees"
        ) from None
    if not all(math.isfinite(v) and abs(v) <= MAX_COORD_M for v in (x, y)):
        raise EndpointError(
            f"{_clip(text)} read as x,y in local metres: x and y must be finite, "
            f"at most {MAX_COORD_M:g} m from the origin"
        )
    return f"point ({x:g}, {y:g})", (x, y)  # the metres form: the one a bare x,y always was


def _latlon_point(scenario: Scenario, text: str, body: str) -> tuple[str, tuple[float, float]]:
    try:
        lat, lon = (float(v) for v in body.split(","))
    except ValueError:
        raise EndpointError(f"{_clip(text)} is not a point: write ll:LAT,LON in degrees") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
        raise EndpointError(
            f"{_clip(text)} read as ll:LAT,LON: latitude must be in [-90, 90], "
            "longitude in [-180, 180]"
        )
    x, y = scenario.frame.to_local(lat, lon)
    if not all(math.isfinite(v) and abs(v) <= MAX_COORD_M for v in (x, y)):
        raise EndpointError(
            f"{_clip(text)} read as lat,lon ({lat:g}, {lon:g}): more than {MAX_COORD_M:g} m "
            "from the scenario's origin"
        )
    return f"point lat,lon ({lat:g}, {lon:g})", (float(x), float(y))


def latlon_hint(scenario: Scenario, text: str) -> str | None:
    """A note when a bare ``a,b`` of a geodetic scenario looks like lat,lon near its origin."""
    if scenario.frame_kind != "geodetic" or ":" in text or "," not in text:
        return None
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        return None
    if not (abs(a) <= 90 and abs(b) <= 180):
        return None
    x, y = scenario.frame.to_local(a, b)
    if math.hypot(x, y) > MAX_COORD_M:
        return None
    return f"note: {text} read as x,y in local metres; write ll:{text} for latitude, longitude"


def zone_too_close(scenario: Scenario, label: str, point: tuple[float, float]) -> str | None:
    """Why ``point`` cannot be routed from or to because of a zone (naming it), or None."""
    import shapely

    if "lat,lon" not in label:
        label += " (x,y in local metres)"
    for zone in scenario.zones:
        d = float(shapely.Polygon(zone.polygon).distance(shapely.Point(point)))
        if d == 0.0:
            return (
                f"{label} lies inside no-fly zone {zone.id!r}, so closer than "
                f"{scenario.safety_distance:g} m (the safety distance)"
            )
        if d < scenario.safety_distance:
            far = "less than 1 m" if d < 1 else f"{d:.0f} m"
            return (
                f"{label} is {far} from no-fly zone {zone.id!r}: closer than "
                f"{scenario.safety_distance:g} m (the safety distance)"
            )
    return None


def _clip(text: str, limit: int = 40) -> str:
    return repr(text) if len(text) <= limit else f"{text[:limit]!r}... ({len(text)} chars)"


# ignore_unknown_options lets a point with a negative x ("-2000,500") through as an argument.
@click.command("route", context_settings={"ignore_unknown_options": True})
@click.argument("scenario", type=click.Path(exists=True, dir_okay=False))
@click.argument("origin", metavar="FROM")
@click.argument("goal", metavar="TO")
def command(scenario: str, origin: str, goal: str) -> None:
    """Shortest route from FROM to TO keeping the safety distance from every no-fly zone.

    FROM and TO: a vehicle id, a task id, vehicle:ID, task:ID, x,y or xy:X,Y (local
    metres east, north of the origin) or ll:LAT,LON (degrees).
    """
    s = load_scenario(scenario)
    a_label, a = resolve_endpoint(s, origin)
    b_label, b = resolve_endpoint(s, goal)
    for text in (origin, goal):
        hint = latlon_hint(s, text)
        if hint is not None:
            click.echo(hint, err=True)
    for label, point in ((a_label, a), (b_label, b)):
        if label.startswith("point"):  # vehicles and tasks are checked when the scenario loads
            why = zone_too_close(s, label, point)
            if why is not None:
                raise UnreachableError(why)
    try:
        route = scenario_planner(s).route(a, b)
    except UnreachableError as exc:
        raise UnreachableError(f"{a_label} -> {b_label}: {exc}") from None
    lat, lon = s.frame.to_geodetic(route.points[:, 0], route.points[:, 1])
    click.echo(
        f"{a_label} -> {b_label}: {route.length:.1f} m, {len(route.points) - 2} turning points, "
        f"safety distance {s.safety_distance:g} m"
    )
    click.echo(f"{'#':>3} {'x_m':>12} {'y_m':>12} {'lat':>12} {'lon':>12}")
    for k, ((x, y), la, lo) in enumerate(zip(route.points, lat, lon, strict=True)):
        click.echo(f"{k:>3} {x:>12.1f} {y:>12.1f} {la:>12.7f} {lo:>12.7f}")
