"""Task assignment: optimality gap and time of the solvers on seeded random instances.

Paper size (4 vehicles x 12 tasks, 20 instances, the odd ones with capabilities
and time windows): gap to ``exact`` and time for ``pso`` (the paper's improved
PSO; the paper reports 1.44 s at this size), ``greedy`` and ``auto``. Large
sizes (20 x 200, 50 x 1000; plain and with capabilities + windows): objective
and time for ``auto``, ``pso`` and ``greedy``. Euclidean legs (the assignment
layer only sees the cost matrix). Run: ``python benchmarks/assign.py``
(about 3-5 minutes on 2 cores).
"""

from __future__ import annotations

import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._results import table, write_section
from planner.assignment.problem import random_problem
from planner.assignment.solve import solve

SMALL = 20
LARGE = ((20, 200), (50, 1000))


def timed(problem, solver: str, seed: int = 0) -> tuple[float, float]:
    t0 = time.perf_counter()
    a = solve(problem, solver, seed=seed)
    return a.objective, time.perf_counter() - t0


def gap(value: float, best: float) -> float:
    return 100.0 * (best - value) / abs(best) if best else 0.0


def main() -> None:
    solve(random_problem(np.random.default_rng(0), 2, 3), "auto")  # warm caches and imports
    rows, per = [], {s: {"gap": [], "time": []} for s in ("pso", "greedy", "lns", "auto")}
    exact_times, auto_wins = [], 0
    for k in range(SMALL):
        hard = k % 2 == 1
        p = random_problem(np.random.default_rng(1000 + k), 4, 12, windows=hard, capabilities=hard)
        best, t_exact = timed(p, "exact")
        exact_times.append(t_exact)
        values = {}
        for s in per:
            values[s], t = timed(p, s)
            per[s]["gap"].append(gap(values[s], best))
            per[s]["time"].append(t)
        auto_wins += values["auto"] >= max(values["pso"], values["greedy"]) - 1e-9
    for s, d in per.items():
        rows.append(
            [
                s,
                f"{statistics.mean(d['gap']):.3f}",
                f"{max(d['gap']):.3f}",
                f"{statistics.median(d['time']):.3f}",
                f"{max(d['time']):.3f}",
            ]
        )
    rows.append(
        ["exact", "0", "0", f"{statistics.median(exact_times):.3f}", f"{max(exact_times):.3f}"]
    )
    small = table(["solver", "mean gap %", "max gap %", "median s", "max s"], rows)

    large_rows = []
    large_wins, large_count = 0, 0
    for n, m in LARGE:
        for hard in (False, True):
            p = random_problem(np.random.default_rng(n * m), n, m, windows=hard, capabilities=hard)
            values = {}
            for s in ("greedy", "pso", "auto"):
                values[s], t = timed(p, s)
                large_rows.append(
                    [f"{n}x{m}", "yes" if hard else "no", s, f"{values[s]:.1f}", f"{t:.2f}"]
                )
                print(large_rows[-1], flush=True)
            large_count += 1
            large_wins += values["auto"] >= max(values["pso"], values["greedy"]) - 1e-9
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    large = table(["size", "caps + windows", "solver", "objective", "s"], large_rows)

    body = f"""
Seeded random instances in a 120 km square, 200 m/s, scores 70-150, discount
5e-4/s, cost weight 0.01/s; Euclidean legs. Gap = (exact - solver) / exact.
`pso` is the paper's improved PSO (Q = 40, 150 iterations, eq. (2)-(3),
argmax decoding with repair); `auto` is exact when small enough, else
construction + local search + LNS; `lns` forces that heuristic even where
`auto` would use `exact` (shown to measure the heuristic's own gap).

**4 vehicles x 12 tasks, {SMALL} instances** (half with capabilities and time windows):

{small}

`auto` >= `pso` and >= `greedy` on {auto_wins}/{SMALL} instances.

**Large instances** (one seeded instance per row):

{large}

`auto` >= `pso` and >= `greedy` on {large_wins}/{large_count} large instances.
Peak RSS of the whole run (resource.getrusage): {rss_mb:.0f} MB.
"""
    write_section("assign", "Task assignment (benchmarks/assign.py)", body)


if __name__ == "__main__":
    main()
