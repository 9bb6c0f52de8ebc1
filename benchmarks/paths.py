"""Path prediction benchmark: mavplan vs extremitypathfinder and pyvisgraph on the same scenes.

Scenes: the paper scenario (missions/paper-4x12.yaml); 20 random zones with 1000 random pairs;
30 zones with 220 points (20 vehicles + 200 tasks); 60 zones with 1050 points (50 + 1000). Random
zones are star-shaped polygons (convex and concave) in a 120 km square, pairwise disjoint so both
third-party solvers accept them. The comparison runs on raw zones (clearance 0), where every
solver computes the exact Euclidean shortest path, so lengths must agree; mavplan's clearance
timings are reported too. The third-party solvers answer one query at a time, so for the big
scenes they run on a seeded sample of pairs and their matrix time is per-query x pairs.

Run: ``python benchmarks/paths.py`` (seeded; a couple of minutes on 2 cores).
"""

from __future__ import annotations

import itertools
import math
import statistics
import sys
import time
import types
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._results import median_time, table, write_section
from planner.load import load_scenario
from planner.paths import PathPlanner, scenario_planner

# pyvisgraph imports tqdm only for its progress bar; it is not a dependency of ours.
sys.modules.setdefault("tqdm", types.SimpleNamespace(tqdm=lambda it, **_: it))
import pyvisgraph  # noqa: E402
from extremitypathfinder import PolygonEnvironment  # noqa: E402

SIZE = 120_000.0
ROOT = Path(__file__).resolve().parents[1]


def random_zones(rng: np.random.Generator, n: int) -> list[list[tuple[float, float]]]:
    """``n`` disjoint star-shaped zones (40 % concave), smaller when there are more."""
    zones: list[list[tuple[float, float]]] = []
    polys: list[Polygon] = []
    shrink = math.sqrt(20 / n)
    while len(zones) < n:
        centre = rng.uniform(0, SIZE, 2)
        k = int(rng.integers(3, 9))
        angle = np.sort(rng.uniform(0, 2 * np.pi, k))
        radius = rng.uniform(2500, 8000) * shrink
        radius = radius * (rng.uniform(0.4, 1.0, k) if rng.random() < 0.4 else 1.0)
        pts = centre + np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
        poly = Polygon(pts)
        if poly.is_valid and all(poly.distance(q) > 500 for q in polys):
            zones.append([(float(x), float(y)) for x, y in pts])
            polys.append(poly)
    return zones


def random_points(rng, zones, m: int, clearance: float) -> list[tuple[float, float]]:
    """``m`` points farther than ``clearance`` (+1 m) from every zone."""
    raw = shapely.union_all([Polygon(z) for z in zones])
    out: list[tuple[float, float]] = []
    while len(out) < m:
        cand = rng.uniform(0, SIZE, (m, 2))
        far = shapely.distance(raw, shapely.points(cand)) > clearance + 1.0
        out += [(float(x), float(y)) for x, y in cand[far]]
    return out[:m]


class Extremity:
    """extremitypathfinder: zones as holes in a boundary box."""

    name = "extremitypathfinder"

    def __init__(self, zones) -> None:
        self.env = PolygonEnvironment()
        holes = [
            np.asarray(shapely.orient_polygons(Polygon(z), exterior_cw=True).exterior.coords)[:-1]
            for z in zones
        ]
        lo, hi = -0.5 * SIZE, 1.5 * SIZE
        self.env.store([(lo, lo), (hi, lo), (hi, hi), (lo, hi)], holes, validate=False)

    def path(self, a, b) -> list[tuple[float, float]]:
        path, _ = self.env.find_shortest_path(a, b)
        return [tuple(p) for p in path]


class VisGraph:
    """pyvisgraph: full visibility graph, Dijkstra per query."""

    name = "pyvisgraph"

    def __init__(self, zones) -> None:
        self.graph = pyvisgraph.VisGraph()
        polys = [[pyvisgraph.Point(x, y) for x, y in z] for z in zones]
        self.graph.build(polys, workers=1, status=False)

    def path(self, a, b) -> list[tuple[float, float]]:
        path = self.graph.shortest_path(pyvisgraph.Point(*a), pyvisgraph.Point(*b))
        return [(p.x, p.y) for p in path]


def polyline_length(path) -> float:
    return float(sum(math.hypot(q[0] - p[0], q[1] - p[1]) for p, q in itertools.pairwise(path)))


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def query_times(fn, pairs) -> tuple[list, list[float]]:
    out, times = [], []
    for a, b in pairs:
        value, dt = timed(lambda a=a, b=b: fn(a, b))
        out.append(value)
        times.append(dt)
    return out, times


def _ours_row(name, zones, points, pairs, repeats) -> tuple[list, PathPlanner, float]:
    """mavplan's row (raw zones), its built planner and its median query time (s)."""

    def build():
        return PathPlanner(zones).prepare()  # node-to-node Dijkstra belongs to the graph build

    planner = build()
    t_build = median_time(build, repeats)
    t_matrix = median_time(lambda: planner.cost_matrix(points), repeats)
    _, q = query_times(lambda a, b: planner.route(a, b).length, pairs)
    row = [
        name,
        "mavplan (d=0)",
        len(planner.obstacles.nodes),
        t_build * 1e3,
        statistics.median(q) * 1e3,
        t_matrix * 1e3,
        (t_build + t_matrix) * 1e3,
        "all",
    ]
    return row, planner, statistics.median(q)


def _peer_row(name, solver, zones, sample, ref, n_pairs, core) -> tuple[list, tuple, float]:
    """A third-party solver's row on ``sample``, its agreement with mavplan's lengths
    ``ref`` (worst relative difference, valid paths shorter, invalid paths, paths) and its
    median query time (s)."""
    other, t_b = timed(lambda: solver(zones))
    paths, q = query_times(other.path, sample)
    # A path through a zone interior is invalid (shorter than the true shortest path).
    invalid = [len(p) < 2 or shapely.LineString(p).intersects(core) for p in paths]
    diff = [
        (polyline_length(p) - y) / y
        for p, y, bad in zip(paths, ref, invalid, strict=True)
        if not bad
    ]
    # A valid path shorter than mavplan's would prove mavplan wrong: count them.
    shorter = sum(d < -1e-9 for d in diff)
    worst = max(map(abs, diff)) if diff else math.nan
    q_med = statistics.median(q)
    row = [
        name,
        solver.name,
        "",
        t_b * 1e3,
        q_med * 1e3,
        q_med * n_pairs * 1e3,
        (t_b + q_med * n_pairs) * 1e3,
        f"{len(sample)} sampled",
    ]
    return row, (worst, shorter, sum(invalid), len(paths)), q_med


def _clearance_row(name, zones, points, clearance, repeats) -> list:
    """mavplan's row with the zones grown by ``clearance`` (build and full matrix)."""
    keep = PathPlanner(zones, clearance, keep_free=points)
    t_cb = median_time(lambda: PathPlanner(zones, clearance, keep_free=points).prepare(), repeats)
    t_cm = median_time(lambda: keep.cost_matrix(points), repeats)
    return [
        name,
        f"mavplan (d={clearance:g} m)",
        len(keep.obstacles.nodes),
        t_cb * 1e3,
        "",
        t_cm * 1e3,
        (t_cb + t_cm) * 1e3,
        "all",
    ]


def scene_rows(name, zones, points, pairs, n_sample, clearance, rng, repeats):
    """Rows of the comparison table for one scene, the agreement of each other solver with
    mavplan, and each solver's median query time."""
    n_pairs = len(points) * (len(points) - 1) // 2
    row, planner, q_ours = _ours_row(name, zones, points, pairs, repeats)
    rows = [row]
    costs = planner.cost_matrix(points)
    sample = [pairs[k] for k in rng.permutation(len(pairs))[:n_sample]]
    idx = {p: k for k, p in enumerate(points)}
    core = shapely.union_all([Polygon(z) for z in zones]).buffer(-1e-3, join_style="mitre")
    diffs: dict[str, tuple] = {}
    per_query = {"mavplan (d=0)": q_ours}
    for solver in (Extremity, VisGraph):
        sample_s = sample
        if solver is VisGraph and len(zones) > 40:
            sample_s = sample[: max(20, n_sample // 3)]  # pure Python: keep it bounded
        ref = [costs.lengths[idx[a], idx[b]] for a, b in sample_s]
        row, diffs[solver.name], per_query[solver.name] = _peer_row(
            name, solver, zones, sample_s, ref, n_pairs, core
        )
        rows.append(row)
    if clearance > 0:
        rows.append(_clearance_row(name, zones, points, clearance, repeats))
    return rows, diffs, per_query


def paper_section(repeats: int) -> tuple[list, dict, dict, str]:
    scenario = load_scenario(ROOT / "missions" / "paper-4x12.yaml")
    zones = [z.polygon for z in scenario.zones]
    pts = list(scenario.points)
    pairs = [(pts[i], pts[j]) for i in range(len(pts)) for j in range(i + 1, len(pts))]
    rows, diffs, per_query = scene_rows(
        "paper 4x12", zones, pts, pairs, len(pairs), 0.0, np.random.default_rng(1), repeats
    )
    planner = scenario_planner(scenario)
    t_total = median_time(
        lambda: scenario_planner(scenario).cost_matrix(scenario.points), repeats * 3
    )
    t_matrix = median_time(lambda: planner.cost_matrix(scenario.points), repeats * 3)
    t_build = median_time(lambda: scenario_planner(scenario).prepare(), repeats * 3)
    rows.append(
        [
            "paper 4x12",
            "mavplan (d=3000 m)",
            len(planner.obstacles.nodes),
            t_build * 1e3,
            "",
            t_matrix * 1e3,
            t_total * 1e3,
            "all",
        ]
    )
    # Circumscription excess: default 15 deg steps against near-exact 1 deg steps.
    fine = PathPlanner(zones, scenario.safety_distance, max_step_deg=1.0, keep_free=pts)
    coarse = planner.cost_matrix(pts).lengths
    exact = fine.cost_matrix(pts).lengths
    off = ~np.eye(len(pts), dtype=bool)
    excess = (coarse[off] - exact[off]) / exact[off]
    note = (
        f"Clearance approximation (paper scene, d = 3000 m): the 15 deg circumscribed arcs make "
        f"routes longer than with 1 deg steps (~ the exact buffered path) by "
        f"{excess.mean() * 100:.3f} % on average, {excess.max() * 100:.3f} % at most "
        f"(bound on the arc parts: tan(s/2)/(s/2) - 1 = 0.57 %)."
    )
    return rows, diffs, per_query, note


def lambda_section(zones, pairs) -> str:
    planner = PathPlanner(zones)
    rows = []
    pairs = [(a, b) for a, b in pairs if planner.search(a, b, 1.0)[1] > 0]  # detours only
    base = [planner.search(a, b, 1.0) for a, b in pairs]
    for lam in (1.0, 1.2, 1.5, 2.0, 3.0):
        out, t = timed(lambda lam=lam: [planner.search(a, b, lam) for a, b in pairs])
        ratio = [r.length / b[0].length for (r, _), b in zip(out, base, strict=True) if b[0].length]
        rows.append(
            [
                lam,
                statistics.mean(e for _, e in out),
                max(ratio),
                statistics.mean(ratio),
                t / len(pairs) * 1e3,
            ]
        )
    return table(
        ["lambda", "mean expansions", "max length ratio", "mean length ratio", "ms/query"], rows
    )


def measure(repeats: int = 5) -> tuple[list, dict, dict, str, str]:
    """Every scene: table rows, agreement per scene and solver, per-query times per scene,
    the clearance note and the weighted-A* table."""
    all_rows, all_diffs, speedups = [], {}, {}

    def add(name, scene):
        rows, all_diffs[name], speedups[name] = scene
        all_rows.extend(rows)

    rows, diffs, per_query, note = paper_section(repeats)
    add("paper 4x12", (rows, diffs, per_query))
    rng = np.random.default_rng(20260)
    zones20 = random_zones(rng, 20)
    pts20 = random_points(rng, zones20, 2000, 1000.0)
    pairs20 = list(zip(pts20[0::2], pts20[1::2], strict=True))
    name = "20 zones, 1000 pairs"
    add(name, scene_rows(name, zones20, pts20, pairs20, 300, 1000.0, rng, 3))
    for n_zones, n_vehicles, n_tasks, n_sample in ((30, 20, 200, 200), (60, 50, 1000, 90)):
        zones = random_zones(rng, n_zones)
        pts = random_points(rng, zones, n_vehicles + n_tasks, 1000.0)
        pairs = [(pts[i], pts[j]) for i, j in zip(*np.triu_indices(len(pts), 1), strict=True)]
        sample = [pairs[k] for k in rng.permutation(len(pairs))[:2000]]
        name = f"{n_zones} zones, {len(pts)} points"
        repeats_here = 3 if n_zones < 60 else 2
        add(name, scene_rows(name, zones, pts, sample, n_sample, 1000.0, rng, repeats_here))
    return all_rows, all_diffs, speedups, note, lambda_section(zones20, pairs20[:300])


HEADERS = [
    "scene",
    "solver",
    "graph nodes",
    "build ms",
    "query ms (median)",
    "full matrix ms",
    "build + matrix ms",
    "pairs run",
]


def agreement_tables(all_diffs: dict, speedups: dict) -> tuple[str, str]:
    """The length-agreement table and the per-query speed-up table."""
    diff_rows = [
        [scene, name, f"{worst:.2e}", shorter, f"{bad} of {total}"]
        for scene, d in all_diffs.items()
        for name, (worst, shorter, bad, total) in d.items()
    ]
    speed_rows = [
        [scene, q["extremitypathfinder"] / q["mavplan (d=0)"], q["pyvisgraph"] / q["mavplan (d=0)"]]
        for scene, q in speedups.items()
    ]
    diff_headers = [
        "scene",
        "solver",
        "max |diff| / length (valid paths)",
        "valid paths shorter than mavplan's",
        "paths through a zone",
    ]
    return (
        table(diff_headers, diff_rows),
        table(["scene", "vs extremitypathfinder", "vs pyvisgraph"], speed_rows),
    )


def main() -> None:
    t_start = time.perf_counter()
    all_rows, all_diffs, speedups, note, lam_table = measure()
    diff_table, speed_table = agreement_tables(all_diffs, speedups)
    body = "\n\n".join(
        [
            __doc__.split("Run:")[0].strip(),
            "Times are medians. mavplan's build includes merging/growing the zones, the "
            "visibility graph and the node-to-node Dijkstra; its query is one A* "
            "(`PathPlanner.route`, lambda = 1) including the query points' visibility; its full "
            "matrix is `PathPlanner.cost_matrix` on the built graph (all P(P-1)/2 pairs and the "
            "polylines). For the other solvers, full matrix = median query x P(P-1)/2.",
            table(HEADERS, all_rows),
            "Length agreement with mavplan (raw zones, same pairs). A third-party path that "
            "crosses a zone interior (deeper than 1 mm) is counted as invalid and left out of "
            "the difference; mavplan's own paths are checked by the test suite.",
            diff_table,
            "Per-query speed-up of mavplan's A* (median query time ratio):",
            speed_table,
            note,
            "Weighted A* (paper eq. (1), f = g + lambda h) on the 20-zone scene, the pairs among "
            "the first 300 that need a detour. lambda > 1 is meant to expand fewer vertices; "
            "the route is never more than lambda times the shortest. With the improved A*'s "
            "visibility graph the exact search already expands few vertices, so the saving is "
            "small and the cost is longer routes: lambda = 1 is the default.",
            lam_table,
            f"Whole script: {time.perf_counter() - t_start:.0f} s.",
        ]
    )
    write_section("paths", "Path prediction (visibility graph, A*, cost matrix)", body)


if __name__ == "__main__":
    main()
