"""The demo's flight on real SITL firmware (``mavplan demo --firmware DIR``).

One firmware process per planned vehicle (:class:`sitl_firmware.FirmwareFleet`), the
missions and the fence uploaded and started the way ``mavplan upload --fence --start``
does it, the flight recorded from each firmware's own telemetry on its second port
(:mod:`groundstation.firmware_flight`), and the report built from that telemetry alone:
per task the closest approach of the flown GLOBAL_POSITION_INT track (interpolated
between samples) against the item's acceptance radius and whether the firmware said
MISSION_ITEM_REACHED, the clearance to every zone, any sample inside a zone, the turn
rate from the velocity's course.
"""

from __future__ import annotations

import itertools
import math
import time
from pathlib import Path

import numpy as np
from shapely import LineString, Point, Polygon, points

from groundstation.demo_report import (
    Breach,
    FlightPart,
    FlownTrack,
    TaskVisit,
    VehicleReport,
    _flight_seconds,
    _length,
    _upload,
)
from groundstation.fence import fence_items
from groundstation.firmware_flight import FlightRecorder, Recording, turn_rate
from groundstation.plan_output import vehicle_missions, waypoints_name, zones_latlon
from groundstation.targets import UploadTarget
from groundstation.upload import raise_for_failures
from mavproto.items import Command
from planner.scenario import Scenario
from sitl_firmware import FirmwareFleet, find_firmware
from sitl_firmware.detect import ARDUPILOT
from sitl_firmware.params import bank_limit_unheld
from sitl_firmware.scenario import scenario_specs

# ArduPilot's mission protocol times out in wall-clock-like steps (1 s re-request, 8 s
# cancel) that SITL scales: x10 leaves 0.1 s / 0.8 s. PX4 drops a transfer after 5
# simulated seconds and re-requests every 0.25 (MavlinkMissionManager), which at x8 on two
# busy cores lost every upload here (x4: none in 6): PX4 flies at x4.
DEFAULT_SPEEDUP = {"ardupilot": 10.0, "px4": 4.0}
TAKEOFF_SIM_S = 120.0  # simulated s a takeoff and climb may add to the plan's flight
HOME_RADIUS_M = 250.0  # RTL followed until this close to home (ArduPlane loiters there)
RTL_SIM_S = 180.0  # ... or this long after the last waypoint
# The firmware limits bank (ROLL_LIMIT_DEG / FW_R_LIM = atan(V w / g)), not turn rate: the
# same bank turns faster below cruise airspeed. The turn rate is judged with this margin.
TURN_RATE_MARGIN = 0.15


def fly_on_firmware(
    scenario,
    result,
    plans,
    out: Path,
    firmware_dir,
    speedup,
    echo,
    seconds,
    *,
    show_progress: bool = True,
    defaults=None,
):
    """Start, upload, start, fly and record; (reports, tracks, who flew) as the simulator's
    ``_fly`` returns them."""
    firmware = find_firmware(firmware_dir)
    speedup = DEFAULT_SPEEDUP[firmware.kind] if speedup is None else speedup
    planned = {p.vehicle.id for p in plans}
    specs = [s for s in scenario_specs(scenario, firmware) if s.vehicle in planned]
    by_id = {p.vehicle.id: p for p in plans}
    missions = vehicle_missions(result, scenario)
    fence = tuple(fence_items(zones_latlon(scenario)))
    shift = 0 if firmware.kind == ARDUPILOT else 1  # PX4 holds no home at seq 0
    t0 = time.perf_counter()
    with FirmwareFleet(firmware, specs, speedup=speedup, defaults=defaults) as fleet:
        seconds["boot"] = time.perf_counter() - t0
        echo(
            f"started {len(specs)} {firmware.label()} firmware vehicles from {firmware.root} "
            f"(ready to arm in {seconds['boot']:.1f} s): "
            + ", ".join(f"{v.spec.vehicle} on {v.connection}" for v in fleet.vehicles)
        )
        recorders = [FlightRecorder(v.check_connection, v.spec.sysid) for v in fleet.vehicles]
        try:
            done_at = _upload_and_fly(
                fleet, recorders, scenario, result, missions, fence, out, shift, speedup,
                echo, seconds, show_progress,
            )  # fmt: skip
        finally:
            recordings = [r.stop() for r in recorders]
    flown = [
        _vehicle_report(
            scenario,
            by_id[spec.vehicle],
            rec.until(end),
            missions[spec.vehicle],
            shift,
            firmware.kind,
        )
        # a fleet keeps the specs' order
        for spec, rec, end in zip(specs, recordings, done_at, strict=True)
    ]
    return [r for r, _ in flown], [t for _, t in flown], f"{firmware.label()} firmware", speedup


def _upload_and_fly(
    fleet, recorders, scenario, result, missions, fence, out, shift, speedup, echo, seconds,
    show_progress,
) -> list:  # fmt: skip
    """Upload with the fence, verified, and start every vehicle; wait until each is done
    (the simulated time it was, per vehicle)."""
    targets = [
        UploadTarget(
            vehicle=v.spec.vehicle,
            connection=v.connection,
            items=tuple(missions[v.spec.vehicle]),
            system_id=v.spec.sysid,
            fence=fence or None,
            source=str(out / waypoints_name(v.spec.vehicle)),
        )
        for v in fleet.vehicles
    ]
    t0 = time.perf_counter()
    raise_for_failures(_upload(targets, show_progress))
    seconds["upload"] = time.perf_counter() - t0
    echo(
        f"uploaded and verified {len(targets)} missions with a {len(fence)}-item fence "
        f"in {seconds['upload']:.2f} s; flying on the firmware at x{speedup:g}"
    )
    t0 = time.perf_counter()
    goals = [_Goal(scenario, missions[v.spec.vehicle], shift, v.spec.home) for v in fleet.vehicles]
    done_at = _wait_flown(recorders, goals, _wall_timeout(result, speedup), echo, show_progress)
    seconds["fly"] = time.perf_counter() - t0
    return done_at


class _Goal:
    """When one vehicle's flight is over: its last waypoint reached, then (RTL) home or
    (land) on the ground, disarmed."""

    def __init__(self, scenario: Scenario, items, shift: int, home) -> None:
        seqs = [it.seq for it in items[1:] if it.command == Command.NAV_WAYPOINT]
        self.last = (seqs[-1] - shift) if seqs else -1
        self.end = scenario.mission.end
        self.home = scenario.frame.to_local(home[0], home[1])
        self.scenario = scenario

    def done(self, rec: Recording) -> bool:
        if rec.disarmed_at is not None:  # landed (auto disarm) or never flew
            return True
        t_last = rec.reached.get(self.last)
        if t_last is None:
            return False
        if self.end not in ("rtl", "land") or rec.now - t_last >= RTL_SIM_S:
            return True
        if self.end == "land":
            return False
        if not rec.t:
            return False
        x, y = self.scenario.frame.to_local(rec.lat[-1], rec.lon[-1])
        return math.hypot(float(x) - self.home[0], float(y) - self.home[1]) < HOME_RADIUS_M


def _wait_flown(recorders, goals, timeout: float, echo, show_progress: bool) -> list:
    """Wait until every vehicle is done; per vehicle the simulated time it was done at
    (None: not within ``timeout`` wall s)."""
    deadline = time.monotonic() + timeout
    next_line = time.monotonic() + 15.0
    done_at: list[float | None] = [None] * len(goals)
    while time.monotonic() < deadline:
        snaps = [r.snapshot() for r in recorders]
        for k, (g, snap) in enumerate(zip(goals, snaps, strict=True)):
            if done_at[k] is None and g.done(snap):
                done_at[k] = snap.now
        if all(d is not None for d in done_at):
            return done_at
        if show_progress and time.monotonic() >= next_line:
            echo(
                "flying: "
                + ", ".join(f"sysid {s.sysid} item {s.current} at t={s.now:.0f} s" for s in snaps)
            )
            next_line += 15.0
        time.sleep(0.2)
    return done_at


def _flight_sim_seconds(result) -> float:
    return _flight_seconds(result) + TAKEOFF_SIM_S + RTL_SIM_S


def _wall_timeout(result, speedup: float) -> float:
    return 2.0 * _flight_sim_seconds(result) / speedup + 60.0


# -- the report, from the telemetry alone --------------------------------------------------


def _vehicle_report(scenario: Scenario, plan, rec: Recording, items, shift: int, kind: str):
    t, lat, lon = rec.arrays()
    t0 = rec.armed_at if rec.armed_at is not None else (float(t[0]) if len(t) else 0.0)
    t = t - t0
    if len(t):
        x, y = scenario.frame.to_local(lat, lon)
        xy = np.column_stack([np.atleast_1d(x), np.atleast_1d(y)])
    else:
        xy = np.zeros((0, 2))
    reached = {seq + shift: when - t0 for seq, when in rec.reached.items()}
    waypoint_seqs = [it.seq for it in items[1:] if it.command == Command.NAV_WAYPOINT]
    t_last = reached.get(waypoint_seqs[-1]) if waypoint_seqs else None
    split = int(np.searchsorted(t, t_last, side="right")) if t_last is not None else len(t)
    mission_xy, rtl_xy = xy[:split], xy[max(split - 1, 0) :] if t_last is not None else xy[:0]
    visits = _visits(scenario, plan, t, xy, reached, items, TaskVisit)
    times = [v.time_s for v in visits]
    line = LineString(mission_xy) if len(mission_xy) >= 2 else None
    clearance = {
        z.id: float(Polygon(z.polygon).distance(line)) if line is not None else math.nan
        for z in scenario.zones
    }
    breaches = _breaches(scenario, t, xy, t_last)
    rate = turn_rate(t, np.asarray(rec.course))
    # The turn rate is the planned track's: judged from the first waypoint after NAV_TAKEOFF
    # (a runway roll, the climb-out and the turn back onto the track are the autopilot's own:
    # the planner does not model them) to the last waypoint, at half the cruise speed or more.
    joined = reached.get(2, math.inf) if scenario.mission.takeoff else 0.0
    flying = (np.asarray(rec.speed) > 0.5 * plan.vehicle.speed) & (t >= joined)
    mission_rate = np.abs(rate[:split][flying[:split]]) if len(rate) else np.zeros(0)
    report = VehicleReport(
        vehicle=plan.vehicle.id,
        system_id=rec.sysid,
        tasks=tuple(plan.task_ids),
        visits=tuple(visits),
        in_order=all(v.reached for v in visits)
        and all(a < b for a, b in itertools.pairwise(times)),
        finished=t_last is not None,
        planned_length_m=float(plan.waypoint_length),
        flown_length_m=_length(mission_xy),
        rtl_length_m=_length(rtl_xy),
        clearance_m=clearance,
        breaches=tuple(sorted(breaches, key=lambda b: b.time_s)),
        max_turn_rate=float(mission_rate.max()) if len(mission_rate) else 0.0,
        turn_rate_limit=plan.vehicle.max_turn_rate,
        planned_flown_length_m=plan.flight.length_m if plan.flight is not None else math.nan,
        planned_clearance_m=plan.flight.clearance_m if plan.flight is not None else math.nan,
        turn_rate_margin=TURN_RATE_MARGIN,
        turn_rate_unheld=bank_limit_unheld(plan.vehicle, kind) or "",
        lands=scenario.mission.end == "land",
        landed_m=_landed_m(rec, items, xy, scenario),
    )
    t_split = float(t_last) if t_last is not None else float(t[-1]) if len(t) else 0.0
    shown = np.where(np.asarray(rec.speed) > 0.5 * plan.vehicle.speed, rate, np.nan)
    flown = FlownTrack(plan.vehicle.id, mission_xy, rtl_xy, t_split, t, shown)
    return report, flown


def _breaches(scenario: Scenario, t: np.ndarray, xy: np.ndarray, t_last) -> list:
    """Every entry into a zone seen in the telemetry (a sample inside it), typed by the part
    of the flight: the mission up to its last waypoint, the way home or landing after."""
    breaches = []
    for z in scenario.zones:
        inside = Polygon(z.polygon).contains(points(xy)) if len(xy) else np.zeros(0, bool)
        for k in np.flatnonzero(inside[1:] & ~inside[:-1]) + 1 if len(inside) > 1 else []:
            part = FlightPart.MISSION if t_last is None or t[k] <= t_last else FlightPart.RTL
            breaches.append(Breach(z.id, part, float(t[k])))
        if len(inside) and inside[0]:
            breaches.append(Breach(z.id, FlightPart.MISSION, float(t[0])))
    return breaches


def _landed_m(rec: Recording, items, xy: np.ndarray, scenario: Scenario) -> float:
    """How far from the NAV_LAND point the vehicle was when it disarmed (nan: it did not)."""
    land = [it for it in items if it.command == Command.NAV_LAND]
    if not land or rec.disarmed_at is None or not len(xy):
        return math.nan
    x, y = scenario.frame.to_local(land[-1].x, land[-1].y)
    return float(math.hypot(xy[-1][0] - float(x), xy[-1][1] - float(y)))


def _visits(scenario, plan, t, xy, reached, items, TaskVisit) -> list:
    """Per planned task: the closest approach of the flown track while the vehicle flew
    toward it (from the previous task's item reached to this one's, plus a margin), and
    whether the firmware reported its item reached."""
    offset = 1 if scenario.mission.takeoff else 0
    planned = plan.flight.tasks if plan.flight is not None else ()
    visits, start = [], 0.0
    for k, (j, row) in enumerate(zip(plan.task_indices, plan.task_waypoint_indices, strict=True)):
        task = scenario.tasks[j]
        seq = row + offset
        end = reached.get(seq, math.inf) + 5.0
        window = (t >= start) & (t <= end)
        closest, when = math.inf, math.nan
        if window.sum() >= 2:
            seg = xy[window]
            d = np.hypot(*(seg - np.asarray(task.position)).T)
            i = int(np.argmin(d))
            closest = float(LineString(seg).distance(Point(task.position)))
            when = float(t[window][i])
        visits.append(
            TaskVisit(
                task.id,
                seq,
                seq in reached,
                closest,
                items[seq].param2,
                time_s=when,
                planned_miss_m=planned[k].miss_m if planned else math.nan,
                planned_time_s=planned[k].time_s if planned else math.nan,
            )
        )
        if seq in reached:
            start = reached[seq]
    return visits
