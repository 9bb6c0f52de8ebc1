"""PX4's MIS_TKO_LAND_REQ: the rule, reading the parameter, and what `mavplan upload` does.

The rule's cases are PX4's FeasibilityChecker::checkTakeoffLandAvailable (values 0..5)
and what counts as a landing (checkLandPatternValidity for planes, doMulticopterChecks
for multicopters); the defaults are rc.fw_defaults' 2 and mission_params.yaml's 0. The
float PX4 SITL sends for MIS_TKO_LAND_REQ 2 is 2.802596928649634e-45 (seen on the wire).
Then against the simulator's PX4 plane, which holds MIS_TKO_LAND_REQ 2 and refuses to arm
as the firmware does.
"""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from groundstation.formats.waypoints import write_waypoints
from groundstation.link import Link
from groundstation.protocol.engine import mavlink
from groundstation.protocol.param import ParamRead
from groundstation.protocol.results import CommandFailed
from groundstation.transfer import start_mission, upload_mission
from mavproto.items import Command, Frame, MissionItem, MissionType
from mavproto.param_encoding import decode_value, encode_value
from mavproto.px4_feasibility import default_requirement, fix_for, requirement_problem
from mavproto.synthetic import file_items
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import VehicleConfig

pytestmark = pytest.mark.timeout(60)

PLANE, QUAD = 1, 2  # MAV_TYPE
PX4_TWO = 2.802596928649634e-45  # PARAM_VALUE.param_value of MIS_TKO_LAND_REQ 2 (PX4 SITL)


def item(command: int, seq: int = 0) -> MissionItem:
    return MissionItem(seq=seq, command=command, frame=Frame.GLOBAL_RELATIVE_ALT, x=1, y=2, z=50)


TAKEOFF, WP, LAND, RTL = (
    item(Command.NAV_TAKEOFF),
    item(Command.NAV_WAYPOINT),
    item(Command.NAV_LAND),
    item(Command.NAV_RETURN_TO_LAUNCH),
)


@pytest.mark.parametrize(
    ("mission", "req", "vehicle", "landed", "problem"),
    [
        ([TAKEOFF, WP, RTL], 0, PLANE, True, None),
        ([WP, RTL], 1, PLANE, True, "Takeoff waypoint required"),
        ([TAKEOFF, WP], 1, PLANE, True, None),
        ([TAKEOFF, WP, RTL], 2, PLANE, True, "Landing waypoint/pattern required"),
        ([TAKEOFF, WP, LAND], 2, PLANE, True, None),
        ([LAND, WP], 2, PLANE, True, "Landing waypoint/pattern required"),  # item 0: no
        ([LAND, WP], 2, QUAD, True, None),  # a multicopter counts any NAV_LAND
        ([TAKEOFF, WP], 3, PLANE, True, "Takeoff or Landing item missing"),
        ([TAKEOFF, WP, LAND], 3, PLANE, True, None),
        ([TAKEOFF, WP], 4, PLANE, True, "Add Landing item or remove Takeoff"),
        ([WP, LAND], 4, PLANE, True, "Add Takeoff item or remove Landing"),
        ([WP, RTL], 4, PLANE, True, None),
        ([TAKEOFF, WP], 5, PLANE, True, "Add Landing item or remove Takeoff"),
        ([WP, RTL], 5, PLANE, False, "Landing waypoint/pattern required"),
        ([WP, LAND], 5, PLANE, False, None),
        ([WP], 9, PLANE, True, None),  # an unknown value: no requirement (default:)
    ],
)
def test_the_requirement_as_px4_checks_it(mission, req, vehicle, landed, problem):
    assert requirement_problem(mission, req, vehicle, landed=landed) == problem


def test_defaults_and_fixes():
    assert default_requirement(PLANE) == 2  # rc.fw_defaults
    assert default_requirement(22) == 2  # a VTOL: rc.vtol_defaults
    assert default_requirement(QUAD) == 0  # mission_params.yaml
    assert "`mission.end: land`" in fix_for("Landing waypoint/pattern required")
    assert "`mission.takeoff: true`" in fix_for("Takeoff waypoint required")
    assert fix_for("Landing waypoint/pattern required").endswith(
        "set MIS_TKO_LAND_REQ 0 on the vehicle"
    )


def test_px4_sends_integers_bytewise_ardupilot_casts():
    int32 = mavlink.MAV_PARAM_TYPE_INT32
    assert decode_value(PX4_TWO, int32, bytewise=True) == 2.0
    assert encode_value(2, int32, bytewise=True) == PX4_TWO
    assert decode_value(2.0, int32, bytewise=False) == 2.0
    assert decode_value(10.5, mavlink.MAV_PARAM_TYPE_REAL32, bytewise=True) == 10.5
    assert decode_value(encode_value(-3, int32, True), int32, True) == -3.0


def stamped(msg, sysid=1):
    msg._header = mavlink.MAVLink_header(msg.id, srcSystem=sysid, srcComponent=1)
    return msg


def test_param_read_resends_then_takes_the_value_or_gives_up():
    read = ParamRead(1, 1, "MIS_TKO_LAND_REQ", bytewise=True, timeout=0.5, retries=1)
    [first] = read.start(0.0)
    assert (first.param_id, first.param_index) == ("MIS_TKO_LAND_REQ", -1)
    assert read.poll(0.4) == [] and len(read.poll(0.5)) == 1  # one resend
    other = mavlink.MAVLink_param_value_message(b"NAV_ACC_RAD", 10.0, 9, 955, 688)
    read.receive(stamped(other), 0.6)
    assert not read.done
    value = mavlink.MAVLink_param_value_message(b"MIS_TKO_LAND_REQ", PX4_TWO, 6, 955, 675)
    read.receive(stamped(value, sysid=2), 0.7)  # another vehicle's
    assert not read.done
    read.receive(stamped(value), 0.8)
    assert read.done and read.value == 2.0

    silent = ParamRead(1, 1, "MIS_TKO_LAND_REQ", timeout=0.5, retries=1)
    silent.start(0.0)
    silent.poll(0.5)
    assert silent.poll(1.0) == [] and silent.done and silent.value is None


# -- against the simulator's PX4 plane (MIS_TKO_LAND_REQ 2) ---------------------------------


def px4_fleet() -> Fleet:
    return Fleet(1, base_port=None, config=VehicleConfig(autopilot="px4", speed=50.0))


def test_upload_start_refuses_before_sending_and_names_parameter_value_and_fix(tmp_path):
    path = tmp_path / "m.waypoints"
    write_waypoints(path, file_items(4))  # waypoints only: no landing
    with px4_fleet() as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f"1={f.connection(1)}", "--start"]
        )
        assert res.exit_code == 1
        assert f.vehicle(1).items() == []  # nothing was sent
    line = res.output.strip().splitlines()[-1]
    assert "MIS_TKO_LAND_REQ is 2 (require a landing)" in line
    assert '"Mission rejected: Landing waypoint/pattern required"' in line
    assert "`mission.end: land`" in line and "set MIS_TKO_LAND_REQ 0" in line
    assert "nothing was sent" in line and "Traceback" not in res.output


def test_a_plain_upload_warns_and_the_vehicle_then_refuses_to_arm_saying_so(tmp_path):
    path = tmp_path / "m.waypoints"
    write_waypoints(path, file_items(4))
    with px4_fleet() as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f"1={f.connection(1)}"]
        )
        assert res.exit_code == 0, res.output
        assert "warning: vehicle 1 (sysid 1): PX4 will refuse to arm" in res.output
        assert len(f.vehicle(1).items()) == 4
        with Link(f.connection(1)) as link:
            report = upload_mission(link, file_items(4), system_id=1)
            with pytest.raises(CommandFailed) as err:
                start_mission(link, 1, report)
        assert not f.vehicle(1).armed
    assert str(err.value).endswith(
        "MAV_CMD_COMPONENT_ARM_DISARM (arm) refused: MAV_RESULT_TEMPORARILY_REJECTED "
        '(vehicle said: "Arming denied: Resolve system health failures first")'
    )


def test_with_the_parameter_at_0_the_same_upload_starts(tmp_path):
    path = tmp_path / "m.waypoints"
    write_waypoints(path, file_items(4))
    with px4_fleet() as f:
        f.vehicle(1).params["MIS_TKO_LAND_REQ"].value = 0
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f"1={f.connection(1)}", "--start"]
        )
        assert res.exit_code == 0, res.output
        assert "warning" not in res.output
        assert f.wait_for(lambda fl: fl.vehicle(1).flying, 30)
        assert [int(it.command) for it in f.vehicle(1).items(MissionType.MISSION)] == [16] * 4


def test_a_vehicle_that_does_not_answer_is_taken_at_px4s_default_for_its_type():
    from groundstation.takeoff_landing import check_takeoff_landing
    from mavproto.profiles import PX4
    from tests.test_statustext import RefusingVehicle  # a PX4 plane that has no parameters

    vehicle = RefusingVehicle()
    try:
        with Link(f"udpout:127.0.0.1:{vehicle.port}") as link:
            info = link.wait_heartbeat(1, 5)
            check = check_takeoff_landing(link, info, [TAKEOFF, WP, RTL], PX4, read_timeout=0.2)
    finally:
        vehicle.close()
    assert (check.value, check.read, check.problem) == (
        2,
        False,
        "Landing waypoint/pattern required",
    )
    assert "MIS_TKO_LAND_REQ is 2 (require a landing, PX4's default for this vehicle type)" in (
        check.message("vehicle 1 (sysid 1)")
    )
