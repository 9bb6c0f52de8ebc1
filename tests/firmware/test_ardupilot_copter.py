"""mavplan against ArduCopter 4.5.7 SITL: a planned vehicle's ``.plan`` file, with its fence."""

from __future__ import annotations

from dataclasses import replace

import pytest

from groundstation.formats.qgc_plan import read_plan
from mavproto.items import MissionType
from mavproto.profiles import get_profile
from planner.load import load_scenario
from sitl_firmware.scenario import scenario_specs
from tests.firmware._cli import held, mavplan, same_as_stored, words
from tests.firmware._support import ROOT

pytestmark = [pytest.mark.firmware, pytest.mark.timeout(150)]

SCENARIO = ROOT / "missions" / "cmac-2x6-firmware.yaml"


def test_a_plan_file_uploads_to_arducopter_with_its_fence_and_verifies(
    ardupilot_firmware, firmware_fleet, tmp_path
):
    scenario = load_scenario(SCENARIO)
    spec = scenario_specs(scenario, ardupilot_firmware, frame="copter")[0]
    # ArduCopter streams nothing but HEARTBEAT on a port by default (its SRn_* rates are
    # 0, unlike ArduPlane's), and the fleet's ready check waits for GPS_RAW_INT,
    # GLOBAL_POSITION_INT and SYS_STATUS on SERIAL1: ask for them there
    spec = replace(spec, params={**spec.params, "SR1_EXT_STAT": 2, "SR1_POSITION": 2})
    fleet = firmware_fleet(ardupilot_firmware, [spec])
    v = fleet.vehicles[0]
    assert v.readiness is not None and v.readiness.vehicle_type == 2  # MAV_TYPE_QUADROTOR
    out = tmp_path / "plan"
    planned = mavplan("plan", str(SCENARIO), "--out", str(out))
    assert planned.exit_code == 0, planned.output
    path = out / f"vehicle-{spec.vehicle}.plan"
    result = mavplan("upload", str(path), "--to", f"{spec.vehicle}={v.connection}", "--fence")
    assert result.exit_code == 0, result.output
    text = words(result)
    assert "home kept as seq 0 (ardupilot-copter)" in text, text
    plan = read_plan(path)
    copter = get_profile("ardupilot-copter")
    # what ArduCopter holds, read over its second port, is the file as ArduCopter keeps it
    mission = held(v.check_connection, system_id=spec.sysid)
    assert same_as_stored(plan.items, mission, copter) is None
    fence = held(v.check_connection, MissionType.FENCE, system_id=spec.sysid)
    assert len(fence) == sum(len(z) for z in plan.exclusion_polygons) > 0
