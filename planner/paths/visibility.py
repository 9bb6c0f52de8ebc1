"""Visibility between points and obstacle vertices, tested on whole arrays of segments.

A segment is *visible* when it does not meet the interior of any obstacle: it may touch a vertex
or run along an edge. :func:`visible_pairs` decides many segments at once:

1. wedge pruning: segments are sorted by (source, bearing). Seen from a source, each obstacle
   part's convex hull covers a wedge of bearings; only segments in the wedge that reach past the
   hull's near side can meet that part. A convex part blocks outright a segment strictly inside
   its wedge that ends beyond all its vertices;
2. the remaining (segment, part) pairs are pruned by the bounding boxes of groups of 8 edges,
   then four cross products per segment-edge pair find *proper* crossings, which block;
3. a segment with no proper crossing but a near-degenerate contact (a vertex within tolerance of
   the segment, an endpoint on an edge, a flagged endpoint) is decided exactly by Shapely: it is
   blocked iff it meets the interior of the obstacles shrunk by a few tolerances
   (``relate_pattern 'T********'``). That covers paths grazing vertices, running along edges, and
   diagonals through a polygon between two of its own vertices.

Small inputs skip step 1 and prune by each edge's own box instead (:func:`_test_direct`); a
single query on a small scene tests its few segments against every edge as 2-D arrays
(:func:`query_visibility`). Both make the same float decisions as the general path, with less
fixed NumPy overhead, which dominates on scenes of a few dozen vertices.

Segments leaving a graph node are only candidates if they are *tangent* there (both ring
neighbours of the convex vertex on one side of the line): no shortest path bends at a vertex
otherwise, and a tangent segment cannot enter the obstacle at its own vertex. This is what keeps
the visibility graph small (two tangents per convex obstacle from any point).
"""

from __future__ import annotations

import itertools

import numpy as np
import shapely

from planner.paths.obstacles import Obstacles

_CHUNK = 1 << 21  # segment-edge pairs per array pass (memory bound)
_SMALL = 1 << 15  # segment x group pairs below which every group's box is tested directly
_DIRECT = 1 << 16  # segment x edge pairs below which every edge's box is tested directly
_DENSE = 1 << 12  # segment x edge pairs below which one query's are tested as 2-D arrays
_GRID_CELLS = 1 << 19  # node pairs per block of the bitangent candidate grid (memory bound)


def tangent(
    obs: Obstacles, node: np.ndarray, direction: np.ndarray, length: np.ndarray | None = None
) -> np.ndarray:
    """Whether the line through graph node ``node[k]`` along ``direction[k]`` is tangent there.

    Flagged nodes (touching another ring) are always candidates; the exact test decides them.
    ``length`` is ``|direction|`` if the caller has it.
    """
    if length is None:
        length = np.hypot(direction[:, 0], direction[:, 1])
    a = obs.node_prev_rel[node]
    b = obs.node_next_rel[node]
    dx, dy = direction[:, 0], direction[:, 1]
    sa = dx * a[:, 1] - dy * a[:, 0]  # |d| times the signed distance of prev from the line
    sb = dx * b[:, 1] - dy * b[:, 0]
    near = obs.tol * length
    return (sa * sb >= 0) | (np.abs(sa) <= near) | (np.abs(sb) <= near) | obs.node_flag[node]


def _tangent_rows(obs: Obstacles, dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tangent` on a grid: ``(dx, dy)[..., k]`` is a direction at node k.

    The same arithmetic as :func:`tangent`, element for element. Returns the tangency and
    the directions' lengths.
    """
    a, b = obs.node_prev_rel, obs.node_next_rel
    sa = dx * a[:, 1] - dy * a[:, 0]
    sb = dx * b[:, 1] - dy * b[:, 0]
    length = np.hypot(dx, dy)
    near = obs.tol * length
    tangent = (sa * sb >= 0) | (np.abs(sa) <= near) | (np.abs(sb) <= near) | obs.node_flag
    return tangent, length


def graph_edges(obs: Obstacles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The visibility graph over the convex vertices: edges ``(i, j, length)`` with i < j.

    Only bitangent pairs (tangent at both ends) are tested, which is all a shortest path uses.
    Candidates are found on row blocks of the N x N grid of node pairs and tested block by
    block, so memory stays about ``_GRID_CELLS`` pairs however many nodes there are.
    """
    n = len(obs.nodes)
    xy = obs.node_xy
    nodes = np.arange(n)
    prev_rel, next_rel, flag = obs.node_prev_rel, obs.node_next_rel, obs.node_flag
    block = max(1, _GRID_CELLS // max(n, 1))
    parts: list[tuple[np.ndarray, np.ndarray]] = []
    for i0 in range(0, n, block):
        i1 = min(n, i0 + block)
        # Pairs (i, j) with i in the block and j > i: columns j0 = i0 + 1 onwards.
        j0 = i0 + 1
        dx = xy[j0:, 0] - xy[i0:i1, None, 0]  # (B, n - j0): xy[j] - xy[i]
        dy = xy[j0:, 1] - xy[i0:i1, None, 1]
        length = np.hypot(dx, dy)
        near = obs.tol * length
        # Tangent at j along xy[j] - xy[i]; tangency of -d at i is the same test (signs flip).
        at_j = _tangent_test(dx, dy, near, prev_rel[j0:], next_rel[j0:], flag[j0:])
        at_i = _tangent_test(
            dx, dy, near, prev_rel[i0:i1, None, :], next_rel[i0:i1, None, :], flag[i0:i1, None]
        )
        rows, cols = np.nonzero(at_i & at_j & (np.arange(j0, n) > np.arange(i0, i1)[:, None]))
        i, j = rows + i0, cols + j0
        if len(i):
            ok = visible_pairs(obs, xy, xy, i, j, src_node=nodes, tgt_node=nodes)
            parts.append((i[ok], j[ok]))
    if not parts:
        empty = np.empty(0, np.int64)
        return empty, empty, np.empty(0)
    i = np.concatenate([p[0] for p in parts])
    j = np.concatenate([p[1] for p in parts])
    return i, j, np.hypot(*(xy[j] - xy[i]).T)


def _tangent_test(dx, dy, near, a, b, flag) -> np.ndarray:
    """:func:`tangent` with the node's ring neighbours ``a``, ``b`` broadcast against ``dx``."""
    sa = dx * a[..., 1] - dy * a[..., 0]
    sb = dx * b[..., 1] - dy * b[..., 0]
    return (sa * sb >= 0) | (np.abs(sa) <= near) | (np.abs(sb) <= near) | flag


def point_visibility(
    obs: Obstacles, points: np.ndarray, exact: np.ndarray, pairs: bool = True
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Everything the points see, in one vectorised call.

    Returns ``(pi, ni, length)`` for every visible point-node pair (tangent at the node) and,
    if ``pairs``, ``(i, j)`` with i < j for every pair of points joined by a straight segment.
    ``exact[k]`` forces the exact test for point k (it lies near an obstacle boundary).
    """
    n_pts, n = len(points), len(obs.nodes)
    xy = obs.node_xy
    # The (P, N) tangency grid in row blocks of about _GRID_CELLS cells (memory bound).
    block = max(1, _GRID_CELLS // max(n, 1))
    found: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for p0 in range(0, n_pts, block):
        rows = points[p0 : p0 + block]
        dx = rows[:, None, 0] - xy[:, 0]  # (B, N): node -> point
        dy = rows[:, None, 1] - xy[:, 1]
        cand, length = _tangent_rows(obs, dx, dy)
        bi, bn = np.nonzero(cand)
        found.append((bi + p0, bn, length[bi, bn]))
    pi = np.concatenate([f[0] for f in found]) if found else np.empty(0, np.int64)
    ni = np.concatenate([f[1] for f in found]) if found else np.empty(0, np.int64)
    seen_length = np.concatenate([f[2] for f in found]) if found else np.empty(0)
    ii, jj = np.triu_indices(n_pts, 1) if pairs else (np.empty(0, np.int64),) * 2
    # One call: targets are the points followed by the nodes.
    targets = np.vstack([points, xy])
    tgt_node = np.concatenate([np.full(n_pts, -1), np.arange(n)])
    si = np.concatenate([pi, ii])
    ti = np.concatenate([ni + n_pts, jj])
    ex = exact[si] | exact[np.minimum(ti, n_pts - 1)] & (ti < n_pts)
    ok = visible_pairs(obs, points, targets, si, ti, tgt_node=tgt_node, exact=ex)
    k = len(pi)
    pi, ni = pi[ok[:k]], ni[ok[:k]]
    ii, jj = ii[ok[k:]], jj[ok[k:]]
    return (pi, ni, seen_length[ok[:k]]), (ii, jj)


def query_visibility(
    obs: Obstacles, points: np.ndarray, exact: np.ndarray | None = None
) -> tuple[list[dict[int, float]], bool]:
    """:func:`point_visibility` for one query (two points), with less fixed overhead.

    Returns, for each of the two points, the nodes it sees (tangent there) mapped to their
    distance, and whether the points see each other. The decisions are those of
    :func:`point_visibility`; on small scenes they are made on 2-D (segment, edge) arrays.
    ``exact`` as in :func:`point_visibility` (None: neither point is near a boundary).
    """
    xy = obs.node_xy
    dx = points[:, None, 0] - xy[:, 0]  # (2, N): node -> point
    dy = points[:, None, 1] - xy[:, 1]
    cand, length = _tangent_rows(obs, dx, dy)
    pi, ni = np.nonzero(cand)
    # Segment ends: point -> node segments, then the direct one (point 0 -> point 1).
    ends = np.empty((len(pi) + 1, 2, 2))
    ends[:-1, 0] = points[pi]
    ends[:-1, 1] = xy[ni]
    ends[-1] = points
    node = np.concatenate([ni, [-1]])
    ex = obs.node_flag_ext[node]  # flagged nodes are decided exactly
    if exact is not None:
        ex |= np.concatenate([exact[pi], [exact[0] | exact[1]]])
    if len(ends) * len(obs.vertices) <= _DENSE and obs.not_incident is not None:
        ok = _visible_dense(obs, ends, obs.not_incident[node], ex)
    else:  # as point_visibility calls it: the two points are the sources
        targets = np.concatenate([points, xy])
        si = np.concatenate([pi, [0]])
        ti = np.concatenate([ni + 2, [1]])
        tgt_node = np.concatenate([[-1, -1], np.arange(len(xy))])
        ok = visible_pairs(obs, points, targets, si, ti, tgt_node=tgt_node, exact=ex)
    seen: list[dict[int, float]] = [{}, {}]
    direct = bool(ok[-1])
    ok = ok[:-1]
    pi, ni = pi[ok], ni[ok]
    for k, v, d in zip(pi.tolist(), ni.tolist(), length[pi, ni].tolist(), strict=True):
        seen[k][v] = d
    return seen, direct


def _visible_dense(obs, ends, not_incident, ambiguous) -> np.ndarray:
    """:func:`visible_pairs` for a handful of segments: every (segment, edge) pair, 2-D arrays.

    ``ends[k]`` is segment k's start and end. Same arithmetic as :func:`_crossings`, broadcast
    instead of gathered (o3, o4 negated, which is exact), without the box pruning (it only
    saves work; a far edge never crosses). ``not_incident[k]`` is False at the two edges of
    the node segment k ends at.
    """
    x, y = ends[..., 0], ends[..., 1]  # (S, 2): start, end
    dx, dy = (x[:, 1] - x[:, 0])[:, None], (y[:, 1] - y[:, 0])[:, None]
    r = np.hypot(dx[:, 0], dy[:, 0])
    vx, vy = obs.vertex_xy_t
    wx, wy = vx - x[:, :, None], vy - y[:, :, None]  # (S, 2, V): vertex - start, vertex - end
    o1 = dx * wy[:, 0] - dy * wx[:, 0]  # o1[:, nxt] is o2
    near_v = np.abs(o1) <= (r * obs.tol)[:, None]
    n12 = near_v | near_v[:, obs.nxt]
    s12 = o1 * o1[:, obs.nxt] < 0
    ex, ey = obs.edge_xy_t
    o34 = ex * wy - ey * wx  # (S, 2, V): o3, o4
    near_e = np.abs(o34) <= obs.edge_tol
    n34 = near_e[:, 0] | near_e[:, 1]
    meet = (s12 | n12) & ((o34[:, 0] * o34[:, 1] < 0) | n34) & not_incident
    degenerate = n12 | n34
    blocked = np.logical_or.reduce(meet & ~degenerate, axis=1)
    maybe = np.logical_or.reduce(meet & degenerate, axis=1)
    return _decide(obs, ends[:, 0], ends[:, 1], r, blocked, ambiguous | maybe)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles into [-pi, pi)."""
    return np.mod(angle + np.pi, 2 * np.pi) - np.pi


def visible_pairs(
    obs: Obstacles,
    src: np.ndarray,
    tgt: np.ndarray,
    si: np.ndarray,
    ti: np.ndarray,
    src_node: np.ndarray | None = None,
    tgt_node: np.ndarray | None = None,
    exact: np.ndarray | None = None,
) -> np.ndarray:
    """Whether each segment ``src[si[k]] -> tgt[ti[k]]`` avoids every obstacle interior.

    ``src_node`` / ``tgt_node`` give the graph node an endpoint is (-1 for a free point): the
    edges at that vertex are skipped (tangency already rules them out). ``exact[k]`` forces the
    exact test (an endpoint near an obstacle boundary). See the module docstring for the method.
    """
    n = len(si)
    if not n or not len(obs.vertices):
        return np.ones(n, dtype=bool)
    src = np.asarray(src, dtype=float)
    tgt = np.asarray(tgt, dtype=float)
    p, q = src[si], tgt[ti]
    rel = q - p
    r = np.hypot(rel[:, 0], rel[:, 1])
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    ambiguous = np.zeros(n, dtype=bool) if exact is None else exact.copy()
    none = np.full(n, -1, dtype=np.int64)
    pv = none if src_node is None else _vertex_of(obs, src_node[si])
    qv = none if tgt_node is None else _vertex_of(obs, tgt_node[ti])
    ambiguous |= (pv >= 0) & obs.node_flag[_node_index(src_node, si)]
    ambiguous |= (qv >= 0) & obs.node_flag[_node_index(tgt_node, ti)]

    if n * len(obs.vertices) <= _DIRECT:
        b, amb = _test_direct(obs, p, q, r, pv, qv)
        return _decide(obs, p, q, r, b, ambiguous | amb)
    if n * len(obs.group_bbox) <= _SMALL:
        # Few segments: the wedge set-up would cost more than testing every group's box.
        b, amb = _test_boxes(obs, p, q, r, pv, qv)
        return _decide(obs, p, q, r, b, ambiguous | amb)
    blocked = _blocked_by_pieces(obs, src, si, r, phi)
    b, amb = _test_wedges(obs, src, si, p, q, r, phi, pv, qv, np.flatnonzero(~blocked))
    return _decide(obs, p, q, r, blocked | b, ambiguous | amb)


def _test_boxes(obs, p, q, r, pv, qv) -> tuple[np.ndarray, np.ndarray]:
    """Blocked / ambiguous per segment, testing the edges of every group whose box it meets."""
    n_groups = len(obs.group_bbox)
    seg, grp = np.divmod(np.arange(len(p) * n_groups), n_groups)
    gb = obs.group_bbox[grp]
    ps, qs = p[seg], q[seg]
    hit = (
        (np.minimum(ps[:, 0], qs[:, 0]) <= gb[:, 2])
        & (np.maximum(ps[:, 0], qs[:, 0]) >= gb[:, 0])
        & (np.minimum(ps[:, 1], qs[:, 1]) <= gb[:, 3])
        & (np.maximum(ps[:, 1], qs[:, 1]) >= gb[:, 1])
    )
    seg, grp = seg[hit], grp[hit]
    count = obs.group_start[grp + 1] - obs.group_start[grp]
    return _test_pairs(obs, p, q, r, pv, qv, seg, grp, count)


def _blocked_by_pieces(obs, src, si, r, phi) -> np.ndarray:
    """Step 1, blockers: a segment strictly through a convex piece of an obstacle is
    blocked."""
    blocked = np.zeros(len(si), dtype=bool)
    live = np.arange(len(si))
    for seg, row, k, w in _wedge_pairs(obs.blocker_xy, obs.blocker_start, src, si, r, phi, live):
        definite = (
            ~w.full[row, k]
            & (r[seg] > w.rmax[row, k] * (1 + 1e-9) + 10 * obs.tol)
            & (w.ang > w.dmin[row, k] + 1e-7)
            & (w.ang < w.dmax[row, k] - 1e-7)
        )
        blocked[seg[definite]] = True
    return blocked


def _test_wedges(obs, src, si, p, q, r, phi, pv, qv, live) -> tuple[np.ndarray, np.ndarray]:
    """Step 2: the ``live`` segments against the edge groups whose wedge they cross and whose
    near side they reach, in chunks of about ``_CHUNK`` edge tests."""
    blocked = np.zeros(len(si), dtype=bool)
    ambiguous = np.zeros(len(si), dtype=bool)
    for seg, row, grp, w in _wedge_pairs(obs.group_xy, obs.group_xy_start, src, si, r, phi, live):
        near = r[seg] > w.rmin[row, grp] - 10 * obs.tol
        seg, grp = seg[near], grp[near]
        count = obs.group_start[grp + 1] - obs.group_start[grp]
        ends = np.cumsum(count)
        cuts = np.searchsorted(ends, np.arange(_CHUNK, ends[-1] if len(ends) else 0, _CHUNK))
        for s0, s1 in itertools.pairwise([0, *cuts.tolist(), len(seg)]):
            if s1 > s0:
                b, amb = _test_pairs(obs, p, q, r, pv, qv, seg[s0:s1], grp[s0:s1], count[s0:s1])
                blocked |= b
                ambiguous |= amb
    return blocked, ambiguous


def _decide(obs, p, q, r, blocked, ambiguous) -> np.ndarray:
    """Visibility, deciding exactly the segments whose float tests were degenerate."""
    if not np.count_nonzero(ambiguous):
        return ~blocked
    ambiguous &= ~blocked & (r > obs.tol)
    if np.count_nonzero(ambiguous):
        k = np.flatnonzero(ambiguous)
        lines = shapely.linestrings(np.stack([p[k], q[k]], axis=1))
        blocked[k] = shapely.relate_pattern(lines, obs.shrunk, "T********")
    return ~blocked


def _node_index(node: np.ndarray | None, idx: np.ndarray) -> np.ndarray:
    if node is None:
        return np.zeros(len(idx), dtype=np.int64)
    return np.maximum(node[idx], 0)


class _Wedges:
    """Per (source, piece): bearing range of the piece's vertices and distance bounds."""

    def __init__(self, a: np.ndarray, xy: np.ndarray, start: np.ndarray) -> None:
        hv = xy[None, :, :] - a[:, None, :]  # (S, H, 2)
        beta = np.arctan2(hv[..., 1], hv[..., 0])
        hs = start[:-1]
        self.rho = beta[:, hs]  # reference bearing: the piece's first vertex
        piece = np.repeat(np.arange(len(hs)), np.diff(start))
        delta = _wrap(beta - self.rho[:, piece])
        self.dmin = np.minimum.reduceat(delta, hs, axis=1)
        self.dmax = np.maximum.reduceat(delta, hs, axis=1)
        r2 = hv[..., 0] ** 2 + hv[..., 1] ** 2
        self.rmax = np.sqrt(np.maximum.reduceat(r2, hs, axis=1))
        # Lower bound of the distance to the piece: the distance to its bounding box.
        lo = np.minimum.reduceat(xy, hs, axis=0)
        hi = np.maximum.reduceat(xy, hs, axis=0)
        ax, ay = a[:, None, 0], a[:, None, 1]
        dx = np.maximum(np.maximum(lo[None, :, 0] - ax, ax - hi[None, :, 0]), 0)
        dy = np.maximum(np.maximum(lo[None, :, 1] - ay, ay - hi[None, :, 1]), 0)
        self.rmin = np.hypot(dx, dy)
        # Source on or inside the piece's box, or the piece around it: every bearing counts.
        self.full = (self.rmin <= 0) | (self.dmax - self.dmin >= np.pi - 1e-9)
        self.ang = np.empty(0)


def _wedge_pairs(xy, start, src, si, r, phi, live):
    """Yield (segment, source row, piece, wedges) for segments inside a piece's bearing wedge.

    Segments (restricted to ``live``) are sorted by (source, bearing) once, so each wedge is a
    range lookup; sources are processed in batches to bound memory.
    """
    if not len(live) or len(start) < 2:
        return
    key = si[live] * 8.0 + (phi[live] + np.pi)  # bearings in [0, 2 pi) < 8
    order = np.argsort(key, kind="stable")
    skeys = key[order]
    used = np.unique(si[live])
    batch = max(1, (1 << 20) // max(1, len(xy)))
    eps = 1e-9  # rad: bearings this close to a wedge's edge are tested, never assumed
    for b0 in range(0, len(used), batch):
        sources = used[b0 : b0 + batch]
        w = _Wedges(src[sources], xy, start)
        n_pieces = w.rho.shape[1]
        lo = _wrap(w.rho + w.dmin - eps)
        hi = lo + np.where(w.full, 2 * np.pi, (w.dmax - w.dmin) + 2 * eps)
        base = sources[:, None] * 8.0
        i0 = np.searchsorted(skeys, np.where(w.full, base, base + lo + np.pi), "left")
        i1 = np.searchsorted(
            skeys, np.where(w.full, base + 7.0, base + np.minimum(hi, np.pi) + np.pi)
        )
        j0 = np.broadcast_to(np.searchsorted(skeys, base, "left"), lo.shape)
        j1 = np.where(
            w.full | (hi <= np.pi), j0, np.searchsorted(skeys, base + hi - np.pi, "right")
        )
        starts = np.concatenate([i0.ravel(), j0.ravel()])
        counts = np.concatenate([(i1 - i0).ravel(), (j1 - j0).ravel()])
        flat = np.repeat(np.tile(np.arange(len(sources) * n_pieces), 2), counts)
        idx = np.repeat(starts - np.cumsum(counts) + counts, counts) + np.arange(counts.sum())
        seg = live[order[idx]]
        row, piece = np.divmod(flat, n_pieces)
        w.ang = _wrap(phi[seg] - w.rho[row, piece])
        yield seg, row, piece, w


def _test_pairs(obs, p, q, length, p_vertex, q_vertex, seg, grp, count):
    seg = np.repeat(seg, count)
    first = np.repeat(obs.group_start[grp], count)
    offset = np.arange(len(seg)) - np.repeat(np.cumsum(count) - count, count)
    edge = first + offset
    # Edges at a node endpoint: tangency already keeps the segment out of that vertex's cone.
    pv, qv = p_vertex[seg], q_vertex[seg]
    nxt = obs.nxt[edge]
    keep = ~((edge == pv) | (nxt == pv) | (edge == qv) | (nxt == qv))
    return _crossings(obs, p, q, length, seg[keep], edge[keep])


def _test_direct(obs, p, q, length, p_vertex, q_vertex):
    """:func:`_test_pairs` for few segments: every edge's own box, one broadcast test."""
    xmin, ymin, xmax, ymax = obs.edge_box
    hit = np.minimum(p[:, 0], q[:, 0])[:, None] <= xmax
    hit &= np.maximum(p[:, 0], q[:, 0])[:, None] >= xmin
    hit &= np.minimum(p[:, 1], q[:, 1])[:, None] <= ymax
    hit &= np.maximum(p[:, 1], q[:, 1])[:, None] >= ymin
    for v in (p_vertex, q_vertex):  # edges at a node endpoint (see _test_pairs)
        rows = np.flatnonzero(v >= 0)
        if len(rows):
            hit[rows, v[rows]] = False
            hit[rows, obs.prv[v[rows]]] = False
    seg, edge = np.nonzero(hit)
    return _crossings(obs, p, q, length, seg, edge)


def _crossings(obs, p, q, length, seg, edge):
    """Per segment: any proper crossing with its edges, any near-degenerate contact.

    Coordinates are handled as separate contiguous x and y arrays (faster than columns).
    """
    n = len(p)
    blocked = np.zeros(n, dtype=bool)
    ambiguous = np.zeros(n, dtype=bool)
    vx, vy = obs.vertex_xy_t
    px, py = np.ascontiguousarray(p.T)
    qx, qy = np.ascontiguousarray(q.T)
    dx, dy = qx - px, qy - py
    ax, ay = vx[edge], vy[edge]
    nxt = obs.nxt[edge]
    bx, by = vx[nxt], vy[nxt]
    psx, psy, dsx, dsy = px[seg], py[seg], dx[seg], dy[seg]
    o1 = dsx * (ay - psy) - dsy * (ax - psx)
    o2 = dsx * (by - psy) - dsy * (bx - psx)
    lseg = length[seg] * obs.tol
    n12 = (np.abs(o1) <= lseg) | (np.abs(o2) <= lseg)
    s12 = o1 * o2 < 0
    # Both outcomes need the edge's ends on opposite sides of (or near) the segment's line.
    k = np.flatnonzero(s12 | n12)
    seg, edge, n12, s12 = seg[k], edge[k], n12[k], s12[k]
    ax, ay, psx, psy = ax[k], ay[k], psx[k], psy[k]
    ex, ey = bx[k] - ax, by[k] - ay
    qsx, qsy = qx[seg], qy[seg]
    o3 = ex * (psy - ay) - ey * (psx - ax)
    o4 = ex * (qsy - ay) - ey * (qsx - ax)
    ledge = obs.edge_tol[edge]
    n34 = (np.abs(o3) <= ledge) | (np.abs(o4) <= ledge)
    s34 = o3 * o4 < 0
    proper = s12 & s34 & ~n12 & ~n34
    maybe = (s34 | n34) & (n12 | n34)
    blocked[seg[proper]] = True
    ambiguous[seg[maybe]] = True
    return blocked, ambiguous


def _vertex_of(obs: Obstacles, node: np.ndarray) -> np.ndarray:
    return np.where(node >= 0, obs.nodes[np.maximum(node, 0)], -1)
