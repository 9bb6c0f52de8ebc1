"""Path prediction (paper section 2): shortest safe routes and the full cost matrix.

:class:`PathPlanner` grows the no-fly zones by the clearance (:mod:`planner.paths.obstacles`),
builds one visibility graph over the convex vertices (:mod:`planner.paths.visibility`) and answers

* :meth:`PathPlanner.route`: one query, by the paper's A* (eq. (1), :mod:`planner.paths.astar`);
* :meth:`PathPlanner.cost_matrix`: every point to every point at once. Dijkstra (scipy, all
  sources in one call) gives node-to-node distances D from the nodes the points see (from every
  node once most are needed, or after :meth:`PathPlanner.prepare`); each point sees a few
  nodes (vectorised visibility), and

      d(a, b) = |ab|                                       if b is visible from a,
              = min over u in vis(a), v in vis(b) of |au| + D[u, v] + |vb|   otherwise,

  evaluated as two array min-plus products. The first product and Dijkstra's predecessors are
  kept, so :meth:`CostMatrix.route` recovers any pair's arg-mins and polyline on demand.

Unreachable pairs (a point enclosed by zones, or inside one, or closer than the clearance to
one) are ``math.inf`` in the matrix and raise :class:`planner.errors.UnreachableError` from
``route``; a length is never a guess.

Semantics at the edge cases: a route may touch a zone (run along an edge, graze a vertex, start
on the boundary) but never enter its interior; with clearance 0 the zero-width gap where two
zones touch at a point can be grazed, with any clearance > 0 it is closed like every passage
narrower than 2 x clearance. Points closer than the clearance to a raw zone (beyond a 1e-9
relative tolerance) are unreachable: grow a planner with a smaller clearance to route them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from planner.errors import PlanningError, UnreachableError
from planner.paths.astar import astar
from planner.paths.obstacles import DEFAULT_MAX_STEP_DEG, Obstacles, grow
from planner.paths.route import Route
from planner.paths.visibility import graph_edges, point_visibility, query_visibility

if TYPE_CHECKING:
    from planner.scenario import Scenario

FREE, NEAR, INSIDE = 0, 1, 2  # point status against the obstacles

#: Most visibility-graph nodes (convex vertices of the grown zones) planned. Time grows with
#: the square of the count and the node-to-node distances take up to 12 bytes per node pair:
#: 8 000 nodes (about 300 zones with a clearance) plan in about 20 s and at most 0.8 GB for
#: those distances on a small machine (benchmarks/RESULTS.md, "Bounded work").
MAX_GRAPH_NODES = 8_000


def check_graph_size(n_nodes: int, n_zones: int) -> None:
    """Refuse, before any allocation that grows with its square, a graph beyond the limit."""
    if n_nodes > MAX_GRAPH_NODES:
        raise PlanningError(
            f"the {n_zones} no-fly zones grown by the clearance have {n_nodes} convex vertices, "
            f"more than the limit of {MAX_GRAPH_NODES} (time and memory grow with its square): "
            "merge or simplify zones, or plan parts of the area separately"
        )


_DIJKSTRA_CELLS = 1 << 22  # (source, node) cells per Dijkstra call: bounds scipy's int64 pred


def _dijkstra_rows(csr: csr_matrix, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shortest distances and int32 predecessors from ``sources``, in batches of sources.

    scipy returns predecessors as int64 (and distances) for the whole call; batching keeps that
    temporary small, so the peak is the float64 + int32 result itself (12 bytes per cell).
    """
    n = csr.shape[0]
    dist = np.empty((len(sources), n))
    pred = np.empty((len(sources), n), dtype=np.int32)
    batch = max(1, _DIJKSTRA_CELLS // max(n, 1))
    for b0 in range(0, len(sources), batch):
        d, p = dijkstra(
            csr, directed=True, indices=sources[b0 : b0 + batch], return_predecessors=True
        )
        dist[b0 : b0 + batch] = d
        pred[b0 : b0 + batch] = p
    return dist, pred


class _Graph:
    """The visibility graph of one set of obstacles, with lazily computed all-pairs distances."""

    def __init__(self, obs: Obstacles) -> None:
        self.obs = obs
        n = len(obs.nodes)
        i, j, w = graph_edges(obs)
        rows = np.concatenate([i, j])
        cols = np.concatenate([j, i])
        # Coincident nodes (pinch points) are joined by zero-length edges; csgraph drops explicit
        # zeros, so give them a negligible positive weight. Lengths are summed from coordinates.
        weights = np.maximum(np.concatenate([w, w]), 1e-300)
        # CSR with sorted column indices, built directly (no COO round trip; no duplicates).
        # It holds both directions of every edge, so Dijkstra runs it as a directed graph: the
        # same relaxations as csgraph's undirected mode, without its transpose.
        order = np.lexsort((cols, rows))
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
        self.csr = csr_matrix((weights[order], cols[order], indptr), shape=(n, n))
        self.csr.has_sorted_indices = True
        self.n_edges = len(i)
        self._rows: tuple | None = None  # (sources key, dist, pred, row) of the last rows()

    @cached_property
    def boundary(self) -> shapely.Geometry:
        boundary = shapely.boundary(self.obs.geometry)
        shapely.prepare(boundary)
        return boundary

    @cached_property
    def all_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Node-to-node shortest distances and Dijkstra predecessors (N x N)."""
        n = len(self.obs.nodes)
        if not n:
            return np.zeros((0, 0)), np.zeros((0, 0), dtype=np.int32)
        return _dijkstra_rows(self.csr, np.arange(n))

    def rows(self, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shortest distances and predecessors from the nodes ``sources`` (sorted, unique).

        Returns ``(dist, pred, row)``: ``row[v]`` is node v's row in ``dist`` / ``pred`` (-1
        if v is not a source). Uses :attr:`all_pairs` if it is computed, else runs Dijkstra
        from the sources only (each source's row is the same either way).
        """
        n = len(self.obs.nodes)
        if "all_pairs" in self.__dict__ or 2 * len(sources) > n:
            dist, pred = self.all_pairs  # most of it is needed anyway: compute it all, once
            return dist, pred, np.arange(n)
        key = sources.tobytes()
        if self._rows is None or self._rows[0] != key:  # cache the last subset
            row = np.full(n, -1, dtype=np.int64)
            row[sources] = np.arange(len(sources))
            dist, pred = _dijkstra_rows(self.csr, sources)
            self._rows = (key, dist, pred, row)
        return self._rows[1:]

    @cached_property
    def adjacency(self) -> tuple[list[int], list[int], list[float]]:
        """The CSR arrays as Python lists: A* reads them one element at a time."""
        return self.csr.indptr.tolist(), self.csr.indices.tolist(), self.csr.data.tolist()

    @cached_property
    def empty(self) -> bool:
        return bool(self.obs.geometry.is_empty)

    def classify(self, points: np.ndarray) -> np.ndarray:
        """FREE, NEAR (within tolerance of an obstacle boundary) or INSIDE, per point."""
        geometry = self.obs.geometry
        status = np.zeros(len(points), dtype=np.int8)
        if self.empty or not len(points):
            return status
        pts = shapely.points(points)
        tol = 10 * self.obs.tol
        if len(points) <= 16 and not np.count_nonzero(shapely.dwithin(geometry, pts, tol)):
            return status  # the usual query: both points clear of the obstacles (one GEOS call)
        near = shapely.distance(self.boundary, pts) <= tol
        inside = shapely.contains_xy(geometry, points[:, 0], points[:, 1])
        status[inside] = INSIDE
        status[near] = NEAR
        return status


class PathPlanner:
    """Shortest routes that keep ``clearance`` from every zone (see the module docstring).

    ``zones`` are raw polygons in local metres. Passages narrower than 2 x clearance are closed.
    With ``clearance == 0`` routes are exact Euclidean shortest paths around the raw zones (they
    may graze vertices and run along edges, never cross an interior). Arcs around zone corners
    are circumscribed by polygons with steps of at most ``max_step_deg`` degrees, so routes
    keep at least ``clearance`` everywhere and are at most 0.57 % longer on the arc parts (15 deg).

    ``keep_free``: points that will be queried (tasks, vehicle starts). Any of them lying in a
    circumscribed cap (at least the clearance from the raw zone, yet inside the polygon) gets a
    tangent of its own at construction, so every route between them is exact for the same
    obstacles; other query points in a cap trigger a cached rebuild for that query.
    """

    def __init__(
        self,
        zones: Sequence[Sequence[tuple[float, float]]],
        clearance: float = 0.0,
        *,
        max_step_deg: float = DEFAULT_MAX_STEP_DEG,
        keep_free: Sequence[tuple[float, float]] = (),
    ) -> None:
        self.zones = [tuple((float(x), float(y)) for x, y in z) for z in zones]
        self.clearance = float(clearance)
        self.max_step_deg = float(max_step_deg)
        self._keep_free = np.asarray(keep_free, dtype=float).reshape(-1, 2)
        self._base = self._build(self._keep_free)
        self._refined: dict[bytes, _Graph] = {}

    def _build(self, keep_free: np.ndarray) -> _Graph:
        obs = grow(self.zones, self.clearance, self.max_step_deg, keep_free=keep_free)
        check_graph_size(len(obs.nodes), len(self.zones))
        return _Graph(obs)

    @property
    def obstacles(self) -> Obstacles:
        """The merged, grown zones the routes avoid."""
        return self._base.obs

    def prepare(self) -> PathPlanner:
        """Compute the node-to-node shortest distances now (else the first cost matrix does)."""
        self._base.all_pairs  # noqa: B018 (cached property, evaluated for its side effect)
        return self

    def _graph_for(self, points: np.ndarray) -> tuple[_Graph, np.ndarray]:
        """The graph to use for these query points, and their status.

        A point at least ``clearance`` from every raw zone may still lie in the small cap
        between a circumscribed vertex and the true arc; then the obstacles are rebuilt with a
        tangent through it (cached), so its lengths stay exact.
        """
        graph = self._base
        status = graph.classify(points)
        if not np.count_nonzero(status):
            return graph, status
        inside = status == INSIDE
        if self.clearance > 0 and inside.any():
            obs = graph.obs
            raw_dist = shapely.distance(obs.raw, shapely.points(points[inside]))
            caps = points[inside][raw_dist >= self.clearance - 10 * obs.tol]
            if len(caps):
                key = np.ascontiguousarray(np.unique(caps, axis=0)).tobytes()
                if key not in self._refined:
                    if len(self._refined) >= 16:  # bounded cache: drop the oldest
                        self._refined.pop(next(iter(self._refined)))
                    self._refined[key] = self._build(np.vstack([self._keep_free, caps]))
                graph = self._refined[key]
                status = graph.classify(points)
        return graph, status

    def _inside_message(self, point: np.ndarray) -> str:
        where = f"({point[0]:.1f}, {point[1]:.1f})"
        if self.clearance > 0:
            return f"point {where} is closer than {self.clearance:g} m to a no-fly zone"
        return f"point {where} lies inside a no-fly zone"

    def route(self, a: tuple[float, float], b: tuple[float, float], lam: float = 1.0) -> Route:
        """Shortest safe route from ``a`` to ``b`` by A* with weight ``lam`` on h (eq. (1)).

        ``lam == 1`` is exact; ``lam > 1`` expands fewer vertices and returns a route at most
        ``lam`` times longer than the shortest. Raises UnreachableError when there is none.
        """
        return self.search(a, b, lam)[0]

    def search(
        self, a: tuple[float, float], b: tuple[float, float], lam: float = 1.0
    ) -> tuple[Route, int]:
        """:meth:`route` and the number of vertices A* expanded (0 for a straight segment)."""
        pts = np.array([a, b], dtype=float)
        graph, status = self._graph_for(pts)
        exact = None
        if np.count_nonzero(status):
            inside = np.flatnonzero(status == INSIDE)
            if len(inside):
                raise UnreachableError(self._inside_message(pts[inside[0]]))
            exact = status == NEAR
        (ax, ay), (bx, by) = pts.tolist()
        if ax == bx and ay == by:
            return Route(pts.copy(), 0.0), 0
        obs = graph.obs
        seen, direct = query_visibility(obs, pts, exact)
        if direct:
            return Route(pts.copy(), float(np.hypot(*(pts[1] - pts[0])))), 0
        start, goal = seen
        found = astar(*graph.adjacency, obs.node_xy, start, goal, pts[1], lam)
        if found is None:
            raise UnreachableError(
                f"no route from ({a[0]:.1f}, {a[1]:.1f}) to ({b[0]:.1f}, {b[1]:.1f}) keeps "
                f"{self.clearance:g} m from the no-fly zones (one end is enclosed)"
            )
        nodes, _, expansions = found
        poly = np.vstack([pts[:1], obs.node_xy[nodes], pts[1:]])
        return Route(poly, _polyline_length(poly)), expansions

    def cost_matrix(self, points: Sequence[tuple[float, float]]) -> CostMatrix:
        """Shortest safe route lengths between every pair of ``points`` (inf if unreachable)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        graph, status = self._graph_for(pts)
        return _cost_matrix(graph, pts, status)


def _polyline_length(poly: np.ndarray) -> float:
    return float(np.hypot(*np.diff(poly, axis=0).T).sum())


@dataclass(frozen=True, eq=False)
class CostMatrix:
    """Route lengths between every pair of points; ``route(i, j)`` gives the polyline.

    ``lengths[i, j]`` is math.inf where no safe route exists and 0 on the diagonal; the matrix is
    symmetric.
    """

    lengths: np.ndarray
    points: np.ndarray = field(repr=False)
    _direct: np.ndarray = field(repr=False)  # (P, P) bool: straight segment
    _flip: np.ndarray = field(repr=False)  # (P, P) bool: (i, j) is stored as the reverse of (j, i)
    _m1: np.ndarray = field(repr=False)  # (P, N) shortest distance from point a to node v
    _vis: tuple = field(repr=False)  # CSR (bounds, node, distance) of the nodes each point sees
    _dist: np.ndarray = field(repr=False)  # (R, N) distances from the nodes the points see
    _pred: np.ndarray = field(repr=False)  # (R, N) Dijkstra predecessors from those nodes
    _row: np.ndarray = field(repr=False)  # (N,) row of each node in _dist / _pred (-1: none)
    _node_xy: np.ndarray = field(repr=False)

    def route(self, i: int, j: int) -> Route:
        """The route behind ``lengths[i, j]``; raises UnreachableError if it is inf."""
        length = float(self.lengths[i, j])
        if not math.isfinite(length):
            raise UnreachableError(f"no safe route between points {i} and {j}")
        if i == j:
            return Route(np.array([self.points[i], self.points[i]]), 0.0)
        if self._flip[i, j]:
            return self.route(j, i).reversed()
        if self._direct[i, j]:
            return Route(np.array([self.points[i], self.points[j]]), length)
        # Recover the arg-mins of the two min-plus products for this pair only.
        bounds, node, dist = self._vis
        vj, dj = node[bounds[j] : bounds[j + 1]], dist[bounds[j] : bounds[j + 1]]
        v = int(vj[np.argmin(self._m1[i, vj] + dj)])
        ui, di = node[bounds[i] : bounds[i + 1]], dist[bounds[i] : bounds[i + 1]]
        u = int(ui[np.argmin(di + self._dist[self._row[ui], v])])
        pred = self._pred[self._row[u]]
        chain = [v]
        while chain[-1] != u:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
        poly = np.vstack([self.points[i : i + 1], self._node_xy[chain], self.points[j : j + 1]])
        return Route(poly, length)

    @property
    def direct(self) -> np.ndarray:
        """(P, P) bool: the route is one straight segment."""
        return self._direct

    def end_directions(self) -> tuple[np.ndarray, np.ndarray]:
        """Headings (rad, atan2(dy, dx)) of the first and of the last segment of every
        ``route(i, j)``: ``(dep, arr)``, each (P, P); NaN on the diagonal and where no route
        exists. The same arg-mins as :meth:`route`, for all pairs at once."""
        p = len(self.points)
        bounds, node, dist = self._vis
        first = np.broadcast_to(self.points[None, :, :], (p, p, 2)).copy()  # direct: b itself
        last = np.broadcast_to(self.points[:, None, :], (p, p, 2)).copy()  # direct: a itself
        routed = np.isfinite(self.lengths) & ~self._direct & ~self._flip
        np.fill_diagonal(routed, False)
        if routed.any():
            v_of = np.zeros((p, p), dtype=np.intp)
            for j in np.flatnonzero(routed.any(axis=0)).tolist():
                vj, dj = node[bounds[j] : bounds[j + 1]], dist[bounds[j] : bounds[j + 1]]
                v_of[:, j] = vj[np.argmin(self._m1[:, vj] + dj[None, :], axis=1)]
            for i in np.flatnonzero(routed.any(axis=1)).tolist():
                ui, di = node[bounds[i] : bounds[i + 1]], dist[bounds[i] : bounds[i + 1]]
                cols = np.flatnonzero(routed[i])
                v = v_of[i, cols]
                u = ui[np.argmin(di[:, None] + self._dist[self._row[ui]][:, v], axis=0)]
                first[i, cols] = self._node_xy[u]
                last[i, cols] = self._node_xy[v]
        # a flipped pair's route is the reverse of its transpose's
        flip = self._flip
        first[flip], last[flip] = last.transpose(1, 0, 2)[flip], first.transpose(1, 0, 2)[flip]
        out_vec = first - self.points[:, None, :]
        in_vec = self.points[None, :, :] - last
        dep = np.arctan2(out_vec[..., 1], out_vec[..., 0])
        arr = np.arctan2(in_vec[..., 1], in_vec[..., 0])
        none = ~np.isfinite(self.lengths) | (np.hypot(*np.moveaxis(out_vec, -1, 0)) == 0)
        none |= np.hypot(*np.moveaxis(in_vec, -1, 0)) == 0
        dep[none] = np.nan
        arr[none] = np.nan
        return dep, arr


def _min_plus(
    table: np.ndarray, idx: np.ndarray, dist: np.ndarray, starts: np.ndarray, ends: np.ndarray
) -> np.ndarray:
    """Row k: min over i in [starts[k], ends[k]) of ``table[idx[i]] + dist[i]``.

    The runs are consecutive and non-empty. Small products are one ``reduceat`` (little fixed
    cost); big ones a loop over the runs (``reduceat`` along rows is slow on wide arrays).
    """
    if len(idx) * table.shape[1] <= 1 << 16:
        return np.minimum.reduceat(table[idx] + dist[:, None], starts, axis=0)
    out = np.empty((len(starts), table.shape[1]))
    for k, (lo, hi) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
        out[k] = np.min(table[idx[lo:hi]] + dist[lo:hi, None], axis=0)
    return out


def _cost_matrix(graph: _Graph, pts: np.ndarray, status: np.ndarray) -> CostMatrix:
    obs = graph.obs
    n_pts, n_nodes = len(pts), len(obs.nodes)
    exact = status == NEAR

    # Straight segments between usable points, and the nodes each point sees: one call.
    (pi, ni, dist), (ii, jj) = point_visibility(obs, pts, exact)
    usable = (status[ii] != INSIDE) & (status[jj] != INSIDE)
    direct = np.zeros((n_pts, n_pts), dtype=bool)
    direct[ii[usable], jj[usable]] = True
    direct |= direct.T

    lengths = np.full((n_pts, n_pts), math.inf)
    keep = status[pi] != INSIDE
    order = np.argsort(pi[keep], kind="stable")
    pi, ni, dist = pi[keep][order], ni[keep][order], dist[keep][order]
    bounds = np.searchsorted(pi, np.arange(n_pts + 1))
    # Distances from the nodes some point sees are all the min-plus products need.
    dmat, pred, row = graph.rows(np.unique(ni))
    m1 = np.full((n_pts, n_nodes), math.inf)
    if n_nodes and len(ni):
        # The points that see some node, and where their (sorted) visibility runs start.
        seeing = np.flatnonzero(bounds[1:] > bounds[:-1])
        starts = bounds[seeing]
        # M1[a, v] = min_{u in vis(a)} |a u| + D[u, v]: shortest distance from point a to node v.
        m1[seeing] = _min_plus(dmat, row[ni], dist, starts, bounds[seeing + 1])
        # d(a, b) = min_{v in vis(b)} M1[a, v] + |v b|.
        m1t = np.ascontiguousarray(m1.T)
        lengths[:, seeing] = _min_plus(m1t, ni, dist, starts, bounds[seeing + 1]).T
    seg = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    lengths[direct] = seg[direct]
    lengths[status == INSIDE] = math.inf
    lengths[:, status == INSIDE] = math.inf
    flip = lengths > lengths.T
    lengths = np.minimum(lengths, lengths.T)
    np.fill_diagonal(lengths, 0.0)
    np.fill_diagonal(flip, False)
    return CostMatrix(
        lengths=lengths,
        points=pts.copy(),
        _direct=direct,
        _flip=flip,
        _m1=m1,
        _vis=(bounds, ni, dist),
        _dist=dmat,
        _pred=pred,
        _row=row,
        _node_xy=obs.node_xy,
    )


def cost_matrix(scenario: Scenario) -> CostMatrix:
    """The scenario's cost matrix, index order ``scenario.points`` (vehicle starts, then tasks)."""
    return scenario_planner(scenario).cost_matrix(scenario.points)


def scenario_planner(scenario: Scenario) -> PathPlanner:
    """The scenario's planner; its routes between scenario points equal the cost matrix's."""
    return PathPlanner(
        [z.polygon for z in scenario.zones],
        clearance=scenario.safety_distance,
        keep_free=scenario.points,
    )


def unreachable_message(scenario: Scenario, costs: CostMatrix) -> str | None:
    """One line naming the tasks no vehicle can reach, or None if every task is reachable."""
    n_veh = len(scenario.vehicles)
    reach = np.isfinite(costs.lengths[:n_veh, n_veh:]).any(axis=0)
    bad = [t.id for t, ok in zip(scenario.tasks, reach, strict=True) if not ok]
    if not bad:
        return None
    which = ", ".join(bad)
    noun = "task" if len(bad) == 1 else "tasks"
    return (
        f"{scenario.name}: {noun} {which} cannot be reached from any vehicle start: enclosed by "
        f"no-fly zones or closer than the safety distance ({scenario.safety_distance:g} m)"
    )
