"""Task assignment on large fleets: gap of each solver to the best known objective.

Seeded 20 x 200 and 50 x 1000 instances of ``benchmarks/plan.py``'s random scenario (300 km
square, 12 zones, the paper's kinematics); the cost matrix is the path predictor's, and the
assignment is measured on the paper's objective (pairwise legs: no turn model) so that every
solver sees the same matrix. Each size plain, and with time windows and capabilities added
(seeded: windows of 15-50 min opening in the first 15 min, two capability kinds).

Per instance: the objective of ``greedy``, OR-Tools routing (optional peer; prize-collecting
VRP with a disjunction penalty per task, prizes re-estimated from the arrival times of the
previous round; same matrix, same objective evaluator, same time budget), ``auto`` at 2, 5
and 10 s, and the gap of each to the best known: the best of a long reference run of ``auto``
(``--reference SECONDS``, run once, cached with its seed and settings in
``benchmarks/assign_best_known.json``) and everything this run found. Also wall time and the
peak memory of the process.

Run: ``python benchmarks/assign.py`` (about 10 minutes on 2 cores). The OR-Tools peer needs
``pip install 'mavplan[bench]'`` (or ``pip install ortools``, or a ``--target`` directory on
PYTHONPATH); without it its column is empty. ``--reference 240`` refreshes the best-known
file (minutes per instance); ``--quick`` runs the 20 x 200 instances only.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._results import table, write_section  # noqa: E402
from benchmarks.plan import random_scenario  # noqa: E402
from planner.assignment import Problem, solve  # noqa: E402
from planner.assignment.insertion import profitable  # noqa: E402
from planner.assignment.objective import objective, value_at  # noqa: E402
from planner.paths import cost_matrix  # noqa: E402

BEST_KNOWN = Path(__file__).with_name("assign_best_known.json")
AUTO_LIMITS = (2.0, 5.0, 10.0)
PEER_LIMIT_S = 10.0
INSTANCES = (  # (vehicles, tasks, scenario seed, windows and capabilities)
    (20, 200, 0, False),
    (20, 200, 1, False),
    (20, 200, 2, False),
    (20, 200, 3, True),
    (50, 1000, 0, False),
    (50, 1000, 0, True),
)
REFERENCE_SEED = 7
TICKS_PER_S = 10  # OR-Tools integer time unit: 0.1 s
VALUE_SCALE = 1000  # OR-Tools integer cost unit: 0.001 of objective
ARC_SHARE = 0.25  # arc cost: this share of the mean delay cost per second of flight


def key(n: int, m: int, seed: int, hard: bool) -> str:
    return f"{n}x{m}-seed{seed}" + ("-windows-caps" if hard else "")


def instance(n: int, m: int, seed: int, hard: bool, cache: dict) -> Problem:
    """The pairwise problem of the seeded scenario (matrices cached per scenario)."""
    if (n, m, seed) not in cache:
        sc = random_scenario(n, m, seed=seed)
        cache[(n, m, seed)] = Problem.from_scenario(sc, cost_matrix(sc).lengths)
    p = cache[(n, m, seed)]
    if not hard:
        return p
    rng = np.random.default_rng(1000 + seed)
    opens = rng.uniform(0, 900, m)
    window = np.stack([opens, opens + rng.uniform(900, 3000, m)], axis=1)
    has = rng.random((n, 2)) < 0.6
    need = np.where(rng.random(m) < 0.5, rng.integers(0, 2, m), -1)
    capable = np.where(need[None] < 0, True, has[:, np.maximum(need, 0)])
    return dataclasses.replace(p, window=window, capable=capable)


def ortools_plan(problem: Problem, seconds: float, rounds: int = 2) -> float | None:
    """OR-Tools routing as a prize-collecting VRP; the best true objective over ``rounds``
    rounds (prizes: the value at the direct arrival time, then at the previous round's
    arrival times); None when OR-Tools is not installed."""
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError:
        return None
    t_direct = problem.start_dist.min(axis=0) / problem.speed.max()
    arrival = np.maximum(t_direct, problem.window[:, 0])
    best = 0.0
    for _ in range(rounds):
        routes = _ortools_round(pywrapcp, routing_enums_pb2, problem, arrival, seconds / rounds)
        routes = profitable(problem, routes)
        best = max(best, objective(problem, routes))
        for i, r in enumerate(routes):  # re-estimate prizes from this round's arrival times
            if r:
                from planner.assignment.objective import arrival_times

                arrival[r] = arrival_times(problem, i, r)
    return best


def _ortools_round(pywrapcp, enums, problem: Problem, arrival: np.ndarray, seconds: float):
    """One OR-Tools solve: value linearised at the estimated arrival times ``arrival``:
    prize_j - slope_j t_j, the slope as a soft upper bound 0 on the arrival-time cumul (the
    cost of arriving later), the prize as the disjunction penalty (the cost of skipping)."""
    n, m = problem.n_vehicles, problem.n_tasks
    size = m + n + 1  # nodes: 0..m-1 tasks, m..m+n-1 starts, m+n the common free end
    dist = np.zeros((size, size))
    dist[:m, :m] = problem.task_dist
    dist[m : m + n, :m] = problem.start_dist
    dist[:m, m : m + n] = dist[m : m + n, m : m + n] = np.inf  # never into a start
    ticks = np.where(np.isfinite(dist), dist / problem.speed.mean() * TICKS_PER_S, 10**9)
    ticks = np.rint(ticks).astype(np.int64).tolist()
    best_vehicle = np.argmax(problem.capable, axis=0)
    value = value_at(problem, best_vehicle, np.arange(m), arrival)
    decay = problem.discount * problem.score * np.exp(-problem.discount * arrival)
    slope = decay + problem.cost_weight[best_vehicle]  # value lost per second of delay
    prize = np.maximum(value + slope * arrival, 0.0)
    manager = pywrapcp.RoutingIndexManager(size, n, [m + i for i in range(n)], [m + n] * n)
    routing = pywrapcp.RoutingModel(manager)

    def transit(a: int, b: int) -> int:
        return ticks[manager.IndexToNode(a)][manager.IndexToNode(b)]

    cb = routing.RegisterTransitCallback(transit)
    routing.AddDimension(cb, 0, 10**9, True, "time")
    # a small arc cost too, so that guided local search has arcs to penalise
    arc = float(np.mean(slope)) * VALUE_SCALE / TICKS_PER_S * ARC_SHARE

    def arc_cost(a: int, b: int) -> int:
        return int(ticks[manager.IndexToNode(a)][manager.IndexToNode(b)] * arc)

    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitCallback(arc_cost))
    time_dim = routing.GetDimensionOrDie("time")
    for j in range(m):
        idx = manager.NodeToIndex(j)
        routing.AddDisjunction([idx], int(prize[j] * VALUE_SCALE))
        coeff = max(1, round(slope[j] * VALUE_SCALE / TICKS_PER_S))
        time_dim.SetCumulVarSoftUpperBound(idx, 0, coeff)
        allowed = [i for i in range(n) if problem.capable[i, j]]
        routing.VehicleVar(idx).SetValues([-1, *allowed])
        lo, hi = problem.window[j]
        if np.isfinite(hi):
            time_dim.CumulVar(idx).SetRange(int(lo * TICKS_PER_S), int(hi * TICKS_PER_S))
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = enums.FirstSolutionStrategy.PARALLEL_CHEAPEST_INSERTION
    params.local_search_metaheuristic = enums.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(int(seconds * 1000))
    sol = routing.SolveWithParameters(params)
    routes: list[list[int]] = [[] for _ in range(n)]
    if sol is None:
        return routes
    for i in range(n):
        idx = sol.Value(routing.NextVar(routing.Start(i)))
        while not routing.IsEnd(idx):
            routes[i].append(manager.IndexToNode(idx))
            idx = sol.Value(routing.NextVar(idx))
    return routes


def gap(value: float | None, best: float) -> str:
    return "-" if value is None else f"{100.0 * (best - value) / abs(best):.2f}"


def reference(seconds: float, quick: bool) -> None:
    """Long ``auto`` runs on every instance; the best-known file keeps the best ever."""
    known = json.loads(BEST_KNOWN.read_text()) if BEST_KNOWN.exists() else {}
    cache: dict = {}
    for n, m, seed, hard in INSTANCES:
        if quick and m > 200:
            continue
        k = key(n, m, seed, hard)
        t0 = time.perf_counter()
        a = solve(
            instance(n, m, seed, hard, cache), "auto", seed=REFERENCE_SEED, time_limit_s=seconds
        )
        wall = time.perf_counter() - t0
        print(k, round(a.objective, 3), f"{wall:.0f} s", flush=True)
        if k not in known or a.objective > known[k]["objective"]:
            known[k] = {
                "objective": a.objective,
                "solver": "auto",
                "seed": REFERENCE_SEED,
                "time_limit_s": seconds,
                "wall_s": round(wall, 1),
            }
        BEST_KNOWN.write_text(json.dumps(known, indent=1, sort_keys=True) + "\n")


def main(quick: bool) -> None:
    known = json.loads(BEST_KNOWN.read_text()) if BEST_KNOWN.exists() else {}
    cache: dict = {}
    rows, gaps = [], {f"auto {t:g} s": [] for t in AUTO_LIMITS}
    beats = []
    for n, m, seed, hard in INSTANCES:
        if quick and m > 200:
            continue
        p = instance(n, m, seed, hard, cache)
        values, walls = {}, {}
        for name, run in [
            ("greedy", lambda p=p: solve(p, "greedy").objective),
            (f"OR-Tools {PEER_LIMIT_S:g} s", lambda p=p: ortools_plan(p, PEER_LIMIT_S)),
        ] + [
            (f"auto {t:g} s", lambda p=p, t=t: solve(p, "auto", time_limit_s=t).objective)
            for t in AUTO_LIMITS
        ]:
            t0 = time.perf_counter()
            values[name] = run()
            walls[name] = time.perf_counter() - t0
            print(key(n, m, seed, hard), name, values[name], f"{walls[name]:.1f} s", flush=True)
        k = key(n, m, seed, hard)
        found = [v for v in values.values() if v is not None]
        best = max([*found, known.get(k, {}).get("objective", -math.inf)])
        ub = solve(p, "greedy").bound
        for name in gaps:
            gaps[name].append(100.0 * (best - values[name]) / abs(best))
        peer = values[f"OR-Tools {PEER_LIMIT_S:g} s"]
        if peer is not None:
            beats.append(values[f"auto {PEER_LIMIT_S:g} s"] > peer)
        rows.append(
            [k, f"{best:.2f}", f"{100 * (ub - best) / best:.1f}"]
            + [f"{gap(values[s], best)} ({walls[s]:.1f} s)" for s in values]
        )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    plan_line = "" if quick else whole_plan()
    headers = ["instance", "best known", "bound gap %", *values.keys()]
    mean = ", ".join(
        f"{name}: {statistics.mean(g[:4] if not quick else g):.2f}%" for name, g in gaps.items()
    )
    body = f"""
Gap to the best known, % (wall time of the run in brackets); the best known is the best of
this run and the reference runs cached in `benchmarks/assign_best_known.json` (each with its
solver seed and time limit). "bound gap" is how far the single-task upper bound of plan.json
lies above the best known (a loose bound: the true optimum is between the two).
Pairwise objective (the paper's, no turn model); OR-Tools {_ortools_version()} with the same
matrix and evaluator, {PEER_LIMIT_S:g} s, prizes re-estimated once.

{table(headers, rows)}

Mean gap over the 20 x 200 instances: {mean}.
`auto` at {PEER_LIMIT_S:g} s beats OR-Tools at {PEER_LIMIT_S:g} s on {sum(beats)} of {len(beats)}
instances. Peak RSS of this benchmark process: {rss:.0f} MB. {plan_line}
"""
    write_section("assign", "Task assignment on large fleets (benchmarks/assign.py)", body)


WHOLE_PLAN = """
import json, resource, sys, time
sys.path.insert(0, {root!r})
from benchmarks.plan import random_scenario
from planner.pipeline import plan_scenario
sc = random_scenario(50, 1000, seed=0)
t0 = time.perf_counter()
r = plan_scenario(sc, seed=0)
wall = time.perf_counter() - t0
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({{"wall": wall, "timings": r.timings_s, "rss_mb": rss}}))
"""


def whole_plan() -> str:
    """``plan_scenario`` on the 50 x 1000 scenario (turn model, default time limit) in a
    fresh process: wall time per stage and peak RSS."""
    import subprocess

    code = WHOLE_PLAN.format(root=str(ROOT))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True
    )
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    stages = ", ".join(f"{k} {v:.1f} s" for k, v in doc["timings"].items())
    return (
        f"whole plan (plan_scenario, 50 x 1000, seed 0): {stages}; peak RSS {doc['rss_mb']:.0f} MB"
    )


def _ortools_version() -> str:
    try:
        import ortools

        return ortools.__version__
    except ImportError:
        return "(not installed)"


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=float, metavar="SECONDS")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    if args.reference:
        reference(args.reference, args.quick)
    else:
        main(args.quick)
