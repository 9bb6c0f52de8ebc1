"""Turn-aware costs (issue 11): does "predicted" now say what is flown, and at what cost?

Per instance (the paper's 4x12 and seeded 20x200 scenes of ``benchmarks/plan.py``: 300 km
square = 2.7x the paper's task density, 490 km = the paper's density), ``plan_scenario`` run
twice on the same scene:

- **pairwise**: the assignment and "predicted" on shortest-path legs (what mavplan did
  before; emulated by giving ``Problem.from_scenario`` the bare length matrix);
- **turn-aware**: the default now (``planner.assignment.turn_cost``: turns at the start and at each
  task with the planned radius, run-ins, exact turn-straight-turn length on short legs).

Columns: predicted and flown objective and their ratio (target >= 0.99 flown / predicted),
per vehicle the ratio of its smoothed track length to its predicted length (min / median /
max: how well the model follows the tracks), assignment and total compute time.

Run: ``python benchmarks/turn_costs.py`` (about 2 minutes); writes its section of RESULTS.md.
"""

from __future__ import annotations

import statistics
import sys
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._results import table, write_section  # noqa: E402
from benchmarks.plan import PAPER  # noqa: E402
from planner import pipeline  # noqa: E402
from planner.assignment.objective import leg_lengths  # noqa: E402
from planner.assignment.problem import Problem  # noqa: E402
from planner.load import load_scenario  # noqa: E402
from planner.paths import cost_matrix  # noqa: E402
from planner.synthetic import random_scenario  # noqa: E402


@contextmanager
def pairwise():
    """plan_scenario on the pairwise model: the problem gets the length matrix only."""
    original = Problem.from_scenario

    def bare(scenario, matrix):
        return original(scenario, getattr(matrix, "lengths", matrix))

    with mock.patch.object(pipeline.Problem, "from_scenario", staticmethod(bare)):
        yield


def row(label: str, model: str, scenario, repeats: int) -> list:
    results = [pipeline.plan_scenario(scenario, seed=0) for _ in range(repeats)]
    r = results[-1]
    problem = Problem.from_scenario(scenario, cost_matrix(scenario))
    if model == "pairwise":
        problem = problem.pairwise()
    ratios = [
        p.track_length / float(np.sum(leg_lengths(problem, i, p.task_indices)))
        for i, p in enumerate(r.vehicles)
        if p.has_tasks
    ]
    return [
        label,
        model,
        f"{r.predicted_objective:.1f}",
        f"{r.flown_objective:.1f}",
        f"{r.flown_objective / r.predicted_objective:.4f}",
        f"{min(ratios):.3f} / {statistics.median(ratios):.4f} / {max(ratios):.3f}",
        f"{statistics.median(x.timings_s['assign'] for x in results):.2f}",
        f"{statistics.median(x.timings_s['total'] for x in results):.2f}",
    ]


def main() -> None:
    instances = [("paper 4x12", load_scenario(PAPER), 3)]
    for seed in (0, 1, 2):
        instances.append((f"20x200 300 km s{seed}", random_scenario(20, 200, seed=seed), 1))
    instances.append(("20x200 490 km s0", random_scenario(20, 200, seed=0, size=490_000.0), 1))
    rows = []
    for label, scenario, repeats in instances:
        with pairwise():
            rows.append(row(label, "pairwise", scenario, repeats))
        print(rows[-1], flush=True)
        rows.append(row(label, "turn-aware", scenario, repeats))
        print(rows[-1], flush=True)
    body = "\n".join(
        [
            "Same scenes, `plan_scenario(seed=0)`, pairwise (shortest-path legs, as before) "
            "against turn-aware costs (`planner/turn_cost.py`, the default). Track/predicted: "
            "per vehicle, its smoothed track length over its route's length in that row's "
            "model (pairwise: the shortest-path polyline; turn-aware: with the turns). Times in "
            "s (median of 3 for the paper, 1 run otherwise); the smoothing stage (the rest of "
            "`total`) is the same code in both rows.",
            "",
            table(
                [
                    "instance",
                    "costs",
                    "predicted",
                    "flown",
                    "flown/predicted",
                    "track/predicted min / median / max",
                    "assign s",
                    "total s",
                ],
                rows,
            ),
            "",
            "Targets (issue 11): flown/predicted >= 0.99 on 20x200 at high density; paper total "
            "<= 0.3 s, 20x200 <= 10 s.",
        ]
    )
    write_section("turn_costs", "Turn-aware costs (benchmarks/turn_costs.py)", body)


if __name__ == "__main__":
    main()
