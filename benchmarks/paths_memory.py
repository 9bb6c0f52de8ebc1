"""Bounded path prediction: peak memory and time of the visibility graph with many zones.

Scenes: n square no-fly zones (600 m sides, on a 2 km grid), clearance 100 m, 2 vehicles and 10
or 300 tasks between the zones. Each run is a fresh subprocess (building the scenario's planner
and its cost matrix) that reports its own peak RSS (``resource.getrusage``). The same scenes run
on the code before the bound (``--before DIR``: a checkout of it, default /work/main) and on
this tree: ratios are from the same run. Beyond
``planner.paths.path_planner.MAX_GRAPH_NODES`` the planner refuses before building the graph; the
refusal's time and memory are shown too.
Run: ``python benchmarks/paths_memory.py [--before DIR]`` (about five minutes).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._results import table, write_section

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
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


def scenario(n: int, n_tasks: int = 10) -> dict:
    """``n`` square zones on a grid, tasks in the gaps (valid for clearance 100 m)."""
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


def measure(tree: Path, path: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(path)],
        env=env,
        cwd=tree,  # python -c puts the working directory first on sys.path
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    if out.returncode != 0:
        return {
            "nodes": None,
            "s": float("nan"),
            "mb": float("nan"),
            "outcome": f"failed ({out.stderr.strip().splitlines()[-1][:60]})",
        }
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--before", default="/work/main", help="checkout of the code before")
    args = parser.parse_args()
    before = Path(args.before)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for n, n_tasks in ((50, 10), (100, 10), (300, 10), (300, 300), (2000, 10)):
            path = Path(d) / f"z{n}-{n_tasks}.json"
            path.write_text(json.dumps(scenario(n, n_tasks)))
            now = measure(ROOT, path)
            # The old code needs about 30 x more memory at 2000 zones (24 GB): not run.
            old = measure(before, path) if n <= 300 else None
            rows.append(
                [
                    n,
                    n_tasks + 2,
                    now["nodes"] if now["nodes"] is not None else "-",
                    f"{old['mb']:.0f}" if old else "not run",
                    f"{now['mb']:.0f}",
                    f"{old['mb'] / now['mb']:.1f}" if old else "-",
                    f"{old['s']:.1f}" if old else "-",
                    f"{now['s']:.1f}",
                    now["outcome"],
                ]
            )
            print(rows[-1], flush=True)
    body = "\n\n".join(
        [
            __doc__.split("Run:")[0].strip(),
            table(
                [
                    "zones",
                    "points",
                    "graph nodes",
                    "peak MB before",
                    "peak MB now",
                    "memory ratio",
                    "s before",
                    "s now",
                    "outcome now",
                ],
                rows,
            ),
            "Where the memory went: the bitangent candidates were found on all N(N-1)/2 node "
            "pairs at once (for 7 200 nodes, 26 million pairs times about a dozen 8-byte "
            "arrays); they are now found and tested in row blocks of 2^19 pairs, and the "
            "points' tangency grid likewise. With many points most node-to-node distances are "
            "needed: 12 bytes per node pair (float64 distance, int32 predecessor), computed in "
            "batches of sources so scipy's int64 predecessors never exist for all of them.",
        ]
    )
    write_section("paths_memory", "Bounded path prediction (many zones)", body)


if __name__ == "__main__":
    main()
