"""Seeded synthetic scenarios for tests and benchmarks (not for operators).

Two generators, both deterministic for a seed (one numpy ``default_rng`` each, drawn in
a fixed order, so a seed names the same scenario on every run and machine):

- :func:`random_scenario`: a large instance with the paper's kinematics (the benchmark
  instances 20x200 and 50x1000, and the tests that need many tasks and zones);
- :func:`random_mission`: a small mission of 1-3 vehicles and 3-7 tasks scaled to its
  vehicles, for end-to-end flight tests;
- :func:`zone_grid`: many square zones on a grid (the memory bound of path prediction),
  with :data:`PATHS_PROBE`, the script that measures a scenario's planner in a fresh process.

Shared by tests/ and benchmarks/ through the package, so neither imports the other.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Polygon

from planner.scenario import MissionSettings, NoFlyZone, Origin, Scenario, Task, Vehicle
from planner.tracks.turns import planned_radius, run_in_length


def _convex_zones(rng: np.random.Generator, n_zones: int, size: float, safety: float) -> list:
    """``n_zones`` random convex polygons in the middle 80 % of a ``size`` square, each
    more than 2.5 safety distances from the others (so no point is enclosed)."""
    zones: list[Polygon] = []
    while len(zones) < n_zones:
        cx, cy = rng.uniform(0.1 * size, 0.9 * size, 2)
        radius = rng.uniform(0.02, 0.05) * size
        angles = np.sort(rng.uniform(0, 2 * math.pi, rng.integers(4, 9)))
        r = radius * rng.uniform(0.6, 1.0, len(angles))
        poly = shapely.convex_hull(
            shapely.multipoints(np.column_stack([cx + r * np.cos(angles), cy + r * np.sin(angles)]))
        )
        if poly.geom_type != "Polygon" or poly.area < 0.2 * math.pi * radius**2:
            continue
        if all(poly.distance(z) > 2.5 * safety for z in zones):
            zones.append(poly)
    return zones


def _free_points(rng: np.random.Generator, n: int, size: float, union, keep: float) -> np.ndarray:
    """``n`` uniform points of a ``size`` square at least ``keep`` from ``union``."""
    out: list[np.ndarray] = []
    while len(out) < n:
        p = rng.uniform(0, size, 2)
        if shapely.distance(shapely.Point(p), union) >= keep:
            out.append(p)
    return np.array(out)


def _no_fly(zones: list[Polygon]) -> tuple[NoFlyZone, ...]:
    """The polygons as zones Z1, Z2, ... (exterior ring without the closing vertex)."""
    return tuple(
        NoFlyZone(id=f"Z{k + 1}", polygon=tuple(map(tuple, np.asarray(z.exterior.coords)[:-1])))
        for k, z in enumerate(zones)
    )


def _tasks(rng: np.random.Generator, points) -> tuple[Task, ...]:
    """Tasks 1, 2, ... at ``points``, scores uniform in [60, 150], the paper's discount."""
    return tuple(
        Task(
            id=str(j + 1),
            position=(float(p[0]), float(p[1])),
            score=float(rng.uniform(60, 150)),
            discount=0.0005,
        )
        for j, p in enumerate(points)
    )


def random_scenario(
    n_vehicles: int = 20,
    n_tasks: int = 200,
    n_zones: int = 12,
    *,
    seed: int = 0,
    size: float = 300_000.0,
    safety: float = 3000.0,
) -> Scenario:
    """A seeded instance with the paper's kinematics (200 m/s, 6 deg/s) in a ``size`` square.

    Zones are random convex polygons kept apart by more than twice the safety distance (so
    no point is enclosed); every start and task is at least 1.2 x ``safety`` from every zone.
    Vehicles have a random heading and a 1500 km range.
    """
    rng = np.random.default_rng(seed)
    zones = _convex_zones(rng, n_zones, size, safety)
    union = shapely.union_all(zones)
    starts = _free_points(rng, n_vehicles, size, union, 1.2 * safety)
    tasks = _free_points(rng, n_tasks, size, union, 1.2 * safety)
    vehicles = tuple(
        Vehicle(
            id=str(i + 1),
            position=(float(x), float(y)),
            speed=200.0,
            max_turn_rate=6.0,
            cost_weight=0.01,
            heading=float(rng.uniform(0, 360)),
            range=1_500_000.0,
        )
        for i, (x, y) in enumerate(starts)
    )
    return Scenario(
        name=f"random-{n_vehicles}x{n_tasks}-seed{seed}",
        origin=Origin(45.75, 126.63, 150.0),
        safety_distance=safety,
        mission=MissionSettings(
            altitude=1000.0, max_deviation=50.0, acceptance_radius=100.0, end="rtl"
        ),
        vehicles=vehicles,
        tasks=_tasks(rng, tasks),
        zones=_no_fly(zones),
    )


def _mission_zones(rng: np.random.Generator, size: float, safety: float) -> list:
    """0-3 convex zones in the middle 60 % of a ``size`` square, 3 safety distances apart."""
    zones: list[Polygon] = []
    for _ in range(int(rng.integers(0, 4))):
        centre = rng.uniform(0.2 * size, 0.8 * size, 2)
        radius = rng.uniform(0.04, 0.1) * size
        ang = np.sort(rng.uniform(0, 2 * np.pi, int(rng.integers(4, 8))))
        pts = centre + radius * np.column_stack([np.cos(ang), np.sin(ang)])
        hull = shapely.MultiPoint(pts).convex_hull
        if isinstance(hull, shapely.Polygon) and all(
            hull.distance(z) > 3.0 * safety for z in zones
        ):
            zones.append(hull)
    return zones


def _spaced_stops(rng, n: int, size: float, union, keep: float, spacing: float) -> list:
    """``n`` points at least ``keep`` from ``union`` (if any) and ``spacing`` apart."""
    stops: list[np.ndarray] = []
    while len(stops) < n:
        p = rng.uniform(0.0, size, 2)
        if union is not None and shapely.distance(shapely.Point(p), union) < keep:
            continue
        if all(float(np.hypot(*(p - q))) >= spacing for q in stops):
            stops.append(p)
    return stops


def random_mission(seed: int) -> Scenario:
    """A random small scenario for end-to-end flight tests, scaled to its vehicles.

    1-3 vehicles of one kind (speed 20-250 m/s, turn rate 3-20 deg/s, heading given or not),
    3-7 tasks, 0-3 convex zones, safety distance 0.3-1.5 r_min, acceptance radius 60-150 m,
    max_deviation 20-50 m, ``end: rtl`` or not. Stops keep 1.2 safety distances from every
    zone and, from each other, the room a run-in needs: 2 (run-in + planned radius) (closer
    tasks are geometry the run-in cannot serve; tests/test_flyable.py covers that case).
    """
    rng = np.random.default_rng(seed)
    speed = float(rng.uniform(20.0, 250.0))
    rate = float(rng.uniform(3.0, 20.0))
    proto = Vehicle("p", (0.0, 0.0), speed, rate)
    spacing = 2.0 * (run_in_length(proto, np.pi) + planned_radius(proto))
    safety = float(rng.uniform(0.3, 1.5)) * proto.r_min
    size = max(12.0 * spacing, 40.0 * safety)
    zones = _mission_zones(rng, size, safety)
    union = shapely.union_all(zones) if zones else None
    n_vehicles, n_tasks = int(rng.integers(1, 4)), int(rng.integers(3, 8))
    stops = _spaced_stops(rng, n_vehicles + n_tasks, size, union, 1.2 * safety, spacing)
    vehicles = tuple(
        Vehicle(
            id=str(i + 1),
            position=(float(stops[i][0]), float(stops[i][1])),
            speed=speed,
            max_turn_rate=rate,
            cost_weight=0.01,
            heading=float(rng.uniform(0, 360)) if rng.integers(0, 4) else None,
        )
        for i in range(n_vehicles)
    )
    tasks = _tasks(rng, stops[n_vehicles:])
    return Scenario(
        name=f"flyable-{seed}",
        origin=Origin(45.0, 7.0, 0.0),
        safety_distance=safety,
        mission=MissionSettings(
            altitude=100.0,
            max_deviation=float(rng.uniform(20.0, 50.0)),
            acceptance_radius=float(rng.uniform(60.0, 150.0)),
            end="rtl" if rng.integers(0, 2) else "none",
        ),
        vehicles=vehicles,
        tasks=tasks,
        zones=_no_fly(zones),
    )


#: A script, run as ``python -c PATHS_PROBE FILE`` in a fresh process (so that its peak RSS
#: is the planner's alone): builds FILE's path planner and cost matrix and prints one JSON
#: line ``{"nodes", "s", "mb", "outcome"}`` (graph nodes or null, seconds, peak RSS in MB,
#: "planned" or "refused: ..."). Plain text on purpose: it runs on older checkouts too.
PATHS_PROBE = r"""
import json, resource, sys, time
from planner.load import load_scenario
from planner.errors import MavplanError
from planner.paths import scenario_planner
s = load_scenario(sys.argv[1])
t0 = time.perf_counter()
try:
    p = scenario_planner(s)
    p.cost_matrix(s.points)
    nodes, outcome = len(p.obstacles.nodes), "planned"
except MavplanError as exc:
    nodes, outcome = None, "refused: " + str(exc).split(" (")[0]
dt = time.perf_counter() - t0
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"nodes": nodes, "s": dt, "mb": rss, "outcome": outcome}))
"""


def zone_grid(n: int, n_tasks: int = 10) -> dict:
    """A scenario document (the YAML/JSON structure): ``n`` square zones of 600 m on a 2 km
    grid, clearance 100 m, 2 vehicles and ``n_tasks`` tasks in the gaps between the zones."""
    side = int(n**0.5 + 0.999)
    zones = []
    for k in range(n):
        cx, cy = (k % side) * 2000.0 + 5000, (k // side) * 2000.0 + 5000
        zones.append(
            {
                "id": f"z{k}",
                "polygon": [
                    [cx - 300, cy - 300],
                    [cx + 300, cy - 300],
                    [cx + 300, cy + 300],
                    [cx - 300, cy + 300],
                ],
            }
        )
    tasks = [
        {
            "id": f"t{i}",
            # In the 1200 m gaps between grown zones: rows of three, 150 m apart.
            "position": [
                4000.0 + 2000 * (i // 3 % side),
                4000.0 + 2000 * (i // 3 // side % side) + 150 * (i % 3),
            ],
            "score": 10,
        }
        for i in range(n_tasks)
    ]
    return {
        "name": f"zones{n}",
        "origin": {"lat": 47.0, "lon": 8.0},
        "safety_distance": 100,
        "vehicles": [
            {"id": 1, "position": [0, 0], "speed": 25, "max_turn_rate": 15},
            {"id": 2, "position": [1000, 0], "speed": 25, "max_turn_rate": 15},
        ],
        "tasks": tasks,
        "no_fly_zones": zones,
    }
