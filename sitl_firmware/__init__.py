"""Real autopilot firmware (ArduPilot, PX4) built for software in the loop, as mavplan's vehicles.

:func:`find_firmware` tells what a directory holds (:mod:`sitl_firmware.detect`);
:class:`FirmwareFleet` starts one firmware process per vehicle in its own working
directory, with its home, system id, instance number and parameters
(:mod:`sitl_firmware.params`), waits until each is ready to arm
(:mod:`sitl_firmware.ready`) and stops every process it started, by PID
(:mod:`sitl_firmware.fleet`). It imports ``planner`` and ``mavproto``, never the
ground station, like :mod:`sitl_mock`.
"""

from sitl_firmware.detect import Firmware, FirmwareError, find_firmware
from sitl_firmware.fleet import FirmwareFleet, FirmwareVehicle, VehicleSpec

__all__ = [
    "Firmware",
    "FirmwareError",
    "FirmwareFleet",
    "FirmwareVehicle",
    "VehicleSpec",
    "find_firmware",
]
