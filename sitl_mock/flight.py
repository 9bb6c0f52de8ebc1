"""Flying a mission: the paper's kinematic model with path-following guidance.

The vehicle is the point-mass model of the paper's section 1.2: it flies at a
constant speed V and turns at a rate u with |u| <= u_max, so its turn radius
is never below r_min = V / u_max::

    x' = V sin(chi),  y' = V cos(chi),  chi' = u        (chi: compass heading)

Guidance is pure pursuit along the mission legs, the geometry of ArduPilot's
L1 controller: a reference point a look-ahead distance L ahead of the
vehicle's projection on the current leg (continuing onto the following legs),
and the lateral acceleration ``a = 2 V^2 sin(eta) / L`` toward it, i.e.
``u = 2 V sin(eta) / L`` clipped to u_max. L defaults to 4 V (ArduPlane's
L1 distance for its default period and damping). On an arc of radius R the
command is exactly V / R, so a flyable track is followed without lag.

An item is reached, as in ArduPlane, when the vehicle comes within the item's
acceptance radius (param2, or the vehicle's default) or crosses the line
through the item perpendicular to its leg; the closest approach is recorded
either way. RTL flies back to home and circles it, LOITER_UNLIM circles the
item (radius |param3|, never below 1.05 r_min); the mission then counts as
finished. Entering a FENCE exclusion polygon or circle is reported once per
entry.

Everything is in a local frame in metres (x east, y north) around home;
:mod:`sitl_mock.vehicle` converts to and from latitude/longitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import Point, Polygon

from mavproto.items import Command

# Commands flown to their position (the rest are reached at once, or are ends).
_GOTO_COMMANDS = frozenset(
    {
        Command.NAV_WAYPOINT,
        Command.NAV_LAND,
        18,  # NAV_LOITER_TURNS: flown to, then continued (2-D model)
        19,  # NAV_LOITER_TIME
        31,  # NAV_LOITER_TO_ALT
    }
)
_NAV_COMMAND_MAX = 95  # MAV_CMD below this are NAV commands; DO_/CONDITION_ are not flown


@dataclass(frozen=True)
class Target:
    """One mission item the flight handles, in the local frame."""

    seq: int
    command: int
    x: float
    y: float
    radius: float  # acceptance radius, m
    loiter_radius: float = 0.0  # signed, m (negative: counter-clockwise)
    has_position: bool = True


@dataclass(frozen=True)
class FlightEvent:
    """``reached`` (seq, distance), ``breach`` (zone), ``finished``, ``current`` (seq)."""

    kind: str
    t: float
    seq: int = -1
    distance: float = 0.0
    zone: int = -1


@dataclass(frozen=True)
class Reached:
    seq: int
    t: float  # simulated time, s since start
    distance: float  # closest approach to the item, m
    radius: float  # its acceptance radius, m

    @property
    def within_radius(self) -> bool:
        return self.distance <= self.radius


class Track:
    """The flown track: time, local x/y, heading and turn rate at every step."""

    def __init__(self) -> None:
        self._t: list[float] = []
        self._x: list[float] = []
        self._y: list[float] = []
        self._heading: list[float] = []
        self._rate: list[float] = []

    def append(self, t: float, x: float, y: float, heading: float, rate: float) -> None:
        self._t.append(t)
        self._x.append(x)
        self._y.append(y)
        self._heading.append(heading)
        self._rate.append(rate)

    def __len__(self) -> int:
        return len(self._t)

    @property
    def t(self) -> np.ndarray:
        """Simulated time, s."""
        return np.asarray(self._t)

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self._x)

    @property
    def y(self) -> np.ndarray:
        return np.asarray(self._y)

    @property
    def heading(self) -> np.ndarray:
        """Compass heading, degrees."""
        return np.asarray(self._heading)

    @property
    def turn_rate(self) -> np.ndarray:
        """Turn rate, deg/s (positive: clockwise, to the right)."""
        return np.asarray(self._rate)

    def length(self) -> float:
        """Flown distance, m."""
        if len(self) < 2:
            return 0.0
        return float(np.hypot(np.diff(self.x), np.diff(self.y)).sum())


@dataclass(frozen=True)
class Zone:
    """A FENCE exclusion zone in the local frame."""

    index: int
    polygon: Polygon

    @classmethod
    def from_vertices(cls, index: int, vertices: list[tuple[float, float]]) -> Zone:
        poly = Polygon(vertices)
        shapely.prepare(poly)
        return cls(index, poly)

    @classmethod
    def circle(cls, index: int, x: float, y: float, radius: float) -> Zone:
        poly = Point(x, y).buffer(radius, 64)
        shapely.prepare(poly)
        return cls(index, poly)


class Flight:
    """One mission being flown. Call :meth:`step` with the simulated time step."""

    def __init__(
        self,
        targets: list[Target],
        *,
        start: tuple[float, float],
        heading: float,
        speed: float,
        max_turn_rate: float,
        home: tuple[float, float] = (0.0, 0.0),
        default_radius: float = 90.0,
        zones: list[Zone] | None = None,
        end_action: str = "rtl",
        lookahead: float | None = None,
    ) -> None:
        if speed <= 0 or max_turn_rate <= 0:
            raise ValueError("speed and max_turn_rate must be positive")
        self.targets = targets
        self.speed = float(speed)
        self.max_turn_rate = float(max_turn_rate)  # deg/s
        self.u_max = math.radians(max_turn_rate)
        self.r_min = self.speed / self.u_max
        self.lookahead = lookahead if lookahead is not None else 4.0 * self.speed
        self.home = home
        self.default_radius = default_radius
        self.zones = zones or []
        self.end_action = end_action  # what to do after the last item: rtl | loiter
        self.x, self.y = float(start[0]), float(start[1])
        self.chi = math.radians(heading)
        self.t = 0.0
        self.rate = 0.0  # deg/s, last commanded
        self.track = Track()
        self.track.append(0.0, self.x, self.y, math.degrees(self.chi) % 360.0, 0.0)
        self.reached: list[Reached] = []
        self.breaches: list[tuple[float, int]] = []  # (t, zone index)
        self.finished = False
        self._index = 0  # into targets
        self._leg_start = (self.x, self.y)
        self._closest = math.inf
        self._target_t0 = self.t  # when the current item became current
        self._inside: set[int] = set()
        self._loiter: tuple[float, float, float] | None = None  # (cx, cy, signed radius)
        self._returning = False
        self._rtl_target: Target | None = None
        self._approach: tuple[int, Target] | None = None  # (index into reached, target)
        self._zone_bounds = [z.polygon.bounds for z in self.zones]

    # -- state ---------------------------------------------------------------

    @property
    def current(self) -> Target | None:
        """The item being flown to, or None once past the last one."""
        return self.targets[self._index] if self._index < len(self.targets) else None

    @property
    def heading(self) -> float:
        """Compass heading, degrees."""
        return math.degrees(self.chi) % 360.0

    @property
    def returning(self) -> bool:
        """Flying home (RTL), not yet there."""
        return self._returning and self._loiter is None

    @property
    def loitering(self) -> bool:
        return self._loiter is not None

    def return_to_launch(self) -> None:
        """Abandon the mission and fly home, then circle it (RTL)."""
        self._returning = True
        self._loiter = None
        self._leg_start = (self.x, self.y)

    def set_current(self, seq: int) -> bool:
        """Fly to the item with this seq next (DO_SET_MISSION_CURRENT)."""
        for i, target in enumerate(self.targets):
            if target.seq == seq:
                self._index = i
                self._leg_start = (self.x, self.y)
                self._closest = math.inf
                self._target_t0 = self.t  # when the current item became current
                self._loiter = None
                self._returning = False
                self.finished = False
                return True
        return False

    # -- simulation ----------------------------------------------------------

    def step(self, dt: float) -> list[FlightEvent]:
        """Advance by dt seconds of simulated time; return what happened."""
        events: list[FlightEvent] = []
        self._advance_items(events)
        u = self._turn_rate_command()
        # Constant turn rate over the step: integrate the arc at its mid heading.
        chi_mid = self.chi + 0.5 * u * dt
        self.x += self.speed * dt * math.sin(chi_mid)
        self.y += self.speed * dt * math.cos(chi_mid)
        self.chi = (self.chi + u * dt) % (2.0 * math.pi)
        self.t += dt
        self.rate = math.degrees(u)
        if not self.finished:
            self.track.append(self.t, self.x, self.y, self.heading, self.rate)
        self._refine_approach()
        self._check_zones(events)
        return events

    def _advance_items(self, events: list[FlightEvent]) -> None:
        # Several items may be passed in one step (DO_ commands, items at the same place).
        while self._loiter is None:
            if self._returning:
                hx, hy = self.home
                home = Target(-1, Command.NAV_WAYPOINT, hx, hy, self.default_radius)
                if self._reached_point(home):
                    if self._rtl_target is not None:
                        self._mark_reached(replace(self._rtl_target, x=hx, y=hy), events)
                        self._rtl_target = None
                    self._start_loiter(hx, hy, 0.0)
                    self._finish(events)
                return
            if self.finished:
                return
            target = self.current
            if target is None:
                self._end_of_mission(events)
                return
            if not target.has_position or target.command not in _GOTO_COMMANDS:
                if target.command == Command.NAV_RETURN_TO_LAUNCH:
                    self._returning = True
                    self._rtl_target = target
                    self._leg_start = (self.x, self.y)
                    continue
                if target.command == Command.NAV_LOITER_UNLIM:
                    if self._reached_point(target):
                        self._mark_reached(target, events)
                        self._start_loiter(target.x, target.y, target.loiter_radius)
                        self._finish(events)
                    return
                # A DO_/CONDITION_ command or a position-less NAV item: done at once.
                if target.command < _NAV_COMMAND_MAX:
                    self._mark_reached(target, events)
                self._next(events)
                continue
            if not self._reached_point(target):
                return
            self._mark_reached(target, events)
            self._next(events)

    def _reached_point(self, target: Target) -> bool:
        d = math.hypot(self.x - target.x, self.y - target.y)
        self._closest = min(self._closest, d)
        if d <= target.radius:
            return True
        # Past the finish line: the line through the item perpendicular to its leg.
        sx, sy = self._leg_start
        lx, ly = target.x - sx, target.y - sy
        if lx * lx + ly * ly < 1.0:
            # Two items at one place: reached as well as the first one was (pure pursuit of a
            # point just outside the turning circle would circle it for ever).
            return True
        return (self.x - target.x) * lx + (self.y - target.y) * ly > 0.0

    def _mark_reached(self, target: Target, events: list[FlightEvent]) -> None:
        d = self._closest
        if not math.isfinite(d):
            d = math.hypot(self.x - target.x, self.y - target.y) if target.has_position else 0.0
        self.reached.append(Reached(target.seq, self.t, d, target.radius))
        events.append(FlightEvent("reached", self.t, seq=target.seq, distance=d))
        # Keep measuring: the closest approach usually comes a little after entering the radius.
        self._approach = (len(self.reached) - 1, target) if target.has_position else None

    def _refine_approach(self) -> None:
        if self._approach is None:
            return
        index, target = self._approach
        d = math.hypot(self.x - target.x, self.y - target.y)
        record = self.reached[index]
        if d < record.distance:
            self.reached[index] = replace(record, distance=d)
        else:
            self._approach = None  # moving away again

    def _next(self, events: list[FlightEvent]) -> None:
        target = self.current
        if target is not None and target.has_position:
            self._leg_start = (target.x, target.y)
        self._index += 1
        self._closest = math.inf
        self._target_t0 = self.t  # when the current item became current
        if self.current is not None:
            events.append(FlightEvent("current", self.t, seq=self.current.seq))

    def _end_of_mission(self, events: list[FlightEvent]) -> None:
        if self.end_action == "rtl":
            self._returning = True
            self._leg_start = (self.x, self.y)
        else:
            last = next((t for t in reversed(self.targets) if t.has_position), None)
            cx, cy = (last.x, last.y) if last is not None else (self.x, self.y)
            self._start_loiter(cx, cy, 0.0)
        self._finish(events)

    def _finish(self, events: list[FlightEvent]) -> None:
        if not self.finished:
            self.finished = True
            events.append(FlightEvent("finished", self.t))

    def _start_loiter(self, cx: float, cy: float, radius: float) -> None:
        r = max(abs(radius), 1.05 * self.r_min)
        self._loiter = (cx, cy, -r if radius < 0 else r)

    # -- guidance --------------------------------------------------------------

    def _turn_rate_command(self) -> float:
        """Pure pursuit toward the reference point; rad/s, clipped to u_max."""
        px, py = self._reference_point()
        dx, dy = px - self.x, py - self.y
        dist = math.hypot(dx, dy)
        if dist < 1e-9:
            return 0.0
        bearing = math.atan2(dx, dy)  # compass bearing of the reference point
        eta = (bearing - self.chi + math.pi) % (2.0 * math.pi) - math.pi
        if self._direct and self._inside_turn_circle(px, py, eta):
            # A point inside the tightest circle we can fly is never reached by turning
            # toward it (the vehicle would orbit it for ever): fly straight to make room.
            return 0.0
        if abs(eta) > 0.5 * math.pi:
            u = math.copysign(self.u_max, eta)  # behind us: turn as hard as allowed
        else:
            u = 2.0 * self.speed * math.sin(eta) / max(dist, 1e-9)
        return max(-self.u_max, min(self.u_max, u))

    @property
    def _direct(self) -> bool:
        """Whether to fly at the current item itself rather than along the legs.

        Following the legs with a look-ahead longer than the items' spacing can
        aim past an item the vehicle is too close to turn onto, and circle for
        ever. Long after it should have been reached (a full turn plus twice the
        leg), the vehicle flies at the item directly, as a pilot would.
        """
        target = self.current
        if target is None or self._loiter is not None or self._returning or self.finished:
            return False
        leg = math.hypot(target.x - self._leg_start[0], target.y - self._leg_start[1])
        patience = (2.0 * leg + 2.0 * math.pi * self.r_min) / self.speed + 10.0
        return self.t - self._target_t0 > patience

    def _inside_turn_circle(self, px: float, py: float, eta: float) -> bool:
        side = 1.0 if eta >= 0 else -1.0  # +1: turning right (clockwise)
        # Centre of the minimum-radius circle on the side we would turn to.
        cx = self.x + side * self.r_min * math.cos(self.chi)
        cy = self.y - side * self.r_min * math.sin(self.chi)
        return math.hypot(px - cx, py - cy) < 0.98 * self.r_min

    def _reference_point(self) -> tuple[float, float]:
        if self._loiter is not None:
            return self._loiter_point()
        target = self.current
        if self._returning or self.finished or target is None:
            # RTL is a leg like any other (pure pursuit of a far point flies a huge arc).
            return self._along(self._leg_start, [self.home])
        if self._direct:
            return target.x, target.y
        ahead = [(target.x, target.y)]
        for nxt in self.targets[self._index + 1 :]:
            if not nxt.has_position or nxt.command not in _GOTO_COMMANDS:
                break
            ahead.append((nxt.x, nxt.y))
        return self._along(self._leg_start, ahead)

    def _along(
        self, start: tuple[float, float], ahead: list[tuple[float, float]]
    ) -> tuple[float, float]:
        """The point L ahead of our projection on the leg start->ahead[0], then on along ahead."""
        ax, ay = start
        bx, by = ahead[0]
        remaining = self.lookahead
        lx, ly = bx - ax, by - ay
        leg = math.hypot(lx, ly)
        if leg > 1e-9:
            s = ((self.x - ax) * lx + (self.y - ay) * ly) / leg
            s = min(max(s, 0.0), leg)
            if remaining <= leg - s:
                f = (s + remaining) / leg
                return ax + f * lx, ay + f * ly
            remaining -= leg - s
        px, py = bx, by
        for nx, ny in ahead[1:]:
            lx, ly = nx - px, ny - py
            leg = math.hypot(lx, ly)
            if remaining <= leg:
                f = remaining / leg
                return px + f * lx, py + f * ly
            remaining -= leg
            px, py = nx, ny
        return px, py

    def _loiter_point(self) -> tuple[float, float]:
        cx, cy, signed_r = self._loiter
        r = abs(signed_r)
        direction = -1.0 if signed_r < 0 else 1.0  # +1: clockwise seen from above
        dx, dy = self.x - cx, self.y - cy
        phi = math.atan2(dx, dy) if math.hypot(dx, dy) > 1e-6 else self.chi
        # Walk the look-ahead along the circle (clockwise = increasing compass angle).
        phi_ref = phi + direction * min(self.lookahead / r, 0.5 * math.pi)
        return cx + r * math.sin(phi_ref), cy + r * math.cos(phi_ref)

    def _check_zones(self, events: list[FlightEvent]) -> None:
        for zone, (x0, y0, x1, y1) in zip(self.zones, self._zone_bounds, strict=True):
            inside = (
                x0 <= self.x <= x1
                and y0 <= self.y <= y1
                and bool(shapely.contains_xy(zone.polygon, self.x, self.y))
            )
            if inside and zone.index not in self._inside:
                self._inside.add(zone.index)
                self.breaches.append((self.t, zone.index))
                events.append(FlightEvent("breach", self.t, zone=zone.index))
            elif not inside:
                self._inside.discard(zone.index)
