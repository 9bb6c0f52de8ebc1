"""No-fly zones as path-prediction obstacles: merged, grown by the clearance, bounded vertex count.

A path that keeps ``clearance`` d from a polygon is made of straight segments and circular arcs
of radius d around the polygon's convex vertices (the boundary of its d-buffer). We replace each
arc by a polygon that *circumscribes* it: the arc from the incoming edge's outward normal to the
outgoing edge's is split into ``m = ceil(turn / max_step)`` equal steps of angle s, and the grown
boundary is made of lines tangent to the circle at the step boundaries. Its vertices sit at radius
``d / cos(s / 2)``, so every straight segment outside the grown polygon keeps at least d from the
raw zone, while flat parts stay exactly at d. A path wrapping an arc is longer than the exact
buffered path by the factor ``tan(s/2) / (s/2)`` on the arc parts only (0.57 % for the default
max_step = 15 deg, 0.25 % for 10 deg); straight parts are exact.

A point at distance >= d from every raw zone can still fall inside the small "cap" between a
circumscribed vertex and the true arc. :func:`grow` takes such points (``keep_free``) and adds a
tangent line at their bearing from the zone vertex, so they end up on the grown boundary, never
inside it: lengths stay exact for them instead of being reported unreachable.

Grown (or, with d = 0, raw) zones are merged with a Shapely union, so overlapping and touching
zones become one obstacle, possibly with holes (regions enclosed by zones). Only convex vertices
of the merged rings (obstacle angle < 180 deg) can lie on a shortest path; they are the nodes of
the visibility graph (:mod:`planner.paths.visibility`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry import Polygon

#: Relative tolerance of every geometric decision (times the scene's coordinate scale).
REL_TOL = 1e-10
#: Default maximum angular step of an arc's circumscribed polygon, degrees.
DEFAULT_MAX_STEP_DEG = 15.0


@dataclass(frozen=True, eq=False)
class Obstacles:
    """Merged obstacles in array form, ready for vectorised visibility tests.

    Every ring is oriented with the obstacle on its left (exterior rings CCW, holes CW), so the
    same convexity and tangency rules hold for both. Vertex ``i`` starts edge ``i``, which ends at
    vertex ``nxt[i]``.
    """

    geometry: shapely.Geometry  # union of grown zones (empty when there are none)
    shrunk: shapely.Geometry  # geometry shrunk by a few tolerances: the exact arbiter of visibility
    zone_polygons: tuple  # the raw zones as oriented polygons
    clearance: float
    max_step: float  # radians
    tol: float  # absolute tolerance, m
    vertices: np.ndarray  # (V, 2)
    nxt: np.ndarray  # (V,) next vertex on the ring
    prv: np.ndarray  # (V,) previous vertex on the ring
    ring: np.ndarray  # (V,) ring index
    group_start: np.ndarray  # (G+1,) edges grouped in runs of consecutive edges, for pruning
    group_bbox: np.ndarray  # (G, 4) xmin, ymin, xmax, ymax of each group (tolerance-expanded)
    nodes: np.ndarray  # (N,) vertex index of each graph node (convex vertices)
    node_flag: np.ndarray  # (N,) node touches another ring (pinch point, T-junction): exact tests
    # The vertices of each edge group (its edges' starts and the last edge's end).
    group_xy: np.ndarray
    group_xy_start: np.ndarray  # (G+1,)
    zone_pieces: tuple  # per zone, the pieces whose union is its grown shape (none with d = 0)
    raw_union: shapely.Geometry | None = None  # union of the raw zones, if already computed

    @cached_property
    def raw(self) -> shapely.Geometry:
        """Union of the raw zones."""
        if self.raw_union is not None:
            return self.raw_union
        polys = list(self.zone_polygons)
        return shapely.unary_union(polys) if polys else shapely.Polygon()

    @cached_property
    def _blocker_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        blockers = _blockers(list(self.zone_polygons), list(self.zone_pieces))
        sizes = np.array([len(b) for b in blockers], dtype=np.int64)
        xy = np.vstack(blockers) if blockers else np.empty((0, 2))
        return xy, np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)

    # Convex polygons inside the obstacles (grown convex zones, triangles of concave ones): a
    # segment passing right through one is blocked without looking at edges. Only the wedge
    # pruning of big scenes uses them, so they are computed on first use.
    @property
    def blocker_xy(self) -> np.ndarray:
        """(B, 2) vertices of every blocker, concatenated."""
        return self._blocker_arrays[0]

    @property
    def blocker_start(self) -> np.ndarray:
        """(K+1,) where each blocker's vertices start in ``blocker_xy``."""
        return self._blocker_arrays[1]

    @cached_property
    def node_xy(self) -> np.ndarray:
        return self.vertices[self.nodes]

    @cached_property
    def node_prev_rel(self) -> np.ndarray:
        """Previous ring vertex of each node, relative to the node."""
        return self.vertices[self.prv[self.nodes]] - self.node_xy

    @cached_property
    def node_next_rel(self) -> np.ndarray:
        return self.vertices[self.nxt[self.nodes]] - self.node_xy

    @cached_property
    def vertex_xy_t(self) -> np.ndarray:
        """(2, V): the vertices' x and y coordinates as contiguous rows."""
        return np.ascontiguousarray(self.vertices.T)

    @cached_property
    def edge_vec(self) -> np.ndarray:
        """(V, 2): edge ``i`` as a vector, from vertex ``i`` to ``nxt[i]``."""
        return self.vertices[self.nxt] - self.vertices

    @cached_property
    def edge_xy_t(self) -> np.ndarray:
        """(2, V): the edge vectors' x and y components as contiguous rows."""
        return np.ascontiguousarray(self.edge_vec.T)

    @cached_property
    def edge_tol(self) -> np.ndarray:
        """Per edge: its length times the tolerance (the near-collinearity threshold)."""
        e = self.vertices[self.nxt] - self.vertices
        return np.hypot(e[:, 0], e[:, 1]) * self.tol

    @cached_property
    def edge_box(self) -> np.ndarray:
        """(4, V): xmin, ymin, xmax, ymax of every edge's box, expanded by the tolerance."""
        a, b = self.vertices, self.vertices[self.nxt]
        lo, hi = np.minimum(a, b) - self.tol, np.maximum(a, b) + self.tol
        return np.ascontiguousarray(np.vstack([lo.T, hi.T]))

    @cached_property
    def not_incident(self) -> np.ndarray | None:
        """(N + 1, V): False at the two edges meeting at each node (last row: a free point).

        None on big scenes, where the table would be large (it serves small queries only).
        """
        n, v = len(self.nodes), len(self.vertices)
        if n * v > 1 << 20:
            return None
        table = np.ones((n + 1, v), dtype=bool)
        table[np.arange(n), self.nodes] = False
        table[np.arange(n), self.prv[self.nodes]] = False
        return table

    @cached_property
    def node_flag_ext(self) -> np.ndarray:
        """``node_flag`` with a False appended, so node -1 (a free point) can index it."""
        return np.append(self.node_flag, False)


def _zone_polygons(zones: Sequence[Sequence[tuple[float, float]]]) -> np.ndarray:
    """The zones as CCW polygons (an object array), in one vectorised pass."""
    if not zones:
        return np.empty(0, dtype=object)
    coords = np.concatenate([np.asarray(z, dtype=float).reshape(-1, 2) for z in zones])
    index = np.repeat(np.arange(len(zones)), [len(z) for z in zones])
    polys = shapely.orient_polygons(shapely.polygons(shapely.linearrings(coords, indices=index)))
    bad = ~shapely.is_valid(polys)
    if bad.any():  # the loader rejects these; stay safe for direct callers
        polys[bad] = shapely.make_valid(polys[bad])
    return polys


def _tangent_polygon(
    c: np.ndarray, angles: np.ndarray, d: float
) -> np.ndarray:  # (m+3, 2) fan vertices
    """The fan at corner ``c``: c, then the circumscribed arc through tangent ``angles``."""
    mid = 0.5 * (angles[:-1] + angles[1:])
    radius = d / np.cos(0.5 * np.diff(angles))
    arc = c + radius[:, None] * np.column_stack([np.cos(mid), np.sin(mid)])
    first = c + d * np.array([math.cos(angles[0]), math.sin(angles[0])])
    last = c + d * np.array([math.cos(angles[-1]), math.sin(angles[-1])])
    return np.vstack([c, first, arc, last])


def _grown_pieces(
    polys: np.ndarray, d: float, max_step: float, keep_free: np.ndarray
) -> list[list[shapely.Geometry]]:
    """Per polygon, pieces whose union is its circumscribed d-buffer.

    The pieces of a polygon: itself, then for each ring its edge strips and corner fans (a fan
    of its own, with extra tangents, where a free point may sit in a cap). Every ring of every
    polygon is processed in one array pass.
    """
    pieces: list[list[np.ndarray]] = [[polys[k : k + 1]] for k in range(len(polys))]
    g = _ring_edges(polys)
    pts, rid = g.pts, g.rid
    # Obstacle on the left of every ring, so the outward normal points to the right.
    normal = np.column_stack([g.e[:, 1], -g.e[:, 0]]) / g.length[:, None]
    off = d * normal
    strips = shapely.polygons(np.stack([pts, pts[g.nxt], pts[g.nxt] + off, pts + off], axis=1))
    n_in = normal[g.prv]  # normal of the edge arriving at vertex k
    turn = np.arctan2(
        n_in[:, 0] * normal[:, 1] - n_in[:, 1] * normal[:, 0],
        np.einsum("ij,ij->i", n_in, normal),
    )
    corner = np.flatnonzero(turn > 1e-12)  # convex vertices carry an arc
    a0 = np.arctan2(n_in[corner, 1], n_in[corner, 0])
    m = np.maximum(1, np.ceil(turn[corner] / max_step - 1e-9)).astype(np.int64)
    special, near = _corners_near(g, corner, d, max_step, keep_free)
    fans = _fans(pts[corner[~special]], a0[~special], turn[corner[~special]], m[~special], d)
    own_fan = {}
    for k in np.flatnonzero(special).tolist():  # a free point may sit in a cap: its own tangent
        c = pts[corner[k]]
        angles = a0[k] + turn[corner[k]] * np.arange(m[k] + 1) / m[k]
        angles = _with_free_points(c, angles, d, keep_free[near[rid[corner[k]]]])
        own_fan[k] = Polygon(_tangent_polygon(c, angles, d))
    # Assemble per polygon, ring by ring: strips, then special fans, then the other fans.
    ring_of_corner = rid[corner]
    fan_start = np.searchsorted(ring_of_corner[~special], np.arange(g.n_rings + 1))
    corner_start = np.searchsorted(ring_of_corner, np.arange(g.n_rings + 1))
    for r in np.flatnonzero(g.count).tolist():
        out = pieces[g.owner[r]]
        out.append(strips[g.start[r] : g.start[r + 1]])
        own = [own_fan[k] for k in range(corner_start[r], corner_start[r + 1]) if special[k]]
        out.append(_object_array(own))
        out.append(fans[fan_start[r] : fan_start[r + 1]])
    return [np.concatenate(p) for p in pieces]


@dataclass(frozen=True, eq=False)
class _Edges:
    """Every ring of some polygons as flat arrays, zero-length edges dropped: vertex k is
    ``pts[k]`` on ring ``rid[k]``, its edge ``e[k]`` (of ``length[k]``) runs to vertex
    ``nxt[k]``, the edge arriving at it from ``prv[k]``; ring r has ``count[r]`` vertices from
    ``start[r]`` and belongs to polygon ``owner[r]``."""

    n_rings: int
    owner: np.ndarray
    pts: np.ndarray
    e: np.ndarray
    length: np.ndarray
    rid: np.ndarray
    count: np.ndarray
    start: np.ndarray
    nxt: np.ndarray
    prv: np.ndarray


def _ring_edges(polys: np.ndarray) -> _Edges:
    rings, owner = shapely.get_rings(polys, return_index=True)
    coords, rid = shapely.get_coordinates(rings, return_index=True)
    size = np.bincount(rid, minlength=len(rings)) - 1  # without the closing coordinate
    first = np.concatenate([[0], np.cumsum(size + 1)[:-1]])
    used = size >= 3
    local = np.arange(len(coords)) - first[rid]
    keep = (local < size[rid]) & used[rid]
    pts, rid, local = coords[keep], rid[keep], local[keep]
    start = np.concatenate([[0], np.cumsum(np.where(used, size, 0))])
    nxt = start[rid] + (local + 1) % np.maximum(size, 1)[rid]
    e = pts[nxt] - pts  # edge k: pts[k] -> next vertex of its ring
    length = np.hypot(e[:, 0], e[:, 1])
    keep = length > 0
    pts, e, length, rid = pts[keep], e[keep], length[keep], rid[keep]
    # Rings again, without the zero-length edges.
    count = np.bincount(rid, minlength=len(rings))
    start = np.concatenate([[0], np.cumsum(count)])
    local = np.arange(len(pts)) - start[rid]
    nxt = start[rid] + (local + 1) % np.maximum(count, 1)[rid]
    prv = start[rid] + (local - 1) % np.maximum(count, 1)[rid]
    return _Edges(len(rings), owner, pts, e, length, rid, count, start, nxt, prv)


def _corners_near(
    g: _Edges, corner: np.ndarray, d: float, max_step: float, keep_free: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Which corners a free point may lie in a cap of, and which free points are near each
    ring (its box grown by 2 d: only those can fall in one of its caps)."""
    special = np.zeros(len(corner), dtype=bool)
    near = np.zeros((g.n_rings, len(keep_free)), dtype=bool)
    if len(keep_free) and len(g.pts):
        lo = np.full((g.n_rings, 2), np.inf)
        hi = np.full((g.n_rings, 2), -np.inf)
        np.minimum.at(lo, g.rid, g.pts)
        np.maximum.at(hi, g.rid, g.pts)
        lo, hi = lo - 2 * d, hi + 2 * d
        near = np.all((keep_free[None] >= lo[:, None]) & (keep_free[None] <= hi[:, None]), axis=2)
        reach = d / math.cos(0.5 * max_step) * (1 + 1e-6)
        gap = np.hypot(*(g.pts[corner][:, None, :] - keep_free[None, :, :]).transpose(2, 0, 1))
        special = ((gap < reach) & near[g.rid[corner]]).any(axis=1)
    return special, near


def _fans(c: np.ndarray, a0: np.ndarray, turn: np.ndarray, m: np.ndarray, d: float) -> np.ndarray:
    """Corner fans (see :func:`_tangent_polygon`) with equal steps, built as one array."""
    if not len(c):
        return np.empty(0, dtype=object)
    size = m + 3  # corner, first tangent point, m arc vertices, last tangent point
    owner = np.repeat(np.arange(len(c)), size)
    pos = np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size)
    step = turn / m
    # Angle and radius of every fan vertex; pos 0 (the corner) gets radius 0.
    j = np.clip(pos - 2, 0, None)
    angle = np.where(pos == 1, a0[owner], a0[owner] + (j + 0.5) * step[owner])
    angle = np.where(pos == size[owner] - 1, a0[owner] + turn[owner], angle)
    radius = np.where((pos == 1) | (pos == size[owner] - 1), d, d / np.cos(0.5 * step[owner]))
    radius = np.where(pos == 0, 0.0, radius)
    xy = c[owner] + radius[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    return shapely.polygons(shapely.linearrings(xy, indices=owner))


def _with_free_points(c: np.ndarray, angles: np.ndarray, d: float, free: np.ndarray) -> np.ndarray:
    """Add a tangent at the bearing of every free point lying in this corner's caps."""
    rel = free - c
    r = np.hypot(rel[:, 0], rel[:, 1])
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    theta = angles[0] + np.mod(theta - angles[0], 2 * math.pi)
    reach = d / math.cos(0.5 * float(np.max(np.diff(angles))))
    inside = (r < reach * (1 + 1e-9)) & (theta > angles[0]) & (theta < angles[-1])
    extra = theta[inside]
    if not len(extra):
        return angles
    merged = np.unique(np.concatenate([angles, extra]))
    keep = np.concatenate([[True], np.diff(merged) > 1e-7])
    keep[-1] = True
    merged = merged[keep]
    merged[-1] = angles[-1]
    return merged


def tolerance(zones: Sequence[Sequence[tuple[float, float]]], clearance: float) -> float:
    """Absolute tolerance of geometric decisions: REL_TOL times the scene's coordinate scale."""
    coords = [np.abs(np.asarray(z, dtype=float)).max() for z in zones if len(z)]
    return REL_TOL * max([1.0, clearance, *coords])


def grow(
    zones: Sequence[Sequence[tuple[float, float]]],
    clearance: float = 0.0,
    max_step_deg: float = DEFAULT_MAX_STEP_DEG,
    keep_free: np.ndarray | None = None,
) -> Obstacles:
    """Merge ``zones`` grown by ``clearance`` into :class:`Obstacles`.

    With ``clearance == 0`` the obstacles are the raw zones (exact shortest paths). Points in
    ``keep_free`` that are at least ``clearance`` from every raw zone end up outside (or on) the
    grown boundary.
    """
    if clearance < 0 or not math.isfinite(clearance):
        raise ValueError(f"clearance must be finite and >= 0, got {clearance}")
    max_step = math.radians(max_step_deg)
    polys = _zone_polygons([z for z in zones if len(z) >= 3])
    tol = tolerance(zones, clearance)
    free = np.empty((0, 2)) if keep_free is None else np.asarray(keep_free, dtype=float)
    raw = None
    if clearance > 0:
        if len(free) and len(polys):
            # Only points at least the clearance from every raw zone can be kept free. Few
            # zones and points: the distance to each zone; else to their union (kept as raw).
            pts = shapely.points(free)
            if len(polys) * len(free) <= 1024:
                dist = shapely.distance(polys[:, None], pts).min(axis=0)
            else:
                raw = shapely.unary_union(polys)
                dist = shapely.distance(raw, pts)
            free = free[dist >= clearance - 10 * tol]
        own = _grown_pieces(polys, clearance, max_step, free)
        geometry = shapely.union_all(np.concatenate(own)) if own else shapely.Polygon()
    else:
        own = [np.empty(0, dtype=object) for _ in polys]
        raw = geometry = shapely.union_all(polys) if len(polys) else shapely.Polygon()
    geometry = _clean(_polygonal(shapely.make_valid(geometry)), tol)
    geometry = shapely.orient_polygons(_polygonal(shapely.make_valid(geometry)))
    with np.errstate(all="ignore"):  # GEOS trips FP flags on tiny negative buffers; result is fine
        shrunk = shapely.buffer(geometry, -20 * tol, join_style="mitre")
    shapely.prepare(shrunk)
    shapely.prepare(geometry)
    return _arrays(geometry, shrunk, polys, own, raw, clearance, max_step, tol)


def _clean_ring(coords: np.ndarray, tol: float) -> np.ndarray | None:
    pts = coords[:-1]
    step = np.hypot(*np.diff(np.vstack([pts[-1:], pts]), axis=0).T)
    pts = pts[step > tol]
    if len(pts) < 3 or abs(shapely.area(Polygon(pts))) <= tol * max(1.0, float(step.sum())):
        return None
    return pts


def _clean(geometry: shapely.Geometry, tol: float) -> shapely.Geometry:
    """Drop repeated vertices (closer than ``tol``) and rings that collapse to slivers."""
    if _is_clean(geometry, tol):
        return geometry  # the usual case: nothing to drop, so nothing to rebuild
    polys = []
    for poly in _polygons(geometry):
        shell = _clean_ring(np.asarray(poly.exterior.coords), tol)
        if shell is None:
            continue
        holes = [_clean_ring(np.asarray(r.coords), tol) for r in poly.interiors]
        polys.append(Polygon(shell, [h for h in holes if h is not None]))
    if not polys:
        return Polygon()
    return polys[0] if len(polys) == 1 else shapely.MultiPolygon(polys)


def _is_clean(geometry: shapely.Geometry, tol: float) -> bool:
    """Whether :func:`_clean` would keep every vertex and ring of ``geometry`` as it is."""
    if geometry.geom_type not in ("Polygon", "MultiPolygon") or geometry.is_empty:
        return False
    parts = shapely.get_parts(geometry)
    if len(parts) == 1 and geometry.geom_type == "MultiPolygon":
        return False  # _clean would return the single Polygon
    rings = shapely.get_rings(parts)
    coords, rid = shapely.get_coordinates(rings, return_index=True)
    closing = np.r_[rid[1:] != rid[:-1], True]  # the last coordinate of each ring
    if closing.sum() != len(rings):
        return False
    # _clean_ring's steps: from each vertex's predecessor on the ring (the last one for the
    # first), i.e. the consecutive steps of the closed coordinate sequence.
    step = np.hypot(*np.diff(coords, axis=0).T)[~closing[:-1]]
    if not len(step) or step.min() <= tol:
        return False
    perimeter = np.bincount(rid[:-1][~closing[:-1]], weights=step, minlength=len(rings))
    counts = np.bincount(rid, minlength=len(rings)) - 1
    area = np.abs(shapely.area(shapely.polygons(rings)))
    return bool(np.all(counts >= 3) and np.all(area > tol * np.maximum(1.0, perimeter)))


def _polygonal(geometry: shapely.Geometry) -> shapely.Geometry:
    """The polygons of ``geometry`` (make_valid may leave collapsed slivers as lines)."""
    if geometry.geom_type in ("Polygon", "MultiPolygon"):
        return geometry
    polys = [p for p in shapely.get_parts(geometry) if p.geom_type in ("Polygon", "MultiPolygon")]
    if len(polys) == 1:
        return polys[0]
    return shapely.unary_union(polys) if polys else shapely.Polygon()


def _object_array(items: list) -> np.ndarray:
    """A 1-D object array of geometries (``np.array`` would probe each one as a sequence)."""
    out = np.empty(len(items), dtype=object)
    out[:] = items
    return out


def _polygons(geometry: shapely.Geometry) -> list[Polygon]:
    parts = shapely.get_parts(geometry)
    return [p for p in parts if isinstance(p, Polygon) and not p.is_empty]


def _is_convex(poly: Polygon) -> bool:
    """No reflex vertex (the ring is CCW: every turn is left or straight) and no hole."""
    if len(poly.interiors):
        return False
    pts = np.asarray(poly.exterior.coords)[:-1]
    e_in = pts - np.roll(pts, 1, axis=0)
    e_out = np.roll(pts, -1, axis=0) - pts
    cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
    return bool(np.all(cross >= -1e-12 * np.hypot(*e_in.T) * np.hypot(*e_out.T)))


def _blockers(polys: list[Polygon], pieces: list[np.ndarray]) -> list[np.ndarray]:
    """Convex polygons inside the obstacles: grown convex zones, triangles of concave ones."""
    out = []
    for poly, own in zip(polys, pieces, strict=True):
        if _is_convex(poly):
            hull = (
                shapely.convex_hull(shapely.multipoints(shapely.get_coordinates(own)))
                if len(own)
                else poly
            )
            out.append(np.asarray(hull.exterior.coords)[:-1])
        else:
            for tri in shapely.get_parts(shapely.constrained_delaunay_triangles(poly)):
                out.append(np.asarray(tri.exterior.coords)[:-1])
    return out


def _arrays(geometry, shrunk, polys, pieces, raw, clearance, max_step, tol) -> Obstacles:
    vertices, rings, ring, start, sizes, nxt, prv = _rings_of(geometry)
    group_start, group_xy, group_xy_start, group_bbox = _edge_groups(
        vertices, start, sizes, nxt, tol
    )
    nodes = _convex_vertices(vertices, nxt, prv)
    node_flag = _touching_nodes(vertices, ring, nodes, rings, tol)
    return Obstacles(
        geometry=geometry,
        shrunk=shrunk,
        zone_polygons=tuple(polys),
        clearance=clearance,
        max_step=max_step,
        tol=tol,
        vertices=vertices,
        nxt=np.asarray(nxt, dtype=np.int64),
        prv=np.asarray(prv, dtype=np.int64),
        ring=ring,
        group_start=group_start,
        group_bbox=group_bbox,
        nodes=nodes,
        node_flag=node_flag,
        group_xy=group_xy,
        group_xy_start=group_xy_start,
        zone_pieces=tuple(pieces),
        raw_union=raw,
    )


def _rings_of(geometry: shapely.Geometry) -> tuple:
    """Every ring (exteriors, then each polygon's holes) without its closing coordinate: the
    vertices, the rings as arrays, each vertex's ring, each ring's start and size, and each
    vertex's next and previous vertex on its ring."""
    parts = shapely.get_parts(geometry)
    parts = parts[(shapely.get_type_id(parts) == 3) & ~shapely.is_empty(parts)]  # polygons
    all_rings = shapely.get_rings(parts)
    coords, rid = shapely.get_coordinates(all_rings, return_index=True)
    counts = np.bincount(rid, minlength=len(all_rings)) - 1
    first = np.concatenate([[0], np.cumsum(counts + 1)[:-1]]).astype(np.int64)
    local = np.arange(len(coords)) - first[rid]
    used = counts >= 3
    vertices = coords[(local < counts[rid]) & used[rid]]
    sizes = counts[used].astype(np.int64)
    rings = np.split(vertices, np.cumsum(sizes)[:-1]) if len(sizes) else []
    start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    ring = np.repeat(np.arange(len(rings)), sizes)
    local = np.arange(len(vertices)) - start[ring]
    nxt = start[ring] + (local + 1) % sizes[ring] if len(rings) else np.empty(0, np.int64)
    prv = start[ring] + (local - 1) % sizes[ring] if len(rings) else np.empty(0, np.int64)
    return vertices, rings, ring, start, sizes, nxt, prv


def _edge_groups(vertices, start, sizes, nxt, tol) -> tuple:
    """Groups of up to 8 consecutive edges of one ring, each with a bounding box: they prune
    the segment-edge tests to the edges that can possibly meet a segment. Returns each
    group's first edge, the groups' vertices (with the last edge's end) and where each
    group's start there, and the boxes (x0, y0, x1, y1, grown by ``tol``)."""
    group_size = 8
    gstarts = [
        s + o for s, n in zip(start[:-1], sizes, strict=True) for o in range(0, n, group_size)
    ]
    group_start = np.array([*gstarts, len(vertices)], dtype=np.int64)
    if not len(vertices):
        return group_start, np.empty((0, 2)), np.zeros(1, dtype=np.int64), np.empty((0, 4))
    last_end = nxt[group_start[1:] - 1]
    sizes_g = np.diff(group_start) + 1
    gidx = np.repeat(group_start[:-1] - np.cumsum(sizes_g) + sizes_g, sizes_g) + np.arange(
        sizes_g.sum()
    )
    gidx[np.cumsum(sizes_g) - 1] = last_end
    group_xy = vertices[gidx]
    group_xy_start = np.concatenate([[0], np.cumsum(sizes_g)]).astype(np.int64)
    a, b = vertices, vertices[nxt]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    gmin = np.minimum.reduceat(lo, group_start[:-1], axis=0) - tol
    gmax = np.maximum.reduceat(hi, group_start[:-1], axis=0) + tol
    return group_start, group_xy, group_xy_start, np.hstack([gmin, gmax])


def _convex_vertices(vertices: np.ndarray, nxt: np.ndarray, prv: np.ndarray) -> np.ndarray:
    """The graph nodes: the convex vertices (a left turn, the obstacle on the left)."""
    if not len(vertices):
        return np.empty(0, np.int64)
    e_in = vertices - vertices[prv]
    e_out = vertices[nxt] - vertices
    cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
    norm = np.hypot(*e_in.T) * np.hypot(*e_out.T)
    return np.flatnonzero(cross > 1e-12 * norm)


def _touching_nodes(vertices, ring, nodes, rings, tol) -> np.ndarray:
    """Nodes within tolerance of another ring (pinch points, T-junctions): decided exactly."""
    if not len(nodes) or len(rings) < 2:
        return np.zeros(len(nodes), dtype=bool)
    flag = np.zeros(len(nodes), dtype=bool)
    # Only a node inside another ring's box (grown by a margin) can be that close to it.
    sizes = np.array([len(r) for r in rings])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    margin = 11 * tol
    lo = np.minimum.reduceat(vertices, starts, axis=0) - margin
    hi = np.maximum.reduceat(vertices, starts, axis=0) + margin
    xy = vertices[nodes]
    inside = np.all((xy[:, None, :] >= lo) & (xy[:, None, :] <= hi), axis=2)
    inside[np.arange(len(nodes)), ring[nodes]] = False
    cand = np.flatnonzero(inside.any(axis=1))
    if not len(cand):
        return flag
    lines = [shapely.LinearRing(r) for r in rings]
    tree = shapely.STRtree(lines)
    pts = shapely.points(xy[cand])
    node_i, ring_j = tree.query(pts, predicate="dwithin", distance=10 * tol)
    other = ring_j != ring[nodes][cand][node_i]
    flag[cand[node_i[other]]] = True
    return flag
