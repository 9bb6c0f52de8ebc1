"""Firmware fixtures (placeholder until the shared one lands)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sitl_firmware import FirmwareError, find_firmware

ROOT = Path(__file__).resolve().parents[2]


def _firmware(env: str, default: str):
    path = os.environ.get(env) or str(ROOT.parent / "shared" / default)
    try:
        return find_firmware(path)
    except FirmwareError as exc:
        if os.environ.get("CI"):
            pytest.fail(f"{env}: {exc}")
        pytest.skip(f"no {default} firmware: {exc}")


@pytest.fixture(scope="session")
def ardupilot_firmware():
    return _firmware("MAVPLAN_ARDUPILOT_DIR", "ardupilot")


@pytest.fixture(scope="session")
def px4_firmware():
    return _firmware("MAVPLAN_PX4_DIR", "px4")
