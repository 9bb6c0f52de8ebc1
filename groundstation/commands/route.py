"""`mavplan route SCENARIO FROM TO`: the shortest safe route between two points.

FROM and TO are a vehicle id (its start), a task id, ``vehicle:ID`` / ``task:ID`` to say which
when an id names both, or ``x,y`` in local metres. Prints the length and the polyline, in local
metres and in lat/lon.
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
    if "," in text:
        try:
            x, y = (float(v) for v in text.split(","))
        except ValueError:
            raise EndpointError(
                f"{_clip(text)} is not a point: write x,y in local metres"
            ) from None
        if not all(math.isfinite(v) and abs(v) <= MAX_COORD_M for v in (x, y)):
            raise EndpointError(
                f"{_clip(text)}: x and y must be finite, at most {MAX_COORD_M:g} m from the origin"
            )
        return f"point ({x:g}, {y:g})", (x, y)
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


def _clip(text: str, limit: int = 40) -> str:
    return repr(text) if len(text) <= limit else f"{text[:limit]!r}... ({len(text)} chars)"


# ignore_unknown_options lets a point with a negative x ("-2000,500") through as an argument.
@click.command("route", context_settings={"ignore_unknown_options": True})
@click.argument("scenario", type=click.Path(exists=True, dir_okay=False))
@click.argument("origin", metavar="FROM")
@click.argument("goal", metavar="TO")
def command(scenario: str, origin: str, goal: str) -> None:
    """Shortest route from FROM to TO keeping the safety distance from every no-fly zone.

    FROM and TO: a vehicle id, a task id, vehicle:ID, task:ID, or x,y (local metres).
    """
    s = load_scenario(scenario)
    a_label, a = resolve_endpoint(s, origin)
    b_label, b = resolve_endpoint(s, goal)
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
