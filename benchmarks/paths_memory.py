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
from planner.synthetic import PATHS_PROBE, zone_grid

ROOT = Path(__file__).resolve().parents[1]


def measure(tree: Path, path: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", PATHS_PROBE, str(path)],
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
            path.write_text(json.dumps(zone_grid(n, n_tasks)))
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
