"""End-to-end planning benchmark: the paper's 4x12 scenario, seeded 20x200 and 50x1000
instances, and a set of small random missions.

Per instance: time per stage (median of repeats), waypoints per vehicle, track length / predicted
length, flown / predicted objective, and the violations :func:`planner.tracks.track.check_track`
finds (turn radius, clearance, tasks, start heading). Then the mission *as an autopilot flies it*
(issue 11): every vehicle's waypoints flown by :func:`planner.tracks.flight.fly` (ArduPlane L1
guidance, NAVL1_PERIOD 20 s, damping 0.75, task items with param2 = acceptance radius): tasks passed
within the acceptance radius (%), the worst miss, the flown path's clearance, and the objective with
the flown arrival times / predicted. Also the whole ``mavplan plan`` command as a subprocess (median
of 3). Targets: paper compute <= 0.3 s, whole command <= 3 s, 20x200 <= 10 s, zero violations, 100 %
of tasks within radius, flown/predicted >= 0.99.

Run: ``python benchmarks/plan.py`` (a few minutes; ``--quick`` skips 50x1000); writes its
section of RESULTS.md.
"""

from __future__ import annotations

import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._results import table, write_section  # noqa: E402
from planner.assignment.objective import objective_from_legs  # noqa: E402
from planner.assignment.problem import Problem  # noqa: E402
from planner.errors import MavplanError  # noqa: E402
from planner.load import load_scenario  # noqa: E402
from planner.paths import cost_matrix  # noqa: E402
from planner.pipeline import plan_scenario  # noqa: E402
from planner.plan_result import PlanResult  # noqa: E402
from planner.scenario import Scenario  # noqa: E402
from planner.synthetic import random_mission, random_scenario  # noqa: E402
from planner.tracks.flight import Guidance, fly  # noqa: E402
from planner.tracks.track import check_track, polyline_clearance, zone_polygons  # noqa: E402

PAPER = ROOT / "missions" / "paper-4x12.yaml"
CLI_TIMEOUT_S = 120


def violations(scenario: Scenario, result: PlanResult) -> tuple[int, list[str], float]:
    """Count of check_track problems, their texts, and the waypoint polyline's min clearance."""
    problems: list[str] = []
    polys = zone_polygons(scenario.zones)
    clearance = math.inf
    for plan in result.vehicles:
        if not plan.has_tasks:
            continue
        problems += check_track(
            plan.track,
            r_min=plan.vehicle.r_min,
            safety_distance=scenario.safety_distance,
            zones=scenario.zones,
            task_points=[scenario.tasks[j].position for j in plan.task_indices],
            start_heading=plan.vehicle.heading_vector,
        )
        clearance = min(clearance, polyline_clearance(plan.waypoints, polys))
    return len(problems), problems, clearance


def flown(scenario: Scenario, result: PlanResult) -> dict:
    """The plan as the vehicles' guidance flies it: per task the closest approach, the flown
    paths' clearance, and the objective with the flown arrival times."""
    problem = Problem.from_scenario(scenario, cost_matrix(scenario).lengths)
    union = shapely.union_all(zone_polygons(scenario.zones)) if scenario.zones else None
    radius = scenario.mission.acceptance_radius
    misses: list[float] = []
    clearance = math.inf
    objective = 0.0
    for i, plan in enumerate(result.vehicles):
        if not plan.has_tasks:
            continue
        v, wp = plan.vehicle, plan.waypoints
        acc = np.zeros(len(wp))
        acc[list(plan.task_waypoint_indices)] = radius
        heading = v.heading
        if heading is None:
            heading = math.degrees(math.atan2(wp[1, 0] - wp[0, 0], wp[1, 1] - wp[0, 1]))
        guidance = getattr(v, "guidance", None) or Guidance()
        path = fly(wp[1:], tuple(wp[0]), heading, v.speed, v.max_turn_rate, guidance, acc[1:])
        on = [k - 1 for k in plan.task_waypoint_indices]
        misses += [float(path.miss_m[k]) for k in on]
        arrive = np.nan_to_num(path.closest_time_s[on], nan=np.inf) * v.speed
        legs = np.diff(np.concatenate([[0.0], arrive]))
        objective += objective_from_legs(problem, i, plan.task_indices, legs)
        if union is not None:
            clearance = min(
                clearance, float(shapely.distance(shapely.LineString(path.positions), union))
            )
    miss = np.nan_to_num(np.array(misses), nan=np.inf)
    return {
        "within": float(np.mean(miss <= radius)) if len(miss) else 1.0,
        "worst": float(miss.max(initial=0.0)),
        "clearance": clearance,
        "ratio": objective / result.predicted_objective if result.predicted_objective else 1.0,
        "floor": scenario.safety_distance - scenario.mission.max_deviation,
    }


def run_instance(label: str, scenario: Scenario, repeats: int) -> tuple[list, list, list[str]]:
    results, cpu = [], []
    for _ in range(repeats):
        t0 = time.process_time()
        results.append(plan_scenario(scenario, seed=0))
        cpu.append(time.process_time() - t0)
    result = results[-1]
    stage = {k: statistics.median(r.timings_s[k] for r in results) for k in result.timings_s}
    n_bad, problems, clearance = violations(scenario, result)
    active = [p for p in result.vehicles if p.has_tasks]
    track = sum(p.track_length for p in active)
    predicted = sum(p.predicted_length for p in active)
    wps = [len(p.waypoints) - 1 for p in active]
    summary = [
        label,
        f"{len(scenario.vehicles)}x{len(scenario.tasks)}",
        stage["paths"],
        stage["assign"],
        stage["smooth"],
        stage["total"],
        f"{sum(wps)} ({min(wps)}-{max(wps)})" if wps else "0",
        track / predicted if predicted else math.nan,
        result.flown_objective / result.predicted_objective,
        min(
            (p.flown_objective / p.predicted_objective for p in active if p.predicted_objective),
            default=math.nan,
        ),
        n_bad,
        f"{clearance:.0f}",
    ]
    f = flown(scenario, result)
    flight_row = [
        label,
        f"{len(scenario.vehicles)}x{len(scenario.tasks)}",
        f"{100 * f['within']:.1f}",
        f"{f['worst']:.0f}",
        f"{scenario.mission.acceptance_radius:g}",
        f"{f['clearance']:.0f} (>= {f['floor']:.0f})",
        f["ratio"],
        f"{stage['total']:.3g} ({statistics.median(cpu):.3g} CPU)",
    ]
    per_vehicle = [
        [
            label,
            p.vehicle.id,
            len(p.task_indices),
            len(p.waypoints) - 1,
            p.predicted_length / 1000,
            p.track_length / 1000,
            p.track_length / p.predicted_length,
            p.flown_objective / p.predicted_objective if p.predicted_objective else math.nan,
        ]
        for p in active
    ]
    return summary, per_vehicle, problems, flight_row


def random_set(seeds: range) -> list:
    """The flight row over small random missions (planner.synthetic.random_mission)."""
    within, worst, ratios, times, n_tasks, worst_clear = [], 0.0, [], [], 0, math.inf
    for seed in seeds:
        scenario = random_mission(seed)
        result = plan_scenario(scenario, seed=0)
        f = flown(scenario, result)
        n = sum(len(p.task_indices) for p in result.vehicles)
        n_tasks += n
        within.append(f["within"] * n)
        worst = max(worst, f["worst"] / scenario.mission.acceptance_radius)
        ratios.append(f["ratio"])
        times.append(result.timings_s["total"])
        worst_clear = min(worst_clear, f["clearance"] - f["floor"])
    return [
        f"random missions {seeds.start}-{seeds.stop - 1}",
        f"{len(seeds)} (1-3 x 3-7)",
        f"{100 * sum(within) / n_tasks:.1f}",
        f"{100 * worst:.0f} % of radius",
        "60-150",
        f"floor + {worst_clear:.0f}",
        f"{min(ratios):.4g} (min), {statistics.median(ratios):.4g} (median)",
        f"{statistics.median(times):.3g} (median), {max(times):.3g} (max)",
    ]


def time_cli(args: list[str], repeats: int = 3) -> tuple[float, float]:
    """Median wall and CPU (user + system) time of ``mavplan ARGS`` as a subprocess.

    ``{out}`` in ARGS becomes a fresh directory. CPU time is reported too because on a
    shared machine the wall time mostly measures the other processes.
    """
    exe = Path(sys.executable).with_name("mavplan")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "groundstation.cli"]
    times, cpu = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            out = Path(tmp) / f"out{k}"
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            done = subprocess.run(
                [*cmd, *(a.replace("{out}", str(out)) for a in args)],
                capture_output=True,
                text=True,
                timeout=CLI_TIMEOUT_S,
            )
            times.append(time.perf_counter() - t0)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
            if done.returncode != 0:
                raise SystemExit(f"mavplan {' '.join(args)} failed: {done.stderr.strip()}")
            shutil.rmtree(out, ignore_errors=True)
    return statistics.median(times), statistics.median(cpu)


def run_instances(quick: bool) -> tuple[list, list, list, list, list[str]]:
    """Plan the paper's scenario and the random instances: summary rows, per-vehicle rows,
    violations, flight rows, and the instances that could not be planned."""
    paper = load_scenario(PAPER)
    # 300 km: 2.7x the paper's task density; 490 km: the paper's density (12 tasks / 120 km^2).
    dense = random_scenario(20, 200, seed=0, size=300_000.0)
    sparse = random_scenario(20, 200, seed=0, size=490_000.0)
    rows, vehicles, problems, flights = [], [], [], []
    instances = [("paper", paper, 5), ("random-300km", dense, 1), ("random-490km", sparse, 1)]
    if not quick:
        # The 20x200 density (200 tasks / 300 km square) over 1000 tasks and 30 zones.
        huge = random_scenario(50, 1000, n_zones=30, seed=0, size=670_000.0)
        instances.append(("random-670km", huge, 1))
    failures = []
    for label, scenario, repeats in instances:
        try:
            summary, per_vehicle, bad, flight_row = run_instance(label, scenario, repeats)
        except MavplanError as exc:  # reported in the results, not hidden
            failures.append(f"- {label}: **failed**: {exc}")
            continue
        rows.append(summary)
        vehicles += per_vehicle
        problems += bad
        flights.append(flight_row)
    flights.append(random_set(range(20)))
    return rows, vehicles, problems, flights, failures


SUMMARY_HEADERS = [
    "instance",
    "size",
    "paths s",
    "assign s",
    "smooth s",
    "total s",
    "waypoints (min-max)",
    "track/predicted",
    "flown/predicted obj",
    "worst vehicle flown/pred",
    "violations",
    "wp clearance m",
]
FLIGHT_HEADERS = [
    "instance",
    "size",
    "tasks within radius %",
    "worst miss m",
    "radius m",
    "flown clearance m",
    "flown/predicted obj",
    "compute s (wall, CPU)",
]
VEHICLE_HEADERS = [
    "instance",
    "vehicle",
    "tasks",
    "waypoints",
    "predicted km",
    "track km",
    "track/pred",
    "flown/pred obj",
]


def compute_text(rows: list, cli: float, cli_cpu: float, startup: float) -> list[str]:
    """The compute part of the section: what was timed, the table, the whole command."""
    load = os.getloadavg()[0]
    return [
        "Compute times are `timings_s` of `plan_scenario` (median of 5 for the paper, 1 run "
        "for the others); the random instances are "
        "`planner.synthetic.random_scenario(20, 200, seed=0, size=...)` (12 convex zones, paper "
        "kinematics, range 1500 km) in a 300 km square "
        "(2.7x the paper's task density) and a 490 km square (the paper's density), and "
        "`random_scenario(50, 1000, n_zones=30, size=670 km)` (the 300 km density). "
        "Violations are what "
        "`planner.tracks.track.check_track` finds on every track; clearance is the smallest "
        "distance "
        "of any waypoint polyline to a raw zone (m; safety distance 3000 m).",
        "",
        table(SUMMARY_HEADERS, rows),
        "",
        f"Whole `mavplan plan missions/paper-4x12.yaml --out DIR` (subprocess, median of 3): "
        f"**{cli:.2f} s** wall, {cli_cpu:.2f} s CPU (target <= 3 s; load average {load:.1f} on "
        f"{os.cpu_count()} cores during the run); `mavplan --version` (interpreter start and "
        f"the CLI's imports) takes {startup:.2f} s. The rest: importing numpy/scipy/shapely/"
        "pyproj/pydantic (about 0.7 s), planning (`total` above), importing matplotlib and "
        "drawing plan.png (about 1 s).",
        "",
        "Targets: paper total <= 0.3 s, 20x200 total <= 10 s, flown/predicted >= 0.98, "
        "zero violations.",
    ]


def flight_text(flights: list, vehicles: list) -> list[str]:
    """The as-flown part of the section and the per-vehicle table of the paper scenario."""
    return [
        "As flown by the vehicles' guidance (`planner.tracks.flight.fly`: ArduPlane L1, "
        "period 20 s, "
        "damping 0.75, roll time constant 0.5 s; task items with param2 = acceptance radius, "
        "others WP_RADIUS 90 m). Miss = closest approach to a task; clearance = the flown "
        "path's distance to the raw zones (floor: safety distance - max_deviation); flown/"
        "predicted = the objective with the flown arrival times over the predicted objective. "
        "The random missions are `planner.synthetic.random_mission(seed)`: 20 to 250 m/s, "
        "3 to 20 deg/s, 0-3 zones.",
        "",
        table(FLIGHT_HEADERS, flights),
        "",
        "Targets: 100 % within radius, worst miss <= radius, flown/predicted >= 0.99.",
        "",
        "Per vehicle, paper scenario:",
        "",
        table(VEHICLE_HEADERS, [v for v in vehicles if v[0] == "paper"]),
    ]


def main() -> None:
    rows, vehicles, problems, flights, failures = run_instances("--quick" in sys.argv)
    cli, cli_cpu = time_cli(["plan", str(PAPER), "--out", "{out}"])
    startup, _ = time_cli(["--version"])
    body = [*compute_text(rows, cli, cli_cpu, startup), "", *flight_text(flights, vehicles)]
    if failures:
        body += ["", "Instances that could not be planned:", "", *failures]
    if problems:
        body += ["", "Violations:", "", *(f"- {p}" for p in problems[:20])]
    write_section("plan", "End-to-end plan (`mavplan plan`)", "\n".join(body))


if __name__ == "__main__":
    main()
