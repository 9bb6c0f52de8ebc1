"""The whole job end to end: plan the paper's scenario, upload, fly, report.

:func:`run_demo` plans ``paper-4x12`` (shipped as package data), writes the
plan's files, starts one simulated ArduPilot per vehicle with tasks on free
UDP ports in this process, uploads every mission and the no-fly zones as a
FENCE in parallel (verified by download), starts the missions, flies them
faster than real time with the paper's kinematic model under ArduPlane's L1
guidance (:mod:`planner.tracks.flight`, the model the plan's flight check flies), and
reports per vehicle: tasks reached in order and how close (beside what the
plan's flight check predicted), flown length, the minimum clearance to every
zone and any breach (typed: :class:`Breach`, in the mission or the RTL part).
Everything goes under the output directory: the plan files, ``flown.png``
(:mod:`groundstation.flown_plot`: the flown paths against the planned tracks, a
zoom where they differ most, each task's miss distance, and each vehicle's turn
rate over time against its limit, as the paper's Fig. 7) and ``report.json``.

The flight is split at the last waypoint: the *mission* part is what was
planned; the *RTL* part after it (``mission.end: rtl``) is the autopilot's own
straight line home, which the plan does not route around zones unless the
scenario asks for ``return_home``. Both are checked; a breach in either is
reported, but only the mission part decides whether the demo succeeded.
"""

from __future__ import annotations

import enum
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
from groundstation.plan_output import (
    vehicle_missions,
    waypoints_name,
    write_plan_outputs,
    zones_latlon,
)
from groundstation.targets import UploadTarget
from groundstation.upload import raise_for_failures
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
FIRMWARE_SCENARIO_FILE = "cmac-2x6-firmware.yaml"  # 13 m/s: what SITL airframes can fly
WALL_FLIGHT_S = 4.0  # aim: the longest flight takes about this long on the wall clock


class DemoFailed(MavplanError):
    """The demo ran but a vehicle did not fly its mission as planned."""


@dataclass
class DemoReport:
    scenario: str
    out_dir: Path
    vehicles: list[VehicleReport]
    speedup: float
    seconds: dict[str, float] = field(default_factory=dict)
    flown_by: str = "simulated autopilots"
    after: str = "RTL"  # what follows the last waypoint: the autopilot's RTL, or landing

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
                f"{v.planned_length_m / 1000:.1f} km) + {v.rtl_length_m / 1000:.1f} km "
                f"{self.after}; "
                f"max turn rate {v.max_turn_rate:.2f} of {v.turn_rate_limit:g} deg/s"
                + (f" (not judged: {v.turn_rate_unheld})" if v.turn_rate_unheld else "")
            )
            out.append(f"  min clearance of the mission part: {clear}")
            if v.lands:
                out.append(
                    f"  landed and disarmed {v.landed_m:.0f} m from its landing point"
                    if math.isfinite(v.landed_m)
                    else "  NOT landed (still armed)"
                )
            out.append(
                f"  plan's flight check: {v.planned_flown_length_m / 1000:.1f} km, closest "
                f"approaches within {v.disagreement_m:.1f} m of the flight's"
            )
            out.append(f"  breaches: {', '.join(map(str, v.breaches)) if v.breaches else 'none'}")
        verdict = "every vehicle reached all its tasks" if self.ok else "NOT every vehicle"
        out.append(
            f"demo {'OK' if self.ok else 'FAILED'}: {verdict}; files in {self.out_dir}/ "
            f"({self.seconds.get('total', 0):.1f} s, flown by {self.flown_by} at "
            f"x{self.speedup:g})"
        )
        return out


def paper_scenario_path(stack: ExitStack, name: str = SCENARIO_FILE) -> Path:
    """A shipped scenario, paper-4x12 by default (package data, else the source tree's
    missions/)."""
    try:
        resource = resources.files("groundstation.data").joinpath(name)
        if resource.is_file():
            return stack.enter_context(resources.as_file(resource))
    except (ModuleNotFoundError, FileNotFoundError):
        pass
    fallback = Path(__file__).resolve().parents[1] / "missions" / name
    if fallback.is_file():
        return fallback
    raise MavplanError(f"demo: cannot find {name} (package data groundstation.data)")


def run_demo(
    out_dir: str | Path = DEMO_DIR,
    *,
    scenario_path: str | Path | None = None,
    speedup: float | None = None,
    echo: Callable[[str], None] = print,
    show_progress: bool = True,
    firmware: str | Path | None = None,
    defaults: str | Path | None = None,
) -> DemoReport:
    """Plan, upload, fly and report; write everything under ``out_dir``. Never raises for a
    vehicle that flew badly (see :attr:`DemoReport.ok`); raises MavplanError if a stage fails.

    With ``firmware`` (a SITL firmware directory) the vehicles are real ArduPilot or PX4
    firmware (:mod:`groundstation.demo_firmware`) and the default scenario is
    cmac-2x6-firmware, which their airframes can fly.
    """
    t_start = time.perf_counter()
    seconds: dict[str, float] = {}
    out = Path(out_dir)
    default = FIRMWARE_SCENARIO_FILE if firmware is not None else SCENARIO_FILE
    scenario, result = _plan(scenario_path, out, echo, default)
    seconds["plan"] = time.perf_counter() - t_start
    plans = [p for p in result.vehicles if p.has_tasks]
    if not plans:
        raise DemoFailed(f"demo: the plan of {scenario.name} gives no vehicle a task")
    if firmware is not None:
        from groundstation.demo_firmware import fly_on_firmware

        reports, tracks, flown_by, speedup = fly_on_firmware(
            scenario,
            result,
            plans,
            out,
            firmware,
            speedup,
            echo,
            seconds,
            show_progress=show_progress,
            defaults=defaults,
        )
    else:
        if speedup is None:
            speedup = _speedup_for(scenario, result)
        flown_by = "simulated autopilots"
        reports, tracks = _fly(scenario, result, plans, out, speedup, echo, show_progress, seconds)
    t0 = time.perf_counter()
    from groundstation.flown_plot import write_flown_png  # matplotlib: only when drawing

    write_flown_png(out / "flown.png", scenario, result, reports, tracks, flown_by=flown_by)
    seconds["report"] = time.perf_counter() - t0
    seconds["total"] = time.perf_counter() - t_start
    after = "landing" if scenario.mission.end == "land" else "RTL"
    report = DemoReport(scenario.name, out, reports, speedup, seconds, flown_by, after)
    _write_report_json(out / "report.json", report)
    return report


def _plan(scenario_path, out: Path, echo, default: str = SCENARIO_FILE):
    """Load (a shipped scenario by default), plan and write the plan's files."""
    with ExitStack() as stack:
        path = Path(scenario_path) if scenario_path else paper_scenario_path(stack, default)
        scenario = load_scenario(path)
        echo(
            f"planning {scenario.name}: {len(scenario.vehicles)} vehicles, "
            f"{len(scenario.tasks)} tasks, {len(scenario.zones)} no-fly zones"
        )
        result = plan_scenario(scenario)
        write_plan_outputs(result, scenario, out)
    return scenario, result


def _fly(scenario, result, plans, out, speedup, echo, show_progress, seconds):
    """Start a simulated vehicle per plan, upload (with fence) and start, fly to the end;
    the per-vehicle reports and flown tracks."""
    missions = vehicle_missions(result, scenario)
    fence = tuple(fence_items(zones_latlon(scenario)))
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
        raise_for_failures(_upload(targets, show_progress))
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
    return [r for r, _ in flown], [t for _, t in flown]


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
) -> tuple[VehicleReport, FlownTrack]:
    """The report of one vehicle's flight, and its flown track split at the last waypoint
    into the mission and RTL parts (scenario frame, m)."""
    xy = _flown_xy(scenario, vehicle)
    track = vehicle.track
    t = track.t
    reached = {r.seq: r for r in vehicle.reached}
    waypoint_seqs = [it.seq for it in items[1:] if it.command == Command.NAV_WAYPOINT]
    last = reached.get(waypoint_seqs[-1]) if waypoint_seqs else None
    split = int(np.searchsorted(t, last.t, side="right")) if last is not None else len(t)
    mission_xy = xy[:split]
    rtl_xy = xy[max(split - 1, 0) :] if last is not None else xy[:0]
    visits = _visits(scenario, plan, xy, reached, items)
    times = [reached[v.seq].t for v in visits if v.seq in reached]
    line = LineString(mission_xy) if len(mission_xy) >= 2 else None
    clearance = {
        zone.id: float(Polygon(zone.polygon).distance(line)) if line is not None else math.nan
        for zone in scenario.zones
    }
    report = VehicleReport(
        vehicle=plan.vehicle.id,
        system_id=vehicle.sysid,
        tasks=tuple(plan.task_ids),
        visits=tuple(visits),
        in_order=len(times) == len(visits) and all(a < b for a, b in itertools.pairwise(times)),
        finished=vehicle.finished,
        planned_length_m=float(plan.waypoint_length),
        flown_length_m=_length(mission_xy),
        rtl_length_m=_length(rtl_xy),
        clearance_m=clearance,
        breaches=_breaches(scenario, vehicle, None if last is None else float(last.t)),
        max_turn_rate=float(np.abs(track.turn_rate).max()) if len(track) else 0.0,
        turn_rate_limit=plan.vehicle.max_turn_rate,
        planned_flown_length_m=plan.flight.length_m if plan.flight is not None else math.nan,
        planned_clearance_m=plan.flight.clearance_m if plan.flight is not None else math.nan,
        lands=scenario.mission.end == "land",
        landed_m=_sim_landed_m(scenario, vehicle, xy, items),
    )
    t_split = float(last.t) if last is not None else float(t[-1]) if len(t) else 0.0
    flown = FlownTrack(plan.vehicle.id, mission_xy, rtl_xy, t_split, t, track.turn_rate)
    return report, flown


def _sim_landed_m(scenario: Scenario, vehicle: SimVehicle, xy: np.ndarray, items) -> float:
    """The simulated vehicle's distance from its NAV_LAND point once it finished there."""
    land = [it for it in items if it.command == Command.NAV_LAND]
    if not land or not vehicle.finished or not len(xy):
        return math.nan
    x, y = scenario.frame.to_local(land[-1].x, land[-1].y)
    return float(math.hypot(xy[-1][0] - float(x), xy[-1][1] - float(y)))


def _visits(scenario: Scenario, plan, xy: np.ndarray, reached, items) -> list[TaskVisit]:
    """Per planned task: the item on it, whether the autopilot reached it, how close the
    flight came (the autopilot's own measure when reached) and what the plan predicted."""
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
    return visits


def _breaches(scenario: Scenario, vehicle: SimVehicle, t_last: float | None) -> tuple:
    """The vehicle's fence breaches, typed: in the mission part (up to the last waypoint,
    ``t_last``) or in the RTL after it."""
    zone_ids = [z.id for z in scenario.zones]
    return tuple(
        Breach(
            zone_ids[z] if z < len(zone_ids) else str(z),
            FlightPart.MISSION if t_last is None or bt <= t_last else FlightPart.RTL,
            float(bt),
        )
        for bt, z in vehicle.flight.breaches
    )


def _write_report_json(path: Path, report: DemoReport) -> None:
    doc = {
        "scenario": report.scenario,
        "flown_by": report.flown_by,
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
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value
