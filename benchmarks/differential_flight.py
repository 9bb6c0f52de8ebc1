"""The same planned mission flown on our simulator and on the firmware (issue 19).

``missions/cmac-2x6-firmware.yaml`` is planned with ``mavplan plan``, uploaded with
``mavplan upload DIR --to 1=... --to 2=... --fence --start`` to each target, and
each task's closest approach and time are taken from GLOBAL_POSITION_INT:

- firmware (FirmwareFleet): GLOBAL_POSITION_INT streamed on each vehicle's second
  port (``check_connection``) at 10 Hz of simulated time; times are its
  ``time_boot_ms`` (simulated) from the first sample moving faster than 2 m/s;
- simulator (Fleet at ``sitl_mock.cli.scenario_configs``): the flight's track, every
  simulated step (0.1 s), which its GLOBAL_POSITION_INT reports; times are the
  flight's simulated seconds from its start;
- the plan's own flight check (planner/tracks/flight.py), for reference.

Closest approach is to the track as line segments between samples. Target: sim
within 10 m and 5% of the firmware per task. Called by ``benchmarks/differential.py
--flight``.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink import mavutil

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
SCENARIO = ROOT / "missions" / "cmac-2x6-firmware.yaml"
SPEEDUP = 10.0
FLIGHT_LIMIT_S = 900.0  # simulated s a flight may take
BIN = Path(sys.executable).parent


@dataclass
class Track:
    """(t simulated s, lat, lon) samples of one vehicle."""

    samples: list[tuple[float, float, float]] = field(default_factory=list)


@dataclass
class TaskPass:
    task: str
    vehicle: str
    miss_m: float
    time_s: float


def plan(out: Path) -> dict:
    subprocess.run(
        [str(BIN / "mavplan"), "plan", str(SCENARIO), "--out", str(out)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return json.loads((out / "plan.json").read_text())


def upload(out: Path, connections: dict[int, str]) -> str:
    argv = [str(BIN / "mavplan"), "upload", str(out), "--fence", "--start"]
    for sysid, conn in connections.items():
        argv += ["--to", f"{sysid}={conn}"]
    res = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    if res.returncode != 0:
        raise RuntimeError(f"mavplan upload failed: {res.stdout[-400:]} {res.stderr[-400:]}")
    return res.stdout


def passes(scenario, plan_json: dict, tracks: dict[int, Track]) -> list[TaskPass]:
    """Each assigned task's closest approach (m) and its time (s) on the tracks."""
    positions = {str(t.id): t.position for t in scenario.tasks}
    out = []
    for v in plan_json["vehicles"]:
        track = tracks.get(int(v["system_id"]))
        if track is None or len(track.samples) < 2:
            continue
        ts = [s[0] for s in track.samples]
        xs, ys = scenario.frame.to_local(
            [s[1] for s in track.samples], [s[2] for s in track.samples]
        )
        for task in v["tasks"]:
            px, py = positions[task]
            best = (math.inf, math.nan)
            for k in range(len(ts) - 1):
                ax, ay, bx, by = xs[k], ys[k], xs[k + 1], ys[k + 1]
                dx, dy = bx - ax, by - ay
                seg = dx * dx + dy * dy
                u = 0.0 if seg == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / seg))
                d = math.hypot(ax + u * dx - px, ay + u * dy - py)
                if d < best[0]:
                    best = (d, ts[k] + u * (ts[k + 1] - ts[k]))
            out.append(TaskPass(task, str(v["id"]), best[0], best[1]))
    return out


def _done(flying: dict[int, bool]) -> bool:
    return all(not f for f in flying.values())


def fly_sim(out: Path, speedup: float = SPEEDUP) -> dict[int, Track]:
    from sitl_mock.cli import scenario_configs
    from sitl_mock.fleet import Fleet
    from sitl_mock.vehicle import VehicleConfig

    configs = scenario_configs(str(SCENARIO), VehicleConfig(speedup=speedup))
    tracks: dict[int, Track] = {}
    with Fleet(len(configs), base_port=None, config=configs) as fleet:
        conns = {v.sysid: fleet.connection(k + 1) for k, v in enumerate(fleet.vehicles)}
        upload(out, conns)
        deadline = time.monotonic() + FLIGHT_LIMIT_S / speedup + 30
        while time.monotonic() < deadline:
            with fleet.lock:
                if all(v.flight is not None and v.flight.finished for v in fleet.vehicles):
                    break
            time.sleep(0.2)
        with fleet.lock:
            for v in fleet.vehicles:
                if v.flight is None:
                    continue
                # the track its GLOBAL_POSITION_INT reports from, every simulated step
                # (sampling the stream from outside the fleet's thread skips steps when
                # the machine is loaded, and a chord between far samples cuts corners)
                lat, lon = v.track_geodetic()
                t = v.flight.track.t
                tracks[v.sysid] = Track(
                    [(float(a), float(b), float(c)) for a, b, c in zip(t, lat, lon, strict=True)]
                )
    return tracks


class _Recorder(threading.Thread):
    """GLOBAL_POSITION_INT from one firmware vehicle's telemetry port."""

    def __init__(self, connection: str, sysid: int) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(connection, source_system=250, autoreconnect=True)
        self.sysid = sysid
        self.track = Track()
        self.stop = threading.Event()
        self.mission_done = False
        self._moving_t: float | None = None

    def run(self) -> None:
        last_ask = 0.0
        while not self.stop.is_set():
            if time.monotonic() - last_ask > 2.0:  # (re)ask for 10 Hz of simulated time
                last_ask = time.monotonic()
                self.conn.mav.command_long_send(self.sysid, 1, 511, 0, 33, 100000, 0, 0, 0, 0, 0)
            msg = self.conn.recv_match(
                type=["GLOBAL_POSITION_INT", "STATUSTEXT"], blocking=True, timeout=0.2
            )
            if msg is None or msg.get_srcSystem() != self.sysid:
                continue
            if msg.get_type() == "STATUSTEXT":
                if "Mission complete" in msg.text:
                    self.mission_done = True
                continue
            t = msg.time_boot_ms / 1000.0
            speed = math.hypot(msg.vx, msg.vy) / 100.0
            if self._moving_t is None:
                if speed < 2.0:
                    continue
                self._moving_t = t
            self.track.samples.append((t - self._moving_t, msg.lat / 1e7, msg.lon / 1e7))
        self.conn.close()


def fly_firmware(
    out: Path, directory: Path, durations: dict[int, float], speedup: float = SPEEDUP
) -> dict[int, Track]:
    """Fly until each vehicle's mission is complete, or it has flown its planned duration
    and 120 s more (simulated)."""
    from planner.load import load_scenario
    from sitl_firmware import FirmwareFleet, find_firmware
    from sitl_firmware.scenario import scenario_specs

    fw = find_firmware(directory)
    specs = scenario_specs(load_scenario(SCENARIO), fw)
    with FirmwareFleet(fw, specs, speedup=speedup) as fleet:
        recorders = [_Recorder(v.check_connection, v.spec.sysid) for v in fleet.vehicles]
        for r in recorders:
            r.start()
        try:
            upload(out, {v.spec.sysid: v.connection for v in fleet.vehicles})
            deadline = time.monotonic() + FLIGHT_LIMIT_S / speedup + 60

            def done(r: _Recorder) -> bool:
                last = r.track.samples[-1][0] if r.track.samples else 0.0
                return r.mission_done or last > durations.get(r.sysid, 0.0) + 120.0

            while time.monotonic() < deadline and not all(done(r) for r in recorders):
                time.sleep(0.2)
        finally:
            for r in recorders:
                r.stop.set()
            for r in recorders:
                r.join(5)
    return {r.sysid: r.track for r in recorders}


def compare(autopilots: list[str]) -> tuple[list[list], list[str]]:
    """Rows (task, vehicle, plan miss/time, sim miss/time, firmware miss/time, verdict)."""
    from planner.load import load_scenario
    from sitl_firmware.differential import firmware_dir

    scenario = load_scenario(SCENARIO)
    notes: list[str] = []
    rows: list[list] = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "plan"
        plan_json = plan(out)
        checked = {
            (str(v["id"]), t["id"]): t for v in plan_json["vehicles"] for t in v["flight"]["tasks"]
        }
        t0 = time.monotonic()
        sim = passes(scenario, plan_json, fly_sim(out))
        notes.append(f"simulator flight: {time.monotonic() - t0:.0f} s wall at x{SPEEDUP:g}")
        for autopilot in autopilots:
            if not autopilot.startswith("ardupilot"):
                notes.append(f"{autopilot}: not flown (ArduPlane only for now)")
                continue
            directory = firmware_dir(autopilot)
            if directory is None:
                notes.append(f"{autopilot}: no firmware")
                continue
            t0 = time.monotonic()
            durations = {
                int(v["system_id"]): float(v["flight"]["duration_s"]) for v in plan_json["vehicles"]
            }
            fw = passes(scenario, plan_json, fly_firmware(out, directory, durations))
            notes.append(f"{autopilot} flight: {time.monotonic() - t0:.0f} s wall at x{SPEEDUP:g}")
            by_task = {p.task: p for p in fw}
            first_sim = {p.vehicle: p.time_s for p in reversed(sim)}
            first_fw = {p.vehicle: p.time_s for p in reversed(fw)}
            for p in sim:
                f = by_task.get(p.task)
                c = checked.get((p.vehicle, p.task), {})
                if f is None:
                    rows.append([p.task, p.vehicle, "", "", "not flown"])
                    continue
                dm = abs(p.miss_m - f.miss_m)
                dt = abs(p.time_s - f.time_s) / max(f.time_s, 1e-9)
                ok = dm <= 10 and dt <= 0.05
                # from the vehicle's first task on: the flight without its takeoff
                leg_s, leg_f = p.time_s - first_sim[p.vehicle], f.time_s - first_fw[f.vehicle]
                legs = f"{leg_s:.1f} / {leg_f:.1f}" if leg_f > 0 else "first task"
                rows.append(
                    [
                        p.task,
                        p.vehicle,
                        f"{c.get('miss_m', math.nan):.1f} / {c.get('time_s', math.nan):.1f}",
                        f"{p.miss_m:.1f} / {p.time_s:.1f}",
                        f"{f.miss_m:.1f} / {f.time_s:.1f}",
                        f"{dm:.1f} m, {dt:.1%}",
                        "yes" if ok else "no",
                        legs,
                    ]
                )
    return rows, notes


def flight_section(autopilots: list[str]) -> str:
    from benchmarks._results import table

    rows, notes = compare(autopilots)
    headers = [
        "task",
        "vehicle",
        "plan check miss m / t s",
        "simulator miss m / t s",
        "ArduPlane miss m / t s",
        "sim vs firmware",
        "within 10 m and 5%",
        "s after first task sim / firmware",
    ]
    return (
        "Flight of cmac-2x6-firmware (closest approach and time per task, from "
        "GLOBAL_POSITION_INT):\n\n"
        + table(headers, rows)
        + "\n\n"
        + "\n".join(f"- {n}" for n in notes)
    )


if __name__ == "__main__":
    print(flight_section(["ardupilot-plane"]))
