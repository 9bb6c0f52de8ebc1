"""Bounded work: sizes beyond the limits are refused with the limit in the message, before the
big allocations; the visibility graph of 300 zones fits well under 1 GB; long stages print
progress lines when stderr is not a terminal."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rich.console import Console

import planner.paths.path_planner
from groundstation.commands.plan import _Progress
from planner.load import MAX_TOTAL_ZONE_VERTICES, MAX_ZONE_VERTICES
from planner.synthetic import PATHS_PROBE, zone_grid
from tests._robust import TINY, assert_one_line_error, run, tiny, write_scenario

ROOT = Path(__file__).resolve().parents[1]


def _circle(n: int, r: float = 500.0, cx: float = 1500.0, cy: float = 1900.0) -> list:
    return [
        [cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n)]
        for k in range(n)
    ]


def _zones_mutation(kind: str):
    def mutate(doc: dict) -> None:
        if kind == "one huge polygon":
            doc["no_fly_zones"] = [{"id": "big", "polygon": _circle(100_000)}]
        else:  # many polygons, each within the per-zone limit
            n = MAX_TOTAL_ZONE_VERTICES // 9000 + 1
            doc["no_fly_zones"] = [
                {"id": f"z{i}", "polygon": _circle(9000, 100, 20_000 + 300 * i, 20_000)}
                for i in range(n)
            ]

    return mutate


@pytest.mark.parametrize(
    ("kind", "what"),
    [
        ("one huge polygon", f"at most {MAX_ZONE_VERTICES} items"),
        ("many big polygons", f"more than the limit of {MAX_TOTAL_ZONE_VERTICES}"),
    ],
)
def test_polygon_sizes_beyond_the_limit_are_refused(tmp_path: Path, kind: str, what: str):
    doc = tiny()
    _zones_mutation(kind)(doc)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(doc))
    assert_one_line_error(run("validate", str(path)), 1, what)


def test_graph_beyond_the_node_limit_is_refused_before_it_is_built(tmp_path, monkeypatch):
    monkeypatch.setattr(planner.paths.path_planner, "MAX_GRAPH_NODES", 10)
    built = []
    monkeypatch.setattr(planner.paths.path_planner, "_Graph", lambda obs: built.append(obs))
    out = tmp_path / "out"
    result = run("plan", str(TINY), "--out", str(out))
    assert_one_line_error(result, 1, "more than the limit of 10")
    assert not built and not out.exists()
    assert_one_line_error(run("route", str(TINY), "1", "a"), 1, "limit of 10")


def test_300_zones_fit_well_under_1_gb(tmp_path: Path) -> None:
    # Before the bound this scene peaked at 2.7 GB (3.4 GB in the issue's `plan`).
    path = tmp_path / "z300.json"
    path.write_text(json.dumps(zone_grid(300)))
    out = subprocess.run(
        [sys.executable, "-c", PATHS_PROBE, str(path)],
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["outcome"] == "planned"
    assert report["nodes"] > 7000
    assert report["mb"] < 500, report


def test_progress_lines_when_not_a_terminal() -> None:
    stream = io.StringIO()
    progress = _Progress(Console(file=stream, force_terminal=False), quiet_s=0.0, every_s=60.0)
    try:
        progress("paths")
        deadline = time.monotonic() + 30
        while "path prediction" not in stream.getvalue() and time.monotonic() < deadline:
            time.sleep(0.05)
        progress("assign")  # ends "paths" (a line, as it was reported), starts "assign"
    finally:
        progress.close()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("plan: path prediction") and lines[0].endswith(" s")
    assert lines[1].startswith("plan: paths done in")


def test_quick_stages_print_no_progress_lines(tmp_path: Path) -> None:
    result = run("plan", str(TINY), "--out", str(tmp_path / "out"))
    assert result.exit_code == 0
    assert "plan: " not in result.output  # finished before the first progress line is due


def test_many_tasks_are_refused_with_the_limit(tmp_path: Path) -> None:
    doc = tiny()
    doc["tasks"] = [{"id": f"t{i}", "position": [9000 + i, 9000], "score": 1} for i in range(5000)]
    result = run("validate", str(write_scenario(tmp_path / "s.yaml", doc)))
    assert_one_line_error(result, 1, "at most 2000 items")


def test_batched_graph_work_equals_one_pass(monkeypatch) -> None:
    # The memory bounds split work into blocks; the answers must not depend on the block size.
    import numpy as np
    from scipy.sparse.csgraph import dijkstra

    import planner.paths.visibility
    from planner.load import parse_scenario

    s = parse_scenario(zone_grid(9, 12))
    big = planner.paths.path_planner.scenario_planner(s)
    full = big.cost_matrix(s.points).lengths
    edges = planner.paths.visibility.graph_edges(big.obstacles)
    monkeypatch.setattr(planner.paths.visibility, "_GRID_CELLS", 7)
    monkeypatch.setattr(planner.paths.path_planner, "_DIJKSTRA_CELLS", 5)
    small = planner.paths.path_planner.scenario_planner(s)
    assert all(
        np.array_equal(a, b)
        for a, b in zip(planner.paths.visibility.graph_edges(small.obstacles), edges, strict=True)
    )
    np.testing.assert_array_equal(small.cost_matrix(s.points).lengths, full)
    dist, pred = planner.paths.path_planner._dijkstra_rows(small._base.csr, np.arange(20))
    d0, p0 = dijkstra(
        small._base.csr, directed=True, indices=np.arange(20), return_predecessors=True
    )
    np.testing.assert_array_equal(dist, d0)
    np.testing.assert_array_equal(pred, p0)
