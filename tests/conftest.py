"""Shared fixtures: repository paths and the example scenarios."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

from planner.load import load_scenario
from planner.scenario import Scenario

# Property tests explore a fixed, seeded set of examples: CI is reproducible, and a
# failure found once is found again by the next run.
settings.register_profile("mavplan", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("mavplan")

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"


@pytest.fixture(scope="session")
def paper_scenario() -> Scenario:
    return load_scenario(MISSIONS / "paper-4x12.yaml")


@pytest.fixture(scope="session")
def tiny_scenario() -> Scenario:
    return load_scenario(MISSIONS / "tiny-2x4.yaml")


@pytest.fixture(scope="session")
def geodetic_scenario() -> Scenario:
    return load_scenario(MISSIONS / "zurich-3x6-geodetic.yaml")
