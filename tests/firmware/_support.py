"""Where the firmware is, what to do when it is not there, and fleets that always stop.

The directories come from MAVPLAN_ARDUPILOT_DIR / MAVPLAN_PX4_DIR, else
``<repo>/../shared/ardupilot`` and ``../shared/px4`` when they exist. Without the
firmware a test skips with one line, except under CI (env ``CI`` set), where a firmware
test that cannot run fails: CI has the firmware beside the repository, so its absence
is a broken setup, never a pass. A firmware that is there but does not start (or a
variable naming a directory without firmware) fails everywhere.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import pytest

from sitl_firmware import Firmware, FirmwareError, FirmwareFleet, VehicleSpec, find_firmware

ROOT = Path(__file__).resolve().parents[2]
ENV = {"ardupilot": "MAVPLAN_ARDUPILOT_DIR", "px4": "MAVPLAN_PX4_DIR"}
LABEL = {"ardupilot": "ArduPilot", "px4": "PX4"}
SPEEDUP = {"ardupilot": 10.0, "px4": 5.0}  # fast, yet fine for 2-3 processes on 2 cores


def in_ci() -> bool:
    return bool(os.environ.get("CI"))


def unavailable(reason: str) -> NoReturn:
    """Skip with ``reason``, or fail under CI."""
    if in_ci():
        pytest.fail(f"{reason} (CI is set: firmware tests must run there)", pytrace=False)
    pytest.skip(reason)


def firmware_dir(kind: str) -> Path | None:
    """The directory to look in: the variable's, else ../shared/<kind> if it exists."""
    value = os.environ.get(ENV[kind])
    if value:
        return Path(value)
    default = ROOT.parent / "shared" / kind
    return default if default.is_dir() else None


def load_firmware(kind: str) -> Firmware:
    """The ``kind`` firmware ("ardupilot" or "px4"), or skip/fail as the module says."""
    directory = firmware_dir(kind)
    if directory is None:
        unavailable(
            f"no {LABEL[kind]} SITL firmware: set {ENV[kind]} or put it at "
            f"{ROOT.parent / 'shared' / kind}"
        )
    try:
        firmware = find_firmware(directory)
    except FirmwareError as exc:
        if os.environ.get(ENV[kind]):  # named on purpose: a wrong path is an error
            pytest.fail(f"{ENV[kind]}={directory}: {exc}", pytrace=False)
        unavailable(f"{directory}: {exc}")
    if firmware.kind != kind:
        pytest.fail(f"{directory} holds {firmware.label()}, not {LABEL[kind]}", pytrace=False)
    return firmware


class FleetStarter:
    """Starts firmware fleets and stops every one of them on :meth:`stop_all`.

    A fleet that does not start fails the test with the firmware's one-line reason
    (and its processes are stopped already, by :meth:`FirmwareFleet.start`).
    """

    def __init__(self) -> None:
        self.fleets: list[FirmwareFleet] = []

    def __call__(
        self,
        firmware: Firmware,
        specs: Sequence[VehicleSpec],
        *,
        speedup: float | None = None,
        **options,
    ) -> FirmwareFleet:
        fleet = FirmwareFleet(firmware, specs, speedup=speedup or SPEEDUP[firmware.kind], **options)
        self.fleets.append(fleet)
        try:
            fleet.start()
        except FirmwareError as exc:
            why = str(exc)
        else:
            return fleet
        pytest.fail(f"{firmware.label()} firmware did not start: {why}", pytrace=False)

    def exited(self) -> str:
        """The vehicles whose process has ended, in words ("" while all run): a firmware
        killed from outside or crashed shows here, not as a silent port."""
        gone = [
            f"vehicle {v.spec.vehicle} (pid {v.pid}) exited with code {v.process.returncode}"
            for fleet in self.fleets
            for v in fleet.vehicles
            if v.process.poll() is not None
        ]
        return "; ".join(gone)

    def stop_all(self) -> None:
        while self.fleets:
            self.fleets.pop().stop()
