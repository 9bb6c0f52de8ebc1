"""Step 5, check and fix: measure a round's spline (curvature, clearance) and apply one fix
for the worst violation (a wider turn margin, a banned choice, wider safety circles, a wrap
about a zone point, another way through a leg's ends), or say that no fix is left."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

import planner.tracks.bspline as bspline
from planner.tracks.arcs import cross, unit
from planner.tracks.smooth.spline import Spline
from planner.tracks.smooth.state import TURN_MARGIN, Rounds, Smoothing
from planner.tracks.smooth.stops import can_extend, shorten_run_in
from planner.tracks.track import CLEARANCE_TOL


@dataclass(frozen=True)
class Stuck:
    where: str
    leg: int  # the leg no fix is left for


def fix(inp: Smoothing, st: Rounds, s: Spline) -> str | Stuck | None:
    """Step 5: measure the spline and apply one fix for the worst violation. None when it
    meets every bound; else where the violation is (or :class:`Stuck`: no fix left)."""
    if s.kappa.max() > 1.0 / inp.r_min:
        i = int(s.kappa.argmax())
        st.curv_margin = max(TURN_MARGIN, 2.0 * st.curv_margin)
        st.notes.append(f"turn radii enlarged (margin {st.curv_margin:.0%})")
        return f"turn radius {1 / s.kappa.max():.0f} m at ({s.pts[i, 0]:.0f}, {s.pts[i, 1]:.0f})"
    if not inp.zones:
        return None
    line = shapely.LineString(s.pts)
    gap = float(shapely.distance(line, inp.union))
    if gap >= inp.safety - CLEARANCE_TOL:
        return None
    return _fix_clearance(inp, st, s, line, gap)


def more_ways(inp: Smoothing, st: Rounds, k: int) -> bool:
    """No option reaches stop k: try more headings at it or the stop before, else a
    shorter run-in; False when neither is left."""
    ends = [st.stops[k], st.stops[k - 1]]
    stop = next((s for s in ends if can_extend(inp, s)), None)
    if stop is not None:
        stop.extended = True
        stop.banned.clear()
        st.notes.append(f"more headings tried at {stop.label}")
        return True
    return shorten_run_in(ends)


def _closest(
    inp: Smoothing, s: Spline, line: shapely.LineString
) -> tuple[np.ndarray, np.ndarray, float]:
    """The closest approach of the sampled polyline to the zones (exact, not just at the
    samples): the track point, the zone point, and the spline parameter there."""
    x, z = (np.asarray(c) for c in shapely.get_coordinates(shapely.shortest_line(line, inp.union)))
    seg = np.hypot(*np.diff(s.pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    i = int(
        np.clip(
            np.searchsorted(cum, shapely.line_locate_point(line, shapely.Point(x))),
            1,
            len(s.u) - 1,
        )
    )
    frac = (float(np.hypot(*(x - s.pts[i - 1]))) / seg[i - 1]) if seg[i - 1] > 0 else 0.0
    return x, z, s.u[i - 1] + frac * (s.u[i] - s.u[i - 1])


def _fix_clearance(
    inp: Smoothing, st: Rounds, s: Spline, line: shapely.LineString, gap: float
) -> str | Stuck:
    """Too close to a zone: ban the stop's choice where the track is a stop's own turn or
    straight; widen the safety circles where the spline dips inside one; else wrap the
    track about the zone point (or, where a wrap did not help, change the leg's ends)."""
    x, z, ux = _closest(inp, s, line)
    piece = s.path[s.owner[min(round(ux), len(s.owner) - 1)]]
    where = f"{gap:.0f} m from a zone at ({x[0]:.0f}, {x[1]:.0f})"
    st.last_x = x
    if piece.stop >= 0 or piece.kind == "ext":
        k = piece.stop
        st.stops[k].banned.add(s.choice[k])
        st.notes.append(f"heading at {st.stops[k].label} changed to keep clear of a zone")
        return where
    if gap > inp.safety - 0.02 * inp.safety and piece.kind == "arc":
        # The spline itself dips inside a safety circle: widen every safety circle.
        st.clear_margin = 2.0 * st.clear_margin + (inp.safety - gap)
        st.notes.append("safety circles widened")
        return where
    m = piece.leg
    tangent_dir = unit(bspline.evaluate(s.control, np.array([ux]), 1)[0])
    side = 1 if cross(tangent_dir, z - x) > 0 else -1
    away = z - x
    if gap <= 1e-9 * max(1.0, float(np.abs(x).max())):
        z, away, side = _way_round(inp, m, x, tangent_dir)
    if any(float(np.hypot(*(w[1] - z))) < inp.safety for w in st.wraps[m]):
        # A wrap here did not help (its circle could not be flown from the neighbouring
        # turns): change how the track passes the stops at either end of this leg instead.
        return _change_leg_ends(inp, st, m, x, s.choice, where)
    st.wraps[m].append((_along(inp, m, x), z, away, side))
    st.notes.append(f"track wrapped around a zone point at ({z[0]:.0f}, {z[1]:.0f})")
    return where


def _change_leg_ends(
    inp: Smoothing, st: Rounds, m: int, x: np.ndarray, choice: list[int], where: str
) -> str | Stuck:
    """Another way through the stop at the nearer end of leg m (a banned choice, more
    headings, a shorter run-in), or :class:`Stuck` when none is left."""
    ends = sorted((m, m + 1), key=lambda k: float(np.hypot(*(st.stops[k].xy - x))))
    for k in ends:
        stop = st.stops[k]
        if len(stop.options) > 1 and len(stop.banned) + 1 < len(stop.options):
            stop.banned.add(choice[k])
            st.notes.append(f"heading at {stop.label} changed to keep clear of a zone")
            return where
        if can_extend(inp, stop):
            stop.extended = True
            stop.banned.clear()
            st.notes.append(f"more headings tried at {stop.label}")
            return where
    if shorten_run_in([st.stops[k] for k in ends]):
        return where
    return Stuck(where, m)


def _way_round(
    inp: Smoothing, m: int, x: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int]:
    """For a track crossing a zone at x (on leg m, direction t): the zone point to wrap
    around, the direction from the track to it, and the turn side. The route of the leg
    passes that zone safely: go round it the same way, about the zone point nearest the
    route. Without such a hint, go round where the zone sticks out least."""
    parts = shapely.get_parts(inp.union)
    zone = parts[int(np.argmin(shapely.distance(parts, shapely.Point(x))))]
    route = shapely.LineString(inp.legs[m])
    if float(shapely.distance(route, zone)) < 1.5 * inp.safety:
        r, z = (np.asarray(c) for c in shapely.get_coordinates(shapely.shortest_line(route, zone)))
        s = float(shapely.line_locate_point(route, shapely.Point(r)))
        ahead = np.asarray(shapely.get_coordinates(route.interpolate(min(s + 1.0, route.length))))
        behind = np.asarray(shapely.get_coordinates(route.interpolate(max(s - 1.0, 0.0))))
        side = 1 if cross(ahead[0] - behind[0], z - r) > 0 else -1
        return z, z - r, side
    v = np.asarray(zone.exterior.coords)[:-1]
    left = np.array([-t[1], t[0]])
    d = (v - x) @ left
    if d.max() <= -d.min():  # pass left of the zone: it is on the right, a right turn
        return v[int(d.argmax())], -left, -1
    return v[int(d.argmin())], left, 1


def _along(inp: Smoothing, m: int, x: np.ndarray) -> float:
    """Distance along leg m's route polyline of the point nearest x."""
    line = shapely.LineString(inp.legs[m])
    return float(shapely.line_locate_point(line, shapely.Point(x)))
