"""Uniform cubic B-splines (paper section 4, eq. for P(tau) with K = 4, i.e. degree 3).

The paper writes the curve as ``P(tau) = sum_h P_h B_{h,K}(tau)`` with the Cox-de Boor basis.
With uniform knots each span is the same cubic blend of four consecutive control points, so we
evaluate it in matrix form, whole arrays at once:

    S(j + u) = [u^3, u^2, u, 1] M [P_{j-1}, P_j, P_{j+1}, P_{j+2}],   0 <= u < 1

The parameter runs over ``[1, N - 2]`` for N control points, so at an integer knot j

    S(j) = (P_{j-1} + 4 P_j + P_{j+1}) / 6,   S'(j) = (P_{j+1} - P_{j-1}) / 2,
    S''(j) = P_{j-1} - 2 P_j + P_{j+1}.

Two consequences the smoothing relies on (:mod:`planner.tracks.smooth`):

* three collinear, equally spaced control points ``X - a t, X, X + a t`` make the curve pass
  *exactly* through X with tangent t and zero curvature there (the paper's "extension points");
* a span whose four control points are collinear (and ordered) is a straight segment, and the
  curve lies in the convex hull of the four control points of its span.
"""

from __future__ import annotations

import numpy as np

# Rows: coefficients of u^3, u^2, u, 1 applied to (P_{j-1}, P_j, P_{j+1}, P_{j+2}).
_M = (
    np.array(
        [
            [-1.0, 3.0, -3.0, 1.0],
            [3.0, -6.0, 3.0, 0.0],
            [-3.0, 0.0, 3.0, 0.0],
            [1.0, 4.0, 1.0, 0.0],
        ]
    )
    / 6.0
)


def _spans(control: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Span index j (so the span uses control[j-1 : j+3]) and local parameter for each u."""
    n = len(control)
    j = np.clip(np.floor(u).astype(int), 1, n - 3)
    return j, u - j


def evaluate(control: np.ndarray, u: np.ndarray, derivative: int = 0) -> np.ndarray:
    """Point (or 1st / 2nd derivative w.r.t. u) of the uniform cubic B-spline at parameters u.

    ``control`` is (N, 2) with N >= 4; ``u`` lies in ``[1, N - 2]``. Returns (len(u), 2).
    """
    control = np.asarray(control, dtype=float)
    u = np.asarray(u, dtype=float)
    j, t = _spans(control, u)
    if derivative == 0:
        basis = np.stack([t**3, t**2, t, np.ones_like(t)], axis=1)
    elif derivative == 1:
        basis = np.stack([3 * t**2, 2 * t, np.ones_like(t), np.zeros_like(t)], axis=1)
    elif derivative == 2:
        basis = np.stack([6 * t, 2 * np.ones_like(t), np.zeros_like(t), np.zeros_like(t)], axis=1)
    else:
        raise ValueError("derivative must be 0, 1 or 2")
    weights = basis @ _M  # (len(u), 4)
    idx = j[:, None] + np.arange(-1, 3)[None, :]
    return np.einsum("nk,nkd->nd", weights, control[idx])


def curvature(control: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Unsigned curvature |S' x S''| / |S'|^3 (1/m) at parameters u."""
    d1 = evaluate(control, u, 1)
    d2 = evaluate(control, u, 2)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    speed = np.hypot(d1[:, 0], d1[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.abs(cross) / speed**3
    return np.where(speed > 0, k, np.inf)


def straight_spans(control: np.ndarray, rel_tol: float = 1e-12) -> np.ndarray:
    """Boolean per span j = 1 .. N-3: True when its four control points are collinear."""
    control = np.asarray(control, dtype=float)
    scale = max(1.0, float(np.abs(control).max()))
    d = np.diff(control, axis=0)  # d[i] = P_{i+1} - P_i
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = np.einsum("ij,ij->i", d[:-1], d[1:])
    bend = (np.abs(cross) > rel_tol * scale**2) | (dot <= 0)  # bend at control point i+1
    # span j uses P_{j-1}..P_{j+2}: bends at P_j and P_{j+1}, i.e. bend[j-1], bend[j]
    return ~(bend[:-1] | bend[1:])


def sample_parameters(control: np.ndarray, per_span: int) -> np.ndarray:
    """Parameters covering [1, N-2]: every integer knot, plus ``per_span - 1`` interior
    parameters in each curved span (straight spans need only their ends)."""
    n = len(control)
    straight = straight_spans(control)
    starts = np.arange(1, n - 2, dtype=float)
    k = np.where(straight, 1, per_span)
    first = np.repeat(np.cumsum(k) - k, k)  # index of each sample's span start
    local = (np.arange(int(k.sum())) - first) / np.repeat(k, k)
    u = np.repeat(starts, k) + local
    return np.append(u, float(n - 2))
