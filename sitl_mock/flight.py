"""Flying a mission: the paper's kinematic model under ArduPlane's L1 guidance.

The vehicle and its guidance are :class:`planner.tracks.flight.L1Follower`, the same
code the planner's flight check flies: constant speed, turn rate |u| <= u_max
reached through the roll lag, and the demand of
``AP_L1_Control::update_waypoint`` leg by leg, from the previous item to the
next (``Plane::set_next_WP``), never looking ahead across legs.

Items are sequenced as ArduPlane's mission does:

- a NAV_WAYPOINT (and LAND / LOITER_TURNS / LOITER_TIME / LOITER_TO_ALT, flown
  to in this 2-D model) is done within its acceptance distance (param2, or
  ``turn_distance(WP_RADIUS, next_turn_angle)``) or past its finish line
  (``Plane::verify_nav_wp``); its closest approach is measured while it is
  current and on until the distance grows again;
- DO_ / CONDITION_ commands and position-less NAV items are done at once;
- NAV_RETURN_TO_LAUNCH and the end of the mission (``exit_mission_callback``:
  RTL) fly home on ``AP_L1_Control::update_loiter`` and count as reached within
  WP_RADIUS of home or once circling (``Plane::verify_RTL``), then circle it;
- NAV_LOITER_UNLIM circles its item (radius |param3|; ``update_loiter``) and
  counts as reached once circling;
- NAV_LAND is flown to along the line from the previous item and, once done, the
  vehicle is down there: it stops and the mission is finished (ArduPlane's NAV_LAND
  never completes, ``AP_Landing::type_slope_verify_land``: it flares, touches down
  and disarms, ``disarm_if_autoland_complete``; the items after it are not flown).
  DO_LAND_START, like every DO_ command, is passed at once (AP_Mission::start_command;
  a DO_ command's position never becomes the previous waypoint).

Loiter circles are never tighter than 1.05 r_min (ArduPlane's WP_LOITER_RAD
default of 60 m is tighter than these vehicles can turn; the controller would
saturate the turn rate and circle at r_min anyway). Entering a FENCE exclusion
polygon or circle is reported once per entry. Everything is in a local frame in
metres (x east, y north) around home; :mod:`sitl_mock.vehicle` converts to and
from latitude/longitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import Point, Polygon

from mavproto.items import Command
from planner.tracks.flight import (
    Guidance,
    L1Follower,
    next_turn_angle,
    past_finish_line,
    segment_distance,
)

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
_LOITER_MARGIN = 1.05  # loiter circles at least this times r_min


@dataclass(frozen=True)
class Target:
    """One mission item the flight handles, in the local frame."""

    seq: int
    command: int
    x: float
    y: float
    radius: float  # param2 acceptance radius, m (0: turn_distance(WP_RADIUS, next turn))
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
    t: float  # simulated time it was done, s since start
    distance: float  # closest approach to the item, m
    radius: float  # the acceptance distance it was flown with, m
    closest_t: float = math.nan  # when the closest approach was, s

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
        default_radius: float | None = None,
        zones: list[Zone] | None = None,
        end_action: str = "rtl",
        guidance: Guidance | None = None,
    ) -> None:
        self.guidance = guidance if guidance is not None else Guidance()
        self.vehicle = L1Follower(self.guidance, speed, max_turn_rate, start[0], start[1], heading)
        self.targets = targets
        self.speed = float(speed)
        self.max_turn_rate = float(max_turn_rate)  # deg/s
        self.r_min = self.vehicle.r_min
        self.home = home
        # WP_RADIUS: acceptance of items without param2 and of home on RTL.
        self.default_radius = (
            float(default_radius) if default_radius is not None else self.guidance.wp_radius
        )
        self.zones = zones or []
        self.end_action = end_action  # what to do after the last item: rtl | loiter
        self.t = 0.0
        self.rate = 0.0  # deg/s, flown
        self.track = Track()
        self.track.append(0.0, self.x, self.y, self.heading, 0.0)
        self.reached: list[Reached] = []
        self.breaches: list[tuple[float, int]] = []  # (t, zone index)
        self.finished = False
        self.landed = False  # down at a NAV_LAND: stopped
        self._index = 0  # into targets
        self._leg_start = (self.x, self.y)  # prev_WP_loc
        self._radius = -1.0  # acceptance distance of the current item (-1: not worked out)
        self._closest = math.inf
        self._closest_t = math.nan
        self._inside: set[int] = set()
        self._loiter: tuple[float, float, float] | None = None  # (cx, cy, signed radius)
        self._returning = False
        self._rtl_target: Target | None = None
        self._approach: tuple[int, Target] | None = None  # (index into reached, target)
        self._zone_bounds = [z.polygon.bounds for z in self.zones]

    # -- state ---------------------------------------------------------------

    @property
    def x(self) -> float:
        return self.vehicle.x

    @property
    def y(self) -> float:
        return self.vehicle.y

    @property
    def current(self) -> Target | None:
        """The item being flown to, or None once past the last one."""
        return self.targets[self._index] if self._index < len(self.targets) else None

    @property
    def heading(self) -> float:
        """Compass heading, degrees."""
        return self.vehicle.heading_deg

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
                self._begin_item()
                self._loiter = None
                self._returning = False
                self.finished = False
                return True
        return False

    # -- simulation ----------------------------------------------------------

    def step(self, dt: float) -> list[FlightEvent]:
        """Advance by dt seconds of simulated time; return what happened."""
        events: list[FlightEvent] = []
        if self.landed:
            self.t += dt
            return events
        # Plane::verify_nav_wp: the controller's demand for this cycle comes first (from the
        # item current now), then the item is checked; a new item is steered for next cycle.
        demand = self._demand(dt)
        self._advance_items(events)
        if demand is None:  # the mission moved on from items that are not flown to
            demand = self._demand(dt) or 0.0
        x0, y0 = self.x, self.y
        v = self.vehicle
        v.advance(demand, dt)
        self.t += dt
        self.rate = math.degrees(v.rate)
        if not self.finished:
            self.track.append(self.t, self.x, self.y, self.heading, self.rate)
        self._measure(x0, y0, dt)
        self._check_zones(events)
        return events

    def _demand(self, dt: float) -> float | None:
        """The L1 controller's turn-rate demand for what is being flown now (None: the
        current item is not flown to, e.g. a DO_ command not yet passed)."""
        v = self.vehicle
        if self._loiter is not None:
            cx, cy, signed_r = self._loiter
            return v.loiter_demand((cx, cy), abs(signed_r), -1 if signed_r < 0 else 1)
        target = self.current
        if self._returning or (self.finished and target is None):
            # RTL (Plane::verify_RTL): update_loiter on home, capture then circle.
            return v.loiter_demand(self.home, self._loiter_radius(0.0), 1)
        if target is None or not target.has_position:
            return None
        if target.command == Command.NAV_LOITER_UNLIM:
            direction = -1 if target.loiter_radius < 0 else 1
            radius = self._loiter_radius(target.loiter_radius)
            return v.loiter_demand((target.x, target.y), radius, direction)
        if target.command not in _GOTO_COMMANDS:
            return None
        return v.waypoint_demand(self._leg_start, (target.x, target.y), dt)

    def _advance_items(self, events: list[FlightEvent]) -> None:
        # DO_ commands are passed at once; at most one flown item is done per step.
        nav_done = False
        while self._loiter is None:
            if self._returning:
                if self._home_reached():
                    if self._rtl_target is not None:
                        hx, hy = self.home
                        self._mark_reached(replace(self._rtl_target, x=hx, y=hy), events)
                        self._rtl_target = None
                    self._start_loiter(self.home[0], self.home[1], 0.0)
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
                if target.command == Command.NAV_LOITER_UNLIM and target.has_position:
                    # verify_loiter_unlim never completes: circling is as far as it gets.
                    if self.vehicle.circling:
                        self._mark_reached(target, events)
                        self._start_loiter(target.x, target.y, target.loiter_radius)
                        self._finish(events)
                    return
                # A DO_/CONDITION_ command or a position-less NAV item: done at once.
                if target.command < _NAV_COMMAND_MAX:
                    self._mark_reached(target, events)
                self._next(events)
                continue
            if nav_done or not self._waypoint_done(target):
                return
            self._mark_reached(target, events)
            if target.command == Command.NAV_LAND:
                self._touch_down(events)
                return
            self._next(events)
            nav_done = True  # AP_Mission: the next NAV item is verified from the next cycle

    def _waypoint_done(self, target: Target) -> bool:
        """Plane::verify_nav_wp: within the acceptance distance or past the finish line."""
        if self._radius < 0:
            self._begin_item()
        d = math.hypot(self.x - target.x, self.y - target.y)
        if d < self._closest:
            self._closest, self._closest_t = d, self.t
        if d <= self._radius:
            return True
        return past_finish_line(self.x, self.y, self._leg_start, (target.x, target.y))

    def _begin_item(self) -> None:
        """The current item's acceptance distance (param2, else turn_distance) and a fresh
        closest approach."""
        self._closest = math.inf
        self._closest_t = math.nan
        target = self.current
        self._radius = 0.0
        if target is None or not target.has_position:
            return
        here = (target.x, target.y)
        after = None
        for nxt in self.targets[self._index + 1 :]:
            if nxt.has_position and nxt.command < _NAV_COMMAND_MAX:
                # AP_Mission::get_next_ground_course_cd: the next NAV item with a location.
                if math.hypot(nxt.x - target.x, nxt.y - target.y) > 1.0:
                    after = (nxt.x, nxt.y)
                break
        turn = next_turn_angle(self._leg_start, here, after)
        self._radius = self.guidance.acceptance(
            target.radius, self.default_radius, self.speed, turn
        )

    def _home_reached(self) -> bool:
        d = math.hypot(self.x - self.home[0], self.y - self.home[1])
        return d <= self.default_radius or self.vehicle.circling

    def _measure(self, x0: float, y0: float, dt: float) -> None:
        """Closest approach of this step's chord to the current item and the one just done."""
        target = self.current
        if (
            self._loiter is None
            and not self._returning
            and target is not None
            and target.has_position
        ):
            d, f = segment_distance((target.x, target.y), x0, y0, self.x, self.y)
            if d < self._closest:
                self._closest, self._closest_t = d, self.t - dt + f * dt
        if self._approach is None:
            return
        index, done = self._approach
        d, f = segment_distance((done.x, done.y), x0, y0, self.x, self.y)
        record = self.reached[index]
        if d < record.distance:
            self.reached[index] = replace(record, distance=d, closest_t=self.t - dt + f * dt)
        if f < 1.0:
            self._approach = None  # moving away again

    def _mark_reached(self, target: Target, events: list[FlightEvent]) -> None:
        d = self._closest
        t_closest = self._closest_t
        if not math.isfinite(d):
            d = math.hypot(self.x - target.x, self.y - target.y) if target.has_position else 0.0
            t_closest = self.t
        radius = self._radius if self._radius >= 0 else self.default_radius
        if target.command == Command.NAV_RETURN_TO_LAUNCH:
            radius = self.default_radius
        self.reached.append(Reached(target.seq, self.t, d, radius, t_closest))
        events.append(FlightEvent("reached", self.t, seq=target.seq, distance=d))
        # Keep measuring: the closest approach usually comes a little after entering the radius.
        self._approach = (len(self.reached) - 1, target) if target.has_position else None

    def _next(self, events: list[FlightEvent]) -> None:
        target = self.current
        if target is not None and target.has_position and target.command < _NAV_COMMAND_MAX:
            self._leg_start = (target.x, target.y)  # Plane::set_next_WP: prev = next
        self._index += 1
        self._radius = -1.0
        self._closest = math.inf
        self._closest_t = math.nan
        if self.current is not None:
            events.append(FlightEvent("current", self.t, seq=self.current.seq))

    def _end_of_mission(self, events: list[FlightEvent]) -> None:
        if self.end_action == "rtl":
            # Plane::exit_mission_callback: mission complete, RTL.
            self._returning = True
            self._leg_start = (self.x, self.y)
        else:
            last = next((t for t in reversed(self.targets) if t.has_position), None)
            cx, cy = (last.x, last.y) if last is not None else (self.x, self.y)
            self._start_loiter(cx, cy, 0.0)
        self._finish(events)

    def _touch_down(self, events: list[FlightEvent]) -> None:
        """Down at the NAV_LAND just done: stopped there, the mission over (ArduPlane stays on
        its NAV_LAND, which never completes, and disarms once landed)."""
        self.landed = True
        self._approach = None
        self._index = len(self.targets)
        self._finish(events)

    def _finish(self, events: list[FlightEvent]) -> None:
        if not self.finished:
            self.finished = True
            events.append(FlightEvent("finished", self.t))

    def _loiter_radius(self, radius: float) -> float:
        return max(abs(radius), _LOITER_MARGIN * self.r_min)

    def _start_loiter(self, cx: float, cy: float, radius: float) -> None:
        r = self._loiter_radius(radius)
        self._loiter = (cx, cy, -r if radius < 0 else r)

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
