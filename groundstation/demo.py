"""The whole job end to end: plan the paper's scenario, upload, fly, report.

:func:`run_demo` plans ``paper-4x12`` (shipped as package data), writes the
plan's files, starts one simulated ArduPilot per vehicle with tasks on free
UDP ports in this process, uploads every mission and the no-fly zones as a
FENCE in parallel (verified by download), starts the missions, flies them
faster than real time with the paper's kinematic model under ArduPlane's L1
guidance (:mod:`planner.tracks.flight`, the model the plan's flight check flies), and
reports per vehicle: tasks reached in order and how close (beside what the
plan's flight check predicted), flown length, the minimum clearance to every
zone and any breach. Everything goes under the output
directory: the plan files, ``flown.png`` (flown tracks over the plan, and each
vehicle's turn rate over time against its limit, as the paper's Fig. 7) and
``report.json``.

The flight is split at the last waypoint: the *mission* part is what was
planned; the *RTL* part after it (``mission.end: rtl``) is the autopilot's own
straight line home, which the plan does not route around zones unless the
scenario asks for ``return_home``. Both are checked; a breach in either is
reported, but only the mission part decides whether the demo succeeded.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from shapely import LineString, Point, Polygon

from groundstation.fence import fence_items
from groundstation.plan_output import (
    vehicle_missions,
    waypoints_name,
    write_plan_outputs,
    zones_latlon,
)
from groundstation.upload import UploadOptions, UploadTarget, raise_for_failures, upload_all
from mavproto.items import Command
from planner.errors import MavplanError
from planner.load import load_scenario
from planner.pipeline import plan_scenario
from planner.plan_result import PlanResult
from planner.scenario import Scenario
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import SimVehicle, VehicleConfig

DEMO_DIR = "mavplan-demo"
SCENARIO_FILE = "paper-4x12.yaml"
WALL_FLIGHT_S = 4.0  # aim: the longest flight takes about this long on the wall clock


class DemoFailed(MavplanError):
    """The demo ran but a vehicle did not fly its mission as planned."""


@dataclass(frozen=True)
class TaskVisit:
    task: str
    seq: int  # mission item on the task
    reached: bool
    closest_m: float  # closest approach of the flown track, m
    radius_m: float  # acceptance radius of the item
    time_s: float = math.nan  # when the closest approach was, simulated s
    planned_miss_m: float = math.nan  # the plan's flight check: closest approach, m
    planned_time_s: float = math.nan  # the plan's flight check: when, s


@dataclass(frozen=True)
class VehicleReport:
    vehicle: str
    system_id: int
    tasks: tuple[str, ...]  # planned order
    visits: tuple[TaskVisit, ...]
    in_order: bool
    finished: bool
    planned_length_m: float  # waypoint polyline, start to last waypoint
    flown_length_m: float  # mission part of the flight
    rtl_length_m: float  # after the last waypoint
    clearance_m: dict[str, float]  # zone id -> min distance of the mission part (0: inside)
    breaches: tuple[str, ...]  # "zone D (rtl, t=1000 s)", from the vehicle's own fence check
    max_turn_rate: float  # deg/s, |flown|
    turn_rate_limit: float  # deg/s
    planned_flown_length_m: float = math.nan  # the plan's flight check, start to last waypoint
    planned_clearance_m: float = math.nan  # the plan's flight check: min over the zones

    @property
    def disagreement_m(self) -> float:
        """Largest |flown - planned| closest approach over the tasks, m."""
        return max(
            (abs(v.closest_m - v.planned_miss_m) for v in self.visits),
            default=0.0,
        )

    @property
    def all_tasks_reached(self) -> bool:
        return all(v.reached and v.closest_m <= v.radius_m for v in self.visits) and self.in_order

    @property
    def mission_breaches(self) -> tuple[str, ...]:
        return tuple(b for b in self.breaches if "(mission" in b)

    @property
    def ok(self) -> bool:
        return (
            self.finished
            and self.all_tasks_reached
            and not self.mission_breaches
            and self.max_turn_rate <= self.turn_rate_limit + 1e-6
        )


@dataclass
class DemoReport:
    scenario: str
    out_dir: Path
    vehicles: list[VehicleReport]
    speedup: float
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return bool(self.vehicles) and all(v.ok for v in self.vehicles)

    def lines(self) -> list[str]:
        """The per-vehicle report, one paragraph per vehicle, as printed."""
        out = []
        for v in self.vehicles:
            reached = sum(1 for t in v.visits if t.reached and t.closest_m <= t.radius_m)
            order = "in order" if v.in_order else "OUT OF ORDER"
            closest = ", ".join(
                f"task {t.task} {t.closest_m:.0f} m (plan {t.planned_miss_m:.0f})" for t in v.visits
            )
            clear = ", ".join(f"{z} {d / 1000:.2f} km" for z, d in v.clearance_m.items())
            out.append(
                f"vehicle {v.vehicle} (sysid {v.system_id}): {reached}/{len(v.visits)} tasks "
                f"reached {order} [{' -> '.join(v.tasks)}]; closest: {closest}"
            )
            out.append(
                f"  flown {v.flown_length_m / 1000:.1f} km (planned "
                f"{v.planned_length_m / 1000:.1f} km) + {v.rtl_length_m / 1000:.1f} km RTL; "
                f"max turn rate {v.max_turn_rate:.2f} of {v.turn_rate_limit:g} deg/s"
            )
            out.append(f"  min clearance of the mission part: {clear}")
            out.append(
                f"  plan's flight check: {v.planned_flown_length_m / 1000:.1f} km, closest "
                f"approaches within {v.disagreement_m:.1f} m of the flight's"
            )
            out.append(f"  breaches: {', '.join(v.breaches) if v.breaches else 'none'}")
        verdict = "every vehicle reached all its tasks" if self.ok else "NOT every vehicle"
        out.append(
            f"demo {'OK' if self.ok else 'FAILED'}: {verdict}; files in {self.out_dir}/ "
            f"({self.seconds.get('total', 0):.1f} s, flight speed-up x{self.speedup:.0f})"
        )
        return out


def paper_scenario_path(stack: ExitStack) -> Path:
    """The shipped paper-4x12 scenario (package data, else the source tree's missions/)."""
    try:
        resource = resources.files("groundstation.data").joinpath(SCENARIO_FILE)
        if resource.is_file():
            return stack.enter_context(resources.as_file(resource))
    except (ModuleNotFoundError, FileNotFoundError):
        pass
    fallback = Path(__file__).resolve().parents[1] / "missions" / SCENARIO_FILE
    if fallback.is_file():
        return fallback
    raise MavplanError(f"demo: cannot find {SCENARIO_FILE} (package data groundstation.data)")


def run_demo(
    out_dir: str | Path = DEMO_DIR,
    *,
    scenario_path: str | Path | None = None,
    speedup: float | None = None,
    echo: Callable[[str], None] = print,
    show_progress: bool = True,
) -> DemoReport:
    """Plan, upload, fly and report; write everything under ``out_dir``. Never raises for a
    vehicle that flew badly (see :attr:`DemoReport.ok`); raises MavplanError if a stage fails.
    """
    t_start = time.perf_counter()
    seconds: dict[str, float] = {}
    out = Path(out_dir)
    with ExitStack() as stack:
        path = Path(scenario_path) if scenario_path else paper_scenario_path(stack)
        scenario = load_scenario(path)
        echo(
            f"planning {scenario.name}: {len(scenario.vehicles)} vehicles, "
            f"{len(scenario.tasks)} tasks, {len(scenario.zones)} no-fly zones"
        )
        result = plan_scenario(scenario)
        write_plan_outputs(result, scenario, out)
    seconds["plan"] = time.perf_counter() - t_start
    plans = [p for p in result.vehicles if p.has_tasks]
    if not plans:
        raise DemoFailed(f"demo: the plan of {scenario.name} gives no vehicle a task")
    missions = vehicle_missions(result, scenario)
    fence = tuple(fence_items(zones_latlon(scenario)))
    if speedup is None:
        speedup = _speedup_for(scenario, result)
    configs = [_vehicle_config(scenario, p.vehicle.id, speedup) for p in plans]

    with Fleet(len(plans), base_port=None, config=configs) as fleet:
        echo(
            f"started {len(plans)} simulated ArduPilot vehicles on UDP ports "
            f"{', '.join(str(p) for p in fleet.ports)}"
        )
        targets = [
            UploadTarget(
                vehicle=p.vehicle.id,
                connection=fleet.connection(k),
                items=tuple(missions[p.vehicle.id]),
                system_id=k,
                fence=fence or None,
                source=str(out / waypoints_name(p.vehicle.id)),
            )
            for k, p in enumerate(plans, start=1)
        ]
        with fleet.lock:
            # ArduPlane flies AUTO only when armed: the pilot arms before the upload starts it.
            for vehicle in fleet.vehicles:
                vehicle.arm(time.monotonic())
        t0 = time.perf_counter()
        outcomes = upload_all(targets, UploadOptions(start=True), show_progress=show_progress)
        raise_for_failures(outcomes)
        seconds["upload"] = time.perf_counter() - t0
        echo(
            f"uploaded and verified {len(targets)} missions with a {len(fence)}-item fence "
            f"in {seconds['upload']:.2f} s; flying at x{speedup:g}"
        )
        t0 = time.perf_counter()
        fleet.wait_for(
            lambda f: all(v.finished for v in f.vehicles), timeout=_wall_timeout(result, speedup)
        )
        seconds["fly"] = time.perf_counter() - t0
        with fleet.lock:
            flown = [
                _vehicle_report(scenario, p, fleet.vehicle(k), missions[p.vehicle.id])
                for k, p in enumerate(plans, start=1)
            ]
            rates = [
                (fleet.vehicle(k).track.t, fleet.vehicle(k).track.turn_rate)
                for k in range(1, len(plans) + 1)
            ]
    reports = [f[0] for f in flown]
    t0 = time.perf_counter()
    _write_flown_png(out / "flown.png", scenario, result, plans, flown, rates)
    seconds["report"] = time.perf_counter() - t0
    seconds["total"] = time.perf_counter() - t_start
    report = DemoReport(scenario.name, out, reports, speedup, seconds)
    _write_report_json(out / "report.json", report)
    return report


# -- configuration ---------------------------------------------------------------------


def _vehicle_config(scenario: Scenario, vehicle_id: str, speedup: float) -> VehicleConfig:
    v = scenario.vehicle(vehicle_id)
    lat, lon = scenario.frame.to_geodetic(*v.position)
    return VehicleConfig(
        speed=v.speed,
        max_turn_rate=v.max_turn_rate,
        home=(float(lat), float(lon), scenario.origin.alt),
        heading=v.heading,
        speedup=speedup,
        guidance=v.guidance,
        acceptance_radius=v.guidance.wp_radius,
    )


def _flight_seconds(result: PlanResult) -> float:
    """Simulated seconds of the longest flight, the way home included (bounded above)."""
    longest = 0.0
    for p in result.vehicles:
        if p.has_tasks:
            home = float(np.hypot(*(np.asarray(p.waypoints[-1]) - np.asarray(p.waypoints[0]))))
            longest = max(longest, (p.waypoint_length + home) / p.vehicle.speed)
    return longest


def _speedup_for(scenario: Scenario, result: PlanResult) -> float:
    return float(round(min(max(_flight_seconds(result) / WALL_FLIGHT_S, 1.0), 2000.0)))


def _wall_timeout(result: PlanResult, speedup: float) -> float:
    return 3.0 * _flight_seconds(result) / speedup + 10.0


# -- the report ------------------------------------------------------------------------


def _flown_xy(scenario: Scenario, vehicle: SimVehicle) -> np.ndarray:
    """The flown track in the scenario's local frame, (n, 2) metres."""
    lat, lon = vehicle.track_geodetic()
    x, y = scenario.frame.to_local(np.asarray(lat), np.asarray(lon))
    return np.column_stack([np.atleast_1d(x), np.atleast_1d(y)])


def _vehicle_report(
    scenario: Scenario, plan, vehicle: SimVehicle, items
) -> tuple[VehicleReport, np.ndarray, np.ndarray, float]:
    """The report, the mission and RTL parts of the flown track (scenario frame, m), and the
    simulated time the mission part ended."""
    xy = _flown_xy(scenario, vehicle)
    track = vehicle.track
    t = track.t
    reached = {r.seq: r for r in vehicle.reached}
    waypoint_seqs = [it.seq for it in items[1:] if it.command == Command.NAV_WAYPOINT]
    last = reached.get(waypoint_seqs[-1]) if waypoint_seqs else None
    split = int(np.searchsorted(t, last.t, side="right")) if last is not None else len(t)
    mission_xy, rtl_xy = xy[:split], xy[max(split - 1, 0) :]

    offset = 1 if scenario.mission.takeoff else 0
    planned = plan.flight.tasks if plan.flight is not None else ()
    visits = []
    for k, (j, row) in enumerate(zip(plan.task_indices, plan.task_waypoint_indices, strict=True)):
        task = scenario.tasks[j]
        seq = row + offset
        record = reached.get(seq)
        if record is not None:
            # The autopilot's own measure: closest while current and until moving away.
            closest, when = float(record.distance), float(record.closest_t)
        else:
            closest = float(LineString(xy).distance(Point(task.position))) if len(xy) > 1 else 0.0
            when = math.nan
        visits.append(
            TaskVisit(
                task.id,
                seq,
                record is not None,
                closest,
                items[seq].param2,
                time_s=when,
                planned_miss_m=planned[k].miss_m if planned else math.nan,
                planned_time_s=planned[k].time_s if planned else math.nan,
            )
        )
    times = [reached[v.seq].t for v in visits if v.seq in reached]
    in_order = len(times) == len(visits) and all(a < b for a, b in itertools.pairwise(times))

    clearance = {}
    line = LineString(mission_xy) if len(mission_xy) >= 2 else None
    for zone in scenario.zones:
        poly = Polygon(zone.polygon)
        clearance[zone.id] = float(poly.distance(line)) if line is not None else math.nan
    zone_ids = [z.id for z in scenario.zones]
    breaches = tuple(
        f"zone {zone_ids[z] if z < len(zone_ids) else z} "
        f"({'mission' if last is None or bt <= last.t else 'rtl'}, t={bt:.0f} s)"
        for bt, z in vehicle.flight.breaches
    )
    report = VehicleReport(
        vehicle=plan.vehicle.id,
        system_id=vehicle.sysid,
        tasks=tuple(plan.task_ids),
        visits=tuple(visits),
        in_order=in_order,
        finished=vehicle.finished,
        planned_length_m=float(plan.waypoint_length),
        flown_length_m=_length(mission_xy),
        rtl_length_m=_length(rtl_xy) if last is not None else 0.0,
        clearance_m=clearance,
        breaches=breaches,
        max_turn_rate=float(np.abs(track.turn_rate).max()) if len(track) else 0.0,
        turn_rate_limit=plan.vehicle.max_turn_rate,
        planned_flown_length_m=plan.flight.length_m if plan.flight is not None else math.nan,
        planned_clearance_m=plan.flight.clearance_m if plan.flight is not None else math.nan,
    )
    t_split = float(last.t) if last is not None else float(t[-1]) if len(t) else 0.0
    return report, mission_xy, rtl_xy if last is not None else xy[:0], t_split


def _length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) >= 2 else 0.0


def _write_report_json(path: Path, report: DemoReport) -> None:
    doc = {
        "scenario": report.scenario,
        "ok": report.ok,
        "speedup": report.speedup,
        "seconds": report.seconds,
        "vehicles": [
            {
                **asdict(v),
                "all_tasks_reached": v.all_tasks_reached,
                "ok": v.ok,
                "disagreement_m": v.disagreement_m,
            }
            for v in report.vehicles
        ],
    }
    path.write_text(json.dumps(_json_safe(doc), indent=2, allow_nan=False) + "\n")


def _json_safe(value):
    """Non-finite numbers (not measured, no zones) as null: report.json stays strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def _write_flown_png(path: Path, scenario, result, plans, flown, rates) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from groundstation.plot import KM, add_scale_bar, draw_plan

    n = len(plans)
    fig = plt.figure(figsize=(15, 8.5), dpi=110)
    grid = fig.add_gridspec(
        n,
        2,
        width_ratios=[1.35, 1.0],
        left=0.05,
        right=0.97,
        wspace=0.18,
        hspace=0.5,
        top=0.92,
        bottom=0.12,
    )
    ax = fig.add_subplot(grid[:, 0])
    colours = draw_plan(ax, scenario, result)
    for plan, (_, mission_xy, rtl_xy, _) in zip(plans, flown, strict=True):
        colour = colours[plan.vehicle.id]
        ax.plot(
            mission_xy[:, 0] / KM,
            mission_xy[:, 1] / KM,
            color=colour,
            linewidth=2.6,
            alpha=0.45,
            zorder=6,
            label=f"vehicle {plan.vehicle.id} flown",
        )
        if len(rtl_xy):
            ax.plot(
                rtl_xy[:, 0] / KM,
                rtl_xy[:, 1] / KM,
                color=colour,
                linewidth=1.0,
                linestyle=":",
                zorder=6,
            )
    ax.plot([], [], color="grey", linewidth=1.0, linestyle=":", label="RTL (autopilot, straight)")
    ax.set_title(f"{scenario.name}: flown tracks (wide, translucent) over the plan", fontsize=11)
    # Below the map, so that it hides no task label.
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.05, 0.0), ncol=5, fontsize=8)
    add_scale_bar(ax)
    for k, (plan, (t, rate), f) in enumerate(zip(plans, rates, flown, strict=True)):
        sub = fig.add_subplot(grid[k, 1])
        limit = plan.vehicle.max_turn_rate
        sub.plot(t, rate, color=colours[plan.vehicle.id], linewidth=1.0)
        for sign in (1, -1):
            sub.axhline(sign * limit, color="black", linestyle="--", linewidth=0.8)
        sub.axvline(f[3], color="grey", linestyle=":", linewidth=0.8)
        sub.set_ylim(-1.3 * limit, 1.3 * limit)
        sub.set_ylabel("deg/s", fontsize=8)
        sub.set_title(
            f"vehicle {plan.vehicle.id}: turn rate u(t), limit ±{limit:g} deg/s "
            "(dotted: mission ends, RTL)",
            fontsize=9,
        )
        sub.tick_params(labelsize=7)
        if k == n - 1:
            sub.set_xlabel("simulated time, s", fontsize=8)
    try:
        fig.savefig(path, format="png")
    finally:
        plt.close(fig)
