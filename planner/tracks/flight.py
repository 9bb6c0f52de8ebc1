"""ArduPlane's L1 guidance flying the paper's kinematic model: what an autopilot makes of waypoints.

The vehicle is the point mass of the paper's section 1.2 (constant speed V,
turn rate |u| <= u_max, x east, y north, compass heading chi)::

    x' = V sin(chi),  y' = V cos(chi),  chi' = u

The turn rate is what ArduPlane's navigation asks for, leg by leg, as
``AP_L1_Control::update_waypoint`` computes it (lateral acceleration
``K_L1 V^2 / L1 * sin(Nu)`` with ``K_L1 = 4 damping^2`` and the L1 distance
``damping * period * V / pi``, the three branches for behind A / past B / on
the track, the 45-degree capture angle, the cross-track integrator,
``_prevent_indecision``), converted to a turn rate ``a / V`` (a coordinated
turn: ``AP_L1_Control::nav_roll_cd`` banks ``atan(a / g)``, and the turn rate
of that bank is ``g tan(bank) / V``), clipped to the vehicle's turn rate (the
scenario's ``max_turn_rate`` stands for ArduPlane's bank limit LIM_ROLL_CD),
and reached through a first-order lag with ArduPlane's roll time constant
(``AP_RollController``, RLL2SRV_TCONST / RLL_TCONST default 0.5 s): the plane
needs time to roll into and out of a turn, so it never turns sooner than this.

Items are sequenced as ``Plane::verify_nav_wp`` does: each leg runs from the
previous item (the start position for the first, ``Plane::set_next_WP``) to
the next, with no look-ahead across legs; an item is done when the vehicle is
within its acceptance distance (param2 if set, otherwise
``AP_L1_Control::turn_distance(WP_RADIUS, next_turn_angle)``) or past its
finish line (``Location::past_interval_finish_line``), checked after the
cycle's demand is computed, one item per cycle.

Each step integrates the lagged turn rate exactly for the heading and as a
constant-rate arc for the position, so the flown radius is never below
V / u_max. :class:`L1Follower` is the per-step law (the simulator flies with
it); :func:`fly` flies a whole waypoint list (the planner's flight check).
Pure NumPy/Python: no MAVLink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# The guidance's parameters live with the vehicle's values; the law is here.
from planner.guidance import ROLL_TIME_CONSTANT, WP_RADIUS, XTRACK_I_GAIN, Guidance  # noqa: F401

#: The model's control step, s. ArduPlane navigates at 10 Hz; the model holds each demand
#: for 0.2 s and switches to the next item's leg one step after it is done (as
#: verify_nav_wp does one cycle after update_waypoint): more lag than the autopilot, never
#: less, and it keeps the plan-time check of the paper's scenario to a few hundredths of a
#: second. The planner's check and the simulator step with it alike, so their flights agree.
NAV_DT = 0.2
#: The guidance of a vehicle the scenario gives none (ArduPlane's defaults).
DEFAULT_GUIDANCE = Guidance()
#: Guidance laws the model implements.
LAWS = ("l1",)

_NU_LIMIT = 0.9 * math.pi  # AP_L1_Control::_prevent_indecision
_INDECISION_BEARING = math.radians(120.0)  # |target bearing - yaw| > 12000 cd
_CAPTURE_SINE = 0.7071  # sine_Nu1 limit: 45-degree capture angle
_XTRACK_I_BAND = math.radians(5.0)
_XTRACK_I_LIMIT = 0.1
_TWO_PI = 2.0 * math.pi


def next_turn_angle(
    prev: tuple[float, float], nxt: tuple[float, float], after: tuple[float, float] | None
) -> float:
    """Turn at ``nxt`` from leg prev->nxt onto nxt->after, degrees in [-180, 180);
    90 when there is no next leg (``Plane::setup_turn_angle``)."""
    if after is None:
        return 90.0
    course = math.degrees(math.atan2(nxt[0] - prev[0], nxt[1] - prev[1]))
    next_course = math.degrees(math.atan2(after[0] - nxt[0], after[1] - nxt[1]))
    return (next_course - course + 180.0) % 360.0 - 180.0


def past_finish_line(
    x: float, y: float, prev: tuple[float, float], nxt: tuple[float, float]
) -> bool:
    """Whether (x, y) is past the line through ``nxt`` perpendicular to prev->nxt
    (``Location::past_interval_finish_line``; a leg under ~3 cm counts as passed)."""
    lx, ly = nxt[0] - prev[0], nxt[1] - prev[1]
    d2 = lx * lx + ly * ly
    if d2 < 0.001:  # Location::line_path_proportion
        return True
    return ((x - prev[0]) * lx + (y - prev[1]) * ly) / d2 >= 1.0


class L1Follower:
    """The vehicle and its L1 controller state; one call of a ``*_step`` is one control step.

    Position in local metres (x east, y north), heading ``chi`` in radians (compass),
    ``rate`` the turn rate flown (rad/s, positive clockwise).
    """

    __slots__ = (
        "_chi",
        "_cos_chi",
        "_decay",
        "_lag_dt",
        "_lag_gain",
        "_last_nu",
        "_leg",
        "_rate_gain",
        "_sin_chi",
        "_xtrack_gain",
        "_xtrack_i",
        "circling",
        "guidance",
        "k_l1",
        "l1",
        "r_min",
        "rate",
        "speed",
        "u_max",
        "x",
        "y",
    )

    def __init__(
        self,
        guidance: Guidance,
        speed: float,
        max_turn_rate_deg: float,
        x: float,
        y: float,
        heading_deg: float,
        rate_deg: float = 0.0,
    ) -> None:
        if speed <= 0 or max_turn_rate_deg <= 0:
            raise ValueError("speed and max_turn_rate must be positive")
        if guidance.law not in LAWS:
            raise ValueError(f"unknown guidance law {guidance.law!r}")
        self.guidance = guidance
        self.speed = float(speed)
        self.u_max = math.radians(max_turn_rate_deg)
        self.r_min = self.speed / self.u_max
        self.l1 = guidance.l1_distance(self.speed)
        self.k_l1 = 4.0 * guidance.damping * guidance.damping
        self.x = float(x)
        self.y = float(y)
        self.chi = math.radians(heading_deg)
        self._leg: tuple = ((), (), 0.0, 0.0, 0.0)  # prev, next, unit AB (N, E), |AB|
        self.rate = math.radians(rate_deg)
        self._last_nu = 0.0
        self._xtrack_i = 0.0
        self.circling = False  # _WPcircle: update_loiter is on its circle, not capturing
        self._xtrack_gain = guidance.xtrack_i
        self._rate_gain = self.k_l1 * self.speed / self.l1
        self._lag_dt = -1.0
        self._decay = 0.0
        self._lag_gain = 0.0

    @property
    def chi(self) -> float:
        """Compass heading, rad in [0, 2 pi)."""
        return self._chi

    @chi.setter
    def chi(self, value: float) -> None:
        self._chi = value % _TWO_PI
        self._sin_chi = math.sin(self._chi)
        self._cos_chi = math.cos(self._chi)

    @property
    def heading_deg(self) -> float:
        return math.degrees(self.chi) % 360.0

    # -- the law -----------------------------------------------------------------

    def waypoint_demand(
        self, prev: tuple[float, float], nxt: tuple[float, float], dt: float
    ) -> float:
        """Turn-rate demand (rad/s, unclipped) to fly the leg prev->nxt.

        ``AP_L1_Control::update_waypoint``, in its north/east vectors.
        """
        self.circling = False
        v = self.speed
        l1 = self.l1
        sin_chi, cos_chi = self._sin_chi, self._cos_chi
        vn, ve = v * cos_chi, v * sin_chi  # ground speed vector (N, E)
        leg = self._leg
        if leg[0] is prev and leg[1] is nxt:
            abn, abe, ab_length = leg[2], leg[3], leg[4]
        else:
            abn, abe, ab_length = self._leg_direction(prev, nxt)
        an, ae = self.y - prev[1], self.x - prev[0]  # A_air
        crosstrack = an * abe - ae * abn  # A_air % AB
        wp_a_dist = math.hypot(an, ae)
        along = an * abn + ae * abe
        if wp_a_dist > l1 and along / (wp_a_dist if wp_a_dist > 1.0 else 1.0) < -0.7071:
            # Behind WP A by more than L1: fly to A.
            un, ue = -an / wp_a_dist, -ae / wp_a_dist
            nu = math.atan2(vn * ue - ve * un, vn * un + ve * ue)
        elif along > ab_length + v * 3.0:
            # Passed B by 3 seconds: head back to B.
            bn, be = self.y - nxt[1], self.x - nxt[0]
            b_len = math.hypot(bn, be) or 1.0e-9
            un, ue = -bn / b_len, -be / b_len
            nu = math.atan2(vn * ue - ve * un, vn * un + ve * ue)
        else:
            nu = self._track_nu(vn, ve, abn, abe, crosstrack, dt)
        if nu > _NU_LIMIT or nu < -_NU_LIMIT:
            nu = self._prevent_indecision(nu, nxt)
        self._last_nu = nu
        if nu > 1.5708:
            nu = 1.5708
        elif nu < -1.5708:
            nu = -1.5708
        # _latAccDem = K_L1 V^2 / L1 sin(Nu); the turn rate of that acceleration is a / V.
        return self._rate_gain * math.sin(nu)

    def _leg_direction(
        self, prev: tuple[float, float], nxt: tuple[float, float]
    ) -> tuple[float, float, float]:
        """Unit vector (N, E) of the leg prev->nxt and its length (kept for the next steps);
        a zero-length leg tracks directly to the destination."""
        abn, abe = nxt[1] - prev[1], nxt[0] - prev[0]
        ab_length = math.hypot(abn, abe)
        if ab_length >= 1.0e-6:
            abn, abe = abn / ab_length, abe / ab_length
            self._leg = (prev, nxt, abn, abe, ab_length)
            return abn, abe, ab_length
        abn, abe = nxt[1] - self.y, nxt[0] - self.x
        length = math.hypot(abn, abe)
        if length < 1.0e-6:
            abn, abe, length = self._cos_chi, self._sin_chi, 1.0
        return abn / length, abe / length, ab_length

    def _track_nu(
        self, vn: float, ve: float, abn: float, abe: float, crosstrack: float, dt: float
    ) -> float:
        """Nu on the track: the capture angle (at most 45 deg) plus the cross-track
        integrator plus the angle between the velocity and the leg."""
        nu2 = math.atan2(vn * abe - ve * abn, vn * abn + ve * abe)
        l1 = self.l1
        sine_nu1 = crosstrack / (l1 if l1 > 0.1 else 0.1)
        # Limit sine of Nu1 to provide a controlled track capture angle of 45 deg.
        if sine_nu1 > _CAPTURE_SINE:
            sine_nu1 = _CAPTURE_SINE
        elif sine_nu1 < -_CAPTURE_SINE:
            sine_nu1 = -_CAPTURE_SINE
        nu1 = math.asin(sine_nu1)
        gain = self._xtrack_gain
        if gain <= 0:
            self._xtrack_i = 0.0
        elif -_XTRACK_I_BAND < nu1 < _XTRACK_I_BAND:
            xi = self._xtrack_i + nu1 * gain * dt
            self._xtrack_i = (
                _XTRACK_I_LIMIT
                if xi > _XTRACK_I_LIMIT
                else (-_XTRACK_I_LIMIT if xi < -_XTRACK_I_LIMIT else xi)
            )
        return nu1 + self._xtrack_i + nu2

    def loiter_demand(self, centre: tuple[float, float], radius: float, direction: int) -> float:
        """Turn-rate demand (rad/s, unclipped) to circle ``centre`` (direction +1 clockwise).

        ``AP_L1_Control::update_loiter`` (no altitude scaling of the radius).
        """
        g = self.guidance
        omega = _TWO_PI / g.period
        kx = omega * omega
        kv = 2.0 * g.damping * omega
        v = max(self.speed, 1.0)
        sin_chi, cos_chi = self._sin_chi, self._cos_chi
        vn, ve = v * cos_chi, v * sin_chi
        an, ae = self.y - centre[1], self.x - centre[0]
        a_len = math.hypot(an, ae)
        if a_len > 0.1:
            un, ue = an / a_len, ae / a_len
        else:
            un, ue = cos_chi, sin_chi
        xtrack_vel_cap = un * ve - ue * vn  # A_air_unit % v
        ltrack_vel_cap = -(vn * un + ve * ue)
        nu = math.atan2(xtrack_vel_cap, ltrack_vel_cap)
        nu = self._prevent_indecision(nu, centre)
        self._last_nu = nu
        nu = min(math.pi / 2, max(-math.pi / 2, nu))
        lat_acc_cap = self.k_l1 * v * v / self.l1 * math.sin(nu)
        xtrack_vel_circ = -ltrack_vel_cap
        xtrack_err_circ = a_len - radius
        lat_acc_pd = xtrack_err_circ * kx + xtrack_vel_circ * kv
        vel_tangent = xtrack_vel_cap * direction
        if ltrack_vel_cap < 0.0 and vel_tangent < 0.0:
            lat_acc_pd = max(lat_acc_pd, 0.0)
        lat_acc_ctr = vel_tangent * vel_tangent / max(0.5 * radius, radius + xtrack_err_circ)
        lat_acc_circ = direction * (lat_acc_pd + lat_acc_ctr)
        if xtrack_err_circ > 0.0 and direction * lat_acc_cap < direction * lat_acc_circ:
            lat_acc = lat_acc_cap
            self.circling = False
        else:
            lat_acc = lat_acc_circ
            self.circling = True
        return lat_acc / v

    def _prevent_indecision(self, nu: float, target: tuple[float, float]) -> float:
        # AP_L1_Control::_prevent_indecision: keep the last turn direction when pointing
        # away from the target and the sign of Nu flips.
        last = self._last_nu
        if abs(nu) > _NU_LIMIT and abs(last) > _NU_LIMIT and nu * last < 0.0:
            bearing = math.atan2(target[0] - self.x, target[1] - self.y)
            off = (bearing - self.chi + math.pi) % _TWO_PI - math.pi
            if abs(off) > _INDECISION_BEARING:
                return last
        return nu

    # -- the vehicle ---------------------------------------------------------------

    def advance(self, demand: float, dt: float) -> None:
        """Fly dt seconds with this turn-rate demand (rad/s).

        The demand is clipped to the vehicle's turn rate and reached through the roll
        lag ``rate' = (demand - rate) / tau``, solved exactly over the step; the
        position follows the arc of the step's mean turn rate.
        """
        u_max = self.u_max
        u = u_max if demand > u_max else (-u_max if demand < -u_max else demand)
        tau = self.guidance.roll_tau
        if tau > 0.0:
            if dt != self._lag_dt:
                self._lag_dt = dt
                self._decay = math.exp(-dt / tau)
                self._lag_gain = tau * (1.0 - self._decay)
            turned = u * dt + (self.rate - u) * self._lag_gain
            self.rate = u + (self.rate - u) * self._decay
        else:
            turned = u * dt
            self.rate = u
        # The arc of length V dt turning by `turned`: its chord 2 R sin(turned / 2) along the
        # mid heading (this form keeps full precision on nearly straight steps).
        half = 0.5 * turned
        d = self.speed * dt
        chord = d if -1e-12 < half < 1e-12 else d * math.sin(half) / half
        chi_mid = self._chi + half
        self.x += chord * math.sin(chi_mid)
        self.y += chord * math.cos(chi_mid)
        chi1 = (self._chi + turned) % _TWO_PI
        self._chi, self._sin_chi, self._cos_chi = chi1, math.sin(chi1), math.cos(chi1)

    def waypoint_step(self, prev: tuple[float, float], nxt: tuple[float, float], dt: float) -> None:
        """One control step on the leg prev->nxt: the L1 demand, then dt of flight."""
        self.advance(self.waypoint_demand(prev, nxt, dt), dt)


@dataclass(frozen=True, eq=False)
class FlownPath:
    """A flown waypoint list.

    Samples: ``times`` (s), ``positions`` (m, local, (k, 2)), ``headings`` (deg,
    compass), ``turn_rates`` (deg/s, positive clockwise). Per waypoint: ``miss_m``
    (closest approach, m; nan if never made current), ``closest_time_s`` (when),
    ``completed_by`` ("radius", "finish_line", or "" if not completed),
    ``acceptance_m`` (the acceptance distance it was flown with).
    """

    times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    turn_rates: np.ndarray
    miss_m: np.ndarray
    closest_time_s: np.ndarray
    completed_by: tuple[str, ...]
    acceptance_m: np.ndarray

    @property
    def length(self) -> float:
        """Flown distance, m."""
        if len(self.positions) < 2:
            return 0.0
        return float(np.hypot(*np.diff(self.positions, axis=0).T).sum())

    @property
    def completed(self) -> bool:
        """Whether every waypoint was completed."""
        return all(self.completed_by)

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0


def fly(
    waypoints: np.ndarray,
    start: tuple[float, float],
    heading_deg: float,
    speed: float,
    max_turn_rate_deg: float,
    guidance: Guidance = DEFAULT_GUIDANCE,
    acceptance: np.ndarray | float = 0.0,
    wp_radius: float | None = None,
    dt: float = NAV_DT,
    max_time: float | None = None,
) -> FlownPath:
    """Fly ``waypoints`` ((n, 2), local m, the mission's NAV items in order) from ``start``.

    Leg by leg as ArduPlane does (``Plane::verify_nav_wp``): the first leg from the
    start, then from each item to the next. Item k is done within its acceptance
    distance (``acceptance[k]`` = its param2, or 0 for ``turn_distance(wp_radius,
    next turn)``; ``wp_radius`` defaults to the guidance's) or past its finish line,
    checked once per step as the autopilot checks once per navigation cycle. Stops
    when the last item is done or at ``max_time`` (default: twice the polyline's
    flying time plus ten minutes). Every item's closest approach (on the flown
    chords, not only at the samples) is measured while it is current and on until
    the distance grows again after it is done.
    """
    pts = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    n = len(pts)
    if wp_radius is None:
        wp_radius = guidance.wp_radius
    origin = (float(start[0]), float(start[1]))
    targets = [(float(p[0]), float(p[1])) for p in pts]
    acc_used = _acceptance_distances(guidance, origin, targets, acceptance, wp_radius, speed)
    follower = L1Follower(guidance, speed, max_turn_rate_deg, start[0], start[1], heading_deg)
    if max_time is None:
        poly = np.vstack([np.asarray(start, dtype=float)[None, :], pts])
        max_time = 2.0 * float(np.hypot(*np.diff(poly, axis=0).T).sum()) / speed + 600.0
    steps_max = math.ceil(max_time / dt)
    log = _Log.begin(follower, n)
    k = _fly_items(follower, log, targets, acc_used.tolist(), steps_max, dt)
    # Past the last item: on along its leg only to finish measuring it.
    if k >= n and log.trailing >= 0:
        a_pt = targets[n - 2] if n > 1 else origin
        _trail_on(follower, log, a_pt, targets, steps_max, dt)
    samples = np.array(log.samples, dtype=float)
    return FlownPath(
        times=samples[:, 0].copy(),
        positions=np.ascontiguousarray(samples[:, 1:3]),
        headings=np.degrees(samples[:, 3]) % 360.0,
        turn_rates=np.degrees(samples[:, 4]),
        miss_m=log.miss,
        closest_time_s=log.miss_t,
        completed_by=tuple(log.how),
        acceptance_m=acc_used,
    )


def _acceptance_distances(
    guidance: Guidance,
    origin: tuple[float, float],
    targets: list[tuple[float, float]],
    acceptance: np.ndarray | float,
    wp_radius: float,
    speed: float,
) -> np.ndarray:
    """Each item's acceptance distance, m: its param2, or the turn distance of its turn."""
    n = len(targets)
    acc_in = np.broadcast_to(np.asarray(acceptance, dtype=float), (n,))
    turns = [
        next_turn_angle(
            targets[j - 1] if j else origin,
            targets[j],
            targets[j + 1] if j + 1 < n else None,
        )
        for j in range(n)
    ]
    return np.array(
        [guidance.acceptance(float(acc_in[j]), wp_radius, speed, turns[j]) for j in range(n)]
    )


@dataclass(eq=False)
class _Log:
    """What a flight records: the samples, per item its closest approach (m), when (s) and
    how it was completed, the steps flown, and the item still measured after it is done."""

    samples: list[tuple[float, float, float, float, float]]  # t, x, y, heading, turn rate
    miss: np.ndarray
    miss_t: np.ndarray
    how: list[str]
    step: int = 0
    trailing: int = -1

    @classmethod
    def begin(cls, follower: L1Follower, n: int) -> _Log:
        start = (0.0, follower.x, follower.y, follower.chi, follower.rate)
        return cls([start], np.full(n, np.nan), np.full(n, np.nan), [""] * n)


def _fly_items(
    follower: L1Follower,
    log: _Log,
    targets: list[tuple[float, float]],
    acc: list[float],
    steps_max: int,
    dt: float,
) -> int:
    """Fly the items in order, at most ``steps_max`` steps; the item current at the end."""
    n = len(targets)
    x, y = follower.x, follower.y
    miss, miss_t, how, samples = log.miss, log.miss_t, log.how, log.samples
    prev = (x, y)
    k, step, t = 0, 0, 0.0
    if n:
        miss[0] = math.hypot(x - targets[0][0], y - targets[0][1])
        miss_t[0] = 0.0
    trailing = -1  # an item done but still measured until its distance grows (see _trail)
    reach = follower.speed * dt  # no point of a step is nearer a target than its end minus this
    d = math.hypot(x - targets[0][0], y - targets[0][1]) if n else 0.0
    while k < n:
        nxt = targets[k]
        # Plane::verify_nav_wp: update_waypoint gives this cycle's demand, then the item is
        # checked; a new item is steered for from the next cycle, one item per cycle.
        demand = follower.waypoint_demand(prev, nxt, dt)
        if d <= acc[k]:
            how[k] = "radius"
        elif past_finish_line(x, y, prev, nxt):
            how[k] = "finish_line"
        if how[k]:
            trailing = k
            prev = nxt  # Plane::set_next_WP: prev_WP_loc = next_WP_loc
            k += 1
            if k >= n:
                break
            nxt = targets[k]
            d = math.hypot(x - nxt[0], y - nxt[1])
            miss[k] = d
            miss_t[k] = t
        if step >= steps_max:
            break
        follower.advance(demand, dt)
        step += 1
        x0, y0 = x, y
        x, y = follower.x, follower.y
        t = step * dt
        samples.append((t, x, y, follower.chi, follower.rate))
        d = math.hypot(x - nxt[0], y - nxt[1])
        if d - reach < miss[k]:
            ds, f = segment_distance(nxt, x0, y0, x, y)
            if ds < miss[k]:
                miss[k] = ds
                miss_t[k] = t - dt + f * dt
        if trailing >= 0:
            trailing = _trail(miss, miss_t, trailing, targets[trailing], x0, y0, x, y, t, dt)
    log.step, log.trailing = step, trailing
    return k


def _trail_on(
    follower: L1Follower,
    log: _Log,
    a_pt: tuple[float, float],
    targets: list[tuple[float, float]],
    steps_max: int,
    dt: float,
) -> None:
    """After the last item: fly on along its leg (not recorded) until the item still
    measured stops coming closer."""
    x, y = follower.x, follower.y
    step, trailing = log.step, log.trailing
    while trailing >= 0 and step < steps_max:
        follower.waypoint_step(a_pt, targets[-1], dt)
        step += 1
        x0, y0 = x, y
        x, y = follower.x, follower.y
        t = step * dt
        trailing = _trail(log.miss, log.miss_t, trailing, targets[trailing], x0, y0, x, y, t, dt)
    log.step, log.trailing = step, trailing


def _trail(
    miss: np.ndarray,
    miss_t: np.ndarray,
    j: int,
    p: tuple[float, float],
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    t: float,
    dt: float,
) -> int:
    """Measure item j (done) on one more step; return j, or -1 once moving away from it (the
    closest approach usually comes just after entering the acceptance circle)."""
    d, f = segment_distance(p, x0, y0, x1, y1)
    if d < miss[j]:
        miss[j] = d
        miss_t[j] = t - dt + f * dt
    return j if f >= 1.0 else -1


def deviation_from(path: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) of each point of ``path`` to the polyline (vectorised over segments)."""
    a = polyline[:-1]
    d = np.diff(polyline, axis=0)
    d2 = np.einsum("ij,ij->i", d, d)
    rel = path[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("pij,ij->pi", rel, d) / np.where(d2 > 0, d2, 1.0), 0.0, 1.0)
    off = rel - t[:, :, None] * d[None, :, :]
    return np.sqrt(np.einsum("pij,pij->pi", off, off)).min(axis=1)


def segment_distance(
    p: tuple[float, float], x0: float, y0: float, x1: float, y1: float
) -> tuple[float, float]:
    """Distance from p to the segment (x0, y0)-(x1, y1), and the fraction along it of the
    closest point."""
    sx, sy = x1 - x0, y1 - y0
    s2 = sx * sx + sy * sy
    if s2 <= 0.0:
        return math.hypot(p[0] - x0, p[1] - y0), 1.0
    f = ((p[0] - x0) * sx + (p[1] - y0) * sy) / s2
    f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
    return math.hypot(p[0] - x0 - f * sx, p[1] - y0 - f * sy), f
