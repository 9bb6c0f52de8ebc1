"""The simulated autopilot: how fast it flies, how much a message costs it, the demo's time.

1. flight: the paper-4x12 plan's missions flown by ``sitl_mock.flight`` at the
   default step (0.1 s): integration steps per wall second and simulated
   seconds per wall second (the ceiling on ``--speedup``), with the tracking
   result (closest approach to each task, maximum turn rate);
2. mission server: wall time per upload exchange (MISSION_ITEM_INT in,
   MISSION_REQUEST_INT out, packing and parsing included) for a 1000-item
   upload through ``SimVehicle`` without sockets: the vehicle side's share of
   every transfer benchmark;
3. ``mavplan demo``: wall time end to end (target <= 60 s).

    python benchmarks/sitl.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from benchmarks._results import table, write_section  # noqa: E402
from groundstation.plan_output import vehicle_missions  # noqa: E402
from planner.load import load_scenario  # noqa: E402
from planner.pipeline import plan_scenario  # noqa: E402
from sitl_mock.vehicle import SimVehicle, VehicleConfig  # noqa: E402

SCENARIO = ROOT / "missions" / "paper-4x12.yaml"


def bench_flight() -> tuple[str, list[list[object]]]:
    scenario = load_scenario(SCENARIO)
    result = plan_scenario(scenario)
    missions = vehicle_missions(result, scenario)
    rows = []
    for plan in result.vehicles:
        if not plan.has_tasks:
            continue
        v = plan.vehicle
        home = missions[v.id][0]  # the vehicle starts where its plan's home line is
        sim = SimVehicle(
            1,
            VehicleConfig(
                speed=v.speed,
                max_turn_rate=v.max_turn_rate,
                heading=v.heading,
                home=(home.x, home.y, home.z),
                speedup=1e9,
            ),
            now=0.0,
        )
        sim.store(missions[v.id])
        sim.start_mission(0.0)
        flight = sim.flight
        t0 = time.perf_counter()
        steps = 0
        while not flight.finished and flight.t < 20000:
            flight.step(0.1)
            steps += 1
        wall = time.perf_counter() - t0
        lat, lon = sim.track_geodetic()
        x, y = scenario.frame.to_local(lat, lon)
        closest = [
            float(
                np.hypot(x - scenario.tasks[j].position[0], y - scenario.tasks[j].position[1]).min()
            )
            for j in plan.task_indices
        ]
        rows.append(
            [
                v.id,
                steps,
                steps / wall,
                flight.t / wall,
                max(closest),
                float(np.abs(flight.track.turn_rate).max()),
            ]
        )
    return "flight", rows


def bench_server(items: int = 1000, repeats: int = 3) -> float:
    """Median seconds per upload exchange inside one SimVehicle (no sockets)."""
    per_exchange = []
    for _ in range(repeats):
        vehicle = SimVehicle(1, VehicleConfig(capacity=items), now=0.0)  # ArduPlane: 724
        gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        vehicle.receive(gcs.mission_count_encode(1, 1, items, 0).pack(gcs), ("gcs", 1), 0.0)
        vehicle.poll(0.0)
        packets = [
            gcs.mission_item_int_encode(
                1, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, 473977420 + seq, 85455940, 100.0, 0
            ).pack(gcs)
            for seq in range(items)
        ]
        t0 = time.perf_counter()
        for packet in packets:
            vehicle.receive(packet, ("gcs", 1), 0.001)
            vehicle.poll(0.001)
        per_exchange.append((time.perf_counter() - t0) / items)
        assert len(vehicle.items()) == items
    return statistics.median(per_exchange)


def bench_demo() -> float:
    from groundstation.demo import run_demo

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        report = run_demo(Path(tmp) / "mavplan-demo", echo=lambda _: None, show_progress=False)
        seconds = time.perf_counter() - t0
    assert report.ok, report.lines()
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the demo")
    args = parser.parse_args()
    _, rows = bench_flight()
    exchange = bench_server()
    body = [
        "Flight of the paper-4x12 plan (step 0.1 s, RTL home included):",
        "",
        table(
            [
                "vehicle",
                "steps",
                "steps/s",
                "sim s per wall s",
                "worst task miss m",
                "max turn rate deg/s",
            ],
            rows,
        ),
        "",
        f"Mission server, 1000-item upload inside one SimVehicle: "
        f"{exchange * 1e6:.0f} us per exchange (item parsed, stored, next request packed; "
        f"median of 3), i.e. {1 / exchange:.0f} items/s per core for all vehicles together.",
    ]
    if not args.quick:
        body += ["", f"`mavplan demo` end to end: {bench_demo():.1f} s (target <= 60 s)."]
    write_section("sitl", "Simulated autopilot (sitl_mock)", "\n".join(body))


if __name__ == "__main__":
    main()
