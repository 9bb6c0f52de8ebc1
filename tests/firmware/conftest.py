"""Fixtures of the firmware tests: the firmware builds, and fleets that are always stopped.

``ardupilot_firmware`` / ``px4_firmware``: the :class:`sitl_firmware.Firmware` found
where MAVPLAN_ARDUPILOT_DIR / MAVPLAN_PX4_DIR say (default ``../shared/ardupilot``,
``../shared/px4`` beside the repository); missing, they skip a test, or fail it under
CI (see :mod:`tests.firmware._support`). ``firmware_fleet`` (per test) and
``module_firmware_fleet`` (per module, for a fleet several tests share) are factories:
``fleet = firmware_fleet(firmware, specs)`` starts the vehicles in parallel, waits until
each is ready to arm and stops them all when the test (module) ends, however it ends.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from sitl_firmware import Firmware
from tests.firmware._support import FleetStarter, load_firmware


@pytest.fixture(scope="session")
def ardupilot_firmware() -> Firmware:
    return load_firmware("ardupilot")


@pytest.fixture(scope="session")
def px4_firmware() -> Firmware:
    return load_firmware("px4")


@pytest.fixture
def firmware_fleet() -> Iterator[FleetStarter]:
    starter = FleetStarter()
    try:
        yield starter
    finally:
        starter.stop_all()


@pytest.fixture(scope="module")
def module_firmware_fleet() -> Iterator[FleetStarter]:
    starter = FleetStarter()
    try:
        yield starter
    finally:
        starter.stop_all()
