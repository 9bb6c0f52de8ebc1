"""The paper's vehicle model (section 1.2) flying a waypoint list: constant speed, bounded turn.

State: position p and heading psi; ``dp/dt = V (cos psi, sin psi)``, ``dpsi/dt = u`` with
``|u| <= u_max``. Guidance is L1 path following on the waypoint polyline: the vehicle aims
at the point ``lookahead`` metres further along the polyline than its own projection, with
lateral acceleration ``2 V^2 sin(eta) / L`` (eta: angle between the velocity and the line
to that point, L: distance to it), i.e. turn rate ``2 V sin(eta) / L``, clipped to u_max.
That rate flies exactly the circle through the vehicle and the aim point tangent to the
velocity, so on waypoints sampled from a flyable track the vehicle follows the track closely
(measured: within 0.9 max_deviation of the waypoint polyline on the paper scenario at 6 and
2 deg/s, see tests/test_sample.py). Each step integrates the constant-turn-rate motion
exactly, so the flown radius is never below V / u_max.

NumPy only, reusable by the simulated autopilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Default look-ahead as a fraction of the chord 2 sqrt(2 r_min max_deviation) that the
#: sampling gives the tightest turns (tuned on the paper scenario at 6 and 2 deg/s).
LOOKAHEAD_FACTOR = 0.55


@dataclass(frozen=True, eq=False)
class Flight:
    """Sampled flight: times (s), positions (m, local), headings (rad, math angle from +x) and
    commanded turn rates (rad/s); ``reached[k]`` is the sample index at which waypoint k was
    passed (its projection reached)."""

    times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    turn_rates: np.ndarray
    reached: tuple[int, ...]


def simulate(
    waypoints: np.ndarray,
    speed: float,
    max_turn_rate_deg: float,
    start_heading: tuple[float, float] | None = None,
    dt: float = 0.1,
    acceptance_radius: float = 0.0,
    *,
    max_deviation: float | None = None,
    lookahead: float | None = None,
    max_time: float | None = None,
) -> Flight:
    """Fly ``waypoints`` (w, 2) from the first one; stop at the last (within
    ``acceptance_radius``, or once its projection is passed).

    ``start_heading`` is a (east, north) vector (default: towards the second waypoint).
    ``lookahead`` defaults to 0.55 times the chord ``2 sqrt(2 r_min max_deviation)`` that
    waypoints sampled within ``max_deviation`` span on the tightest turns (0.55 r_min when
    ``max_deviation`` is not given). ``max_time`` bounds the flight (default:
    three times the polyline length at ``speed``).
    """
    w = np.asarray(waypoints, dtype=float)
    if len(w) < 2:
        raise ValueError("need at least two waypoints")
    u_max = math.radians(max_turn_rate_deg)
    r_min = speed / u_max
    seg = np.diff(w, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    if lookahead is None:
        chord = 2.0 * math.sqrt(2.0 * r_min * max_deviation) if max_deviation else r_min
        lookahead = LOOKAHEAD_FACTOR * chord
    look = float(lookahead)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    total = float(cum[-1])
    if max_time is None:
        max_time = 3.0 * total / speed + 10.0 * dt
    h = seg[0] if start_heading is None else np.asarray(start_heading, dtype=float)
    psi = math.atan2(h[1], h[0])
    x, y = float(w[0, 0]), float(w[0, 1])
    k = 0  # current segment
    reached = [0]
    times, xs, ys, psis, rates = [0.0], [x], [y], [psi], [0.0]
    n_steps = math.ceil(max_time / dt)
    last = len(w) - 1
    for step in range(1, n_steps + 1):
        # Advance the segment once the projection passes its end (or the waypoint is accepted).
        while k < last - 1:
            t = _param(x, y, w[k], seg[k], seg_len[k])
            close = math.hypot(x - w[k + 1, 0], y - w[k + 1, 1]) <= acceptance_radius
            if t < 1.0 and not close:
                break
            k += 1
            reached.append(len(xs) - 1)
        t = _param(x, y, w[k], seg[k], seg_len[k])
        if k == last - 1 and (
            t >= 1.0 or math.hypot(x - w[last, 0], y - w[last, 1]) <= acceptance_radius
        ):
            reached.append(len(xs) - 1)
            break
        s = cum[k] + min(max(t, 0.0), 1.0) * seg_len[k] + look
        lx, ly = _point_at(w, seg, seg_len, cum, s)
        dx, dy = lx - x, ly - y
        dist = math.hypot(dx, dy)
        eta = math.atan2(dy, dx) - psi
        eta = math.atan2(math.sin(eta), math.cos(eta))
        rate = 2.0 * speed * math.sin(eta) / dist if dist > 0 else 0.0
        if abs(eta) > math.pi / 2:  # aiming behind: turn as hard as allowed towards it
            rate = math.copysign(u_max, eta)
        rate = max(-u_max, min(u_max, rate))
        # Exact constant-turn-rate step: chord V dt sinc(w dt / 2) along the mean heading.
        half = 0.5 * rate * dt
        chord = speed * dt * (math.sin(half) / half if half != 0.0 else 1.0)
        x += chord * math.cos(psi + half)
        y += chord * math.sin(psi + half)
        psi += rate * dt
        times.append(step * dt)
        xs.append(x)
        ys.append(y)
        psis.append(psi)
        rates.append(rate)
    return Flight(
        times=np.array(times),
        positions=np.column_stack([xs, ys]),
        headings=np.array(psis),
        turn_rates=np.array(rates),
        reached=tuple(reached),
    )


def _param(x: float, y: float, a: np.ndarray, d: np.ndarray, length: float) -> float:
    if length <= 0.0:
        return 1.0
    return ((x - a[0]) * d[0] + (y - a[1]) * d[1]) / (length * length)


def _point_at(w, seg, seg_len, cum, s: float) -> tuple[float, float]:
    """Point at arc length s along the polyline (clamped to its end)."""
    if s >= cum[-1]:
        return float(w[-1, 0]), float(w[-1, 1])
    i = int(np.searchsorted(cum, s, side="right") - 1)
    f = (s - cum[i]) / seg_len[i] if seg_len[i] > 0 else 0.0
    return float(w[i, 0] + f * seg[i, 0]), float(w[i, 1] + f * seg[i, 1])


def deviation_from(path: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each point of ``path`` to the polyline (vectorised over segments)."""
    a = polyline[:-1]
    d = np.diff(polyline, axis=0)
    d2 = np.einsum("ij,ij->i", d, d)
    rel = path[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("pij,ij->pi", rel, d) / np.where(d2 > 0, d2, 1.0), 0.0, 1.0)
    off = rel - t[:, :, None] * d[None, :, :]
    return np.sqrt(np.einsum("pij,pij->pi", off, off)).min(axis=1)
