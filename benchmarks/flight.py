"""The flight model (planner.tracks.flight, ArduPlane's L1 guidance): cost and what it finds.

1. the plan-time flight check of the paper-4x12 plan: per vehicle, simulated
   seconds, control steps, wall time (median of 5) and microseconds per step,
   with the tasks passed within the acceptance radius and the worst miss;
2. the whole ``plan_scenario`` compute for paper-4x12 with its share spent in
   the flight check (target: <= 0.3 s in all);
3. the issue's two measurements: a 180-degree arc in 25-degree chords at 1.0,
   1.1, 1.5 r_min (max deviation from the arc), and a 90-degree turn at r_min
   then 0/1/2/3 km straight (miss at the task), 200 m/s, 6 deg/s.

    python benchmarks/flight.py
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from benchmarks._results import median_time, table, write_section  # noqa: E402
from planner.assignment.problem import Problem  # noqa: E402
from planner.load import load_scenario  # noqa: E402
from planner.paths import cost_matrix  # noqa: E402
from planner.pipeline import plan_scenario  # noqa: E402
from planner.tracks.flight import NAV_DT, Guidance, fly  # noqa: E402
from planner.tracks.flight_check import check_flight  # noqa: E402

SCENARIO = ROOT / "missions" / "paper-4x12.yaml"
V, RATE = 200.0, 6.0
R_MIN = V / math.radians(RATE)


def bench_check() -> str:
    scenario = load_scenario(SCENARIO)
    result = plan_scenario(scenario)
    problem = Problem.from_scenario(scenario, cost_matrix(scenario).lengths)
    rows = []
    for i, plan in enumerate(result.vehicles):
        if not plan.has_tasks:
            continue
        flight = check_flight(scenario, problem, i, plan)
        wall = median_time(lambda i=i, plan=plan: check_flight(scenario, problem, i, plan))
        steps = len(flight.path.times) - 1
        within = sum(t.within for t in flight.tasks)
        rows.append(
            [
                plan.vehicle.id,
                round(flight.duration_s),
                steps,
                round(wall * 1000, 1),
                round(wall / max(steps, 1) * 1e6, 2),
                f"{within}/{len(flight.tasks)}",
                round(max(t.miss_m for t in flight.tasks), 1),
            ]
        )
    totals = []
    checks = []
    for _ in range(5):
        r = plan_scenario(scenario)
        totals.append(r.timings_s["total"])
        checks.append(r.timings_s["fly"])
    head = ["vehicle", "sim s", "steps", "check ms", "us/step", "tasks within", "worst miss m"]
    return (
        f"Flight check of the paper-4x12 plan (step {NAV_DT} s):\n\n"
        + table(head, rows)
        + f"\n\nplan_scenario paper-4x12: median {statistics.median(totals):.3f} s in all, "
        f"of which the flight check {statistics.median(checks):.3f} s (target <= 0.3 s).\n"
    )


def _arc(radius: float, step_deg: float, total_deg: float) -> np.ndarray:
    """Chords of a right turn from the origin heading north, ending exactly at total_deg."""
    angles = np.radians(np.arange(step_deg, total_deg + 1e-9, step_deg))
    if not math.isclose(math.degrees(angles[-1]), total_deg):
        angles = np.append(angles, math.radians(total_deg))
    return np.column_stack([radius - radius * np.cos(angles), radius * np.sin(angles)])


def bench_issue_cases() -> str:
    rows = []
    for f in (1.0, 1.1, 1.5):
        r = f * R_MIN
        pts = np.vstack([_arc(r, 25.0, 180.0), [[2 * r, -30000.0]]])
        path = fly(pts, (0.0, 0.0), 0.0, V, RATE, Guidance(), acceptance=100.0)
        on_arc = path.positions[:, 1] > 0.0
        off = np.abs(np.hypot(path.positions[:, 0] - r, path.positions[:, 1]) - r)
        rows.append([f"180 deg arc at {f:g} r_min", round(float(off[on_arc].max()), 1)])
    for straight in (0.0, 1000.0, 2000.0, 3000.0):
        turn = _arc(R_MIN, 25.0, 90.0)
        task = turn[-1] + np.array([straight, 0.0])
        route = turn[:-1] if straight == 0 else turn
        pts = np.vstack([route, [task], [task + np.array([30000.0, 0.0])]])
        path = fly(pts, (0.0, 0.0), 0.0, V, RATE, Guidance(), acceptance=100.0)
        rows.append(
            [f"90 deg at r_min, {straight / 1000:g} km straight", round(path.miss_m[len(route)], 1)]
        )
    return (
        "The issue's cases (200 m/s, 6 deg/s, default NAVL1_PERIOD/DAMPING; the issue's "
        "own 30-line simulation gave 350/257/125 m and 328/167/23/7 m):\n\n"
        + table(["case", "deviation / miss m"], rows)
        + "\n"
    )


def main() -> None:
    t0 = time.perf_counter()
    body = bench_check() + "\n" + bench_issue_cases()
    body += f"\n(benchmark wall time {time.perf_counter() - t0:.1f} s)\n"
    write_section("flight", "Flight model (ArduPlane L1 guidance)", body)


if __name__ == "__main__":
    main()
