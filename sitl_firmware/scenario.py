"""Firmware vehicles standing for a scenario's vehicles (or N vehicles at a default home)."""

from __future__ import annotations

from planner.scenario import Scenario, Vehicle
from sitl_firmware.detect import ARDUPILOT, Firmware
from sitl_firmware.fleet import VehicleSpec
from sitl_firmware.params import ardupilot_params, px4_params

CMAC = (-35.363261, 149.165230, 584.0)  # ArduPilot's SITL default home


def default_frame(firmware: Firmware) -> str:
    return "plane" if firmware.kind == ARDUPILOT else "airplane"


def vehicle_sysid(vehicle: Vehicle, number: int) -> int:
    """The scenario's system id, else a numeric id in 1..255, else the vehicle's number
    (as :func:`sitl_mock.cli.scenario_configs` and ``mavplan upload`` choose it)."""
    if vehicle.system_id is not None:
        return vehicle.system_id
    vid = str(vehicle.id)
    return int(vid) if vid.isdigit() and 1 <= int(vid) <= 255 else number


def scenario_specs(scenario: Scenario, firmware: Firmware, frame: str | None = None):
    """One VehicleSpec per scenario vehicle: home at its start (origin altitude), its
    heading, system id and the parameters derived from it."""
    frame = frame or default_frame(firmware)
    derive = ardupilot_params if firmware.kind == ARDUPILOT else px4_params
    specs = []
    for k, v in enumerate(scenario.vehicles, start=1):
        lat, lon = scenario.frame.to_geodetic(*v.position)
        specs.append(
            VehicleSpec(
                vehicle=str(v.id),
                sysid=vehicle_sysid(v, k),
                home=(float(lat), float(lon), float(scenario.origin.alt)),
                heading=float(v.heading or 0.0),
                frame=frame,
                params=derive(v, frame, scenario.origin.alt + scenario.mission.altitude),
            )
        )
    return specs


def count_specs(count: int, firmware: Firmware, frame: str | None = None):
    """``count`` vehicles (system ids 1..count) at CMAC, the firmware's own parameters."""
    frame = frame or default_frame(firmware)
    return [VehicleSpec(str(k), k, CMAC, 0.0, frame) for k in range(1, count + 1)]
