"""mavplan's uploader against the simulated autopilots of ``sitl_mock`` over UDP loopback."""

from __future__ import annotations

import os
import time
from dataclasses import replace

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from groundstation.formats.waypoints import read_waypoints, write_waypoints
from groundstation.link import Link
from groundstation.protocol.results import (
    TransferRejected,
    TransferTimeout,
    VehicleNotFound,
)
from groundstation.protocol.timing import Timeouts
from groundstation.targets import UploadOptions, UploadTarget
from groundstation.transfer import (
    HOME_DROPPED,
    HOME_KEPT,
    download_mission,
    items_for_autopilot,
    upload_mission,
)
from groundstation.upload import upload_all
from mavproto.items import Command, MissionType
from mavproto.profiles import ARDUPILOT_PLANE, get_profile
from mavproto.results import MissionResult
from sitl_mock.faults import Faults
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import VehicleConfig
from tests.transfer_helpers import file_items

pytestmark = pytest.mark.timeout(30)
FAST = Timeouts(ack=0.3, item=0.1, retries=2)


def fleet(n: int = 1, **config) -> Fleet:
    faults = config.pop("faults", Faults())
    return Fleet(n, base_port=None, config=VehicleConfig(faults=faults, **config))


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_upload_follows_the_home_rule_and_the_vehicle_holds_every_item(autopilot):
    items = file_items(30)
    with fleet(autopilot=autopilot) as f, Link(f.connection(1)) as link:
        report = upload_mission(link, items, heartbeat_timeout=5)
        stored = f.vehicle(1).items()
    assert report.verified
    if autopilot == "ardupilot":
        assert report.home_rule.startswith(HOME_KEPT) and report.autopilot == "ArduPilot"
        expected = items
    else:
        assert report.home_rule.startswith(HOME_DROPPED) and report.autopilot == "PX4"
        expected = items[1:]
    assert report.items == len(stored) == len(expected)
    # the vehicle holds each item as its autopilot stores it (mavproto.profiles)
    profile = get_profile(report.profile)
    sent, _ = items_for_autopilot(items, profile)
    kept = [profile.stored(it, MissionType.MISSION) for it in sent]
    start = 1 if autopilot == "ardupilot" else 0  # ArduPilot may rewrite home
    assert all(a.same_on_wire(b) for a, b in zip(kept[start:], stored[start:], strict=True))


def test_20_percent_loss_with_duplicates_still_ends_verified():
    faults = Faults(loss=0.2, duplicate=0.2, seed=3)
    with fleet(faults=faults) as f, Link(f.connection(1)) as link:
        report = upload_mission(link, file_items(40), heartbeat_timeout=5)
        assert report.verified and report.resent > 0
        assert len(f.vehicle(1).items()) == 41


def test_no_space_ends_rejected_at_once():
    # "at once": long before a patient link's timeout could have ended it
    patient = Timeouts(ack=15.0, item=1.0, retries=3)
    with fleet(capacity=10) as f, Link(f.connection(1)) as link:
        link.wait_heartbeat(timeout=30)
        t0 = time.perf_counter()
        with pytest.raises(
            TransferRejected, match=r"mission upload rejected: MAV_MISSION_NO_SPACE"
        ):
            upload_mission(link, file_items(20), timeouts=patient, heartbeat_timeout=5)
        assert time.perf_counter() - t0 < patient.ack


@pytest.mark.parametrize("code", [MissionResult.DENIED, MissionResult.INVALID_PARAM5_X])
def test_nack_at_item_k_names_the_code_and_the_item(code):
    pattern = rf"at item [34]: MAV_MISSION_{code.name} "
    with (
        fleet(faults=Faults(nack=(int(code), 4))) as f,
        Link(f.connection(1)) as link,
        pytest.raises(TransferRejected, match=pattern) as e,
    ):
        upload_mission(link, file_items(10), timeouts=FAST, heartbeat_timeout=5)
    assert e.value.result == code and e.value.system_id == 1


def test_vehicle_going_silent_mid_upload_times_out_within_the_configured_bound():
    with fleet(faults=Faults(silent_after=8)) as f, Link(f.connection(1)) as link:
        link.wait_heartbeat(timeout=5)
        t0 = time.perf_counter()
        with pytest.raises(
            TransferTimeout, match=r"vehicle 1 \(sysid 1\): mission upload timed out"
        ):
            upload_mission(link, file_items(50), timeouts=FAST)
        elapsed = time.perf_counter() - t0
    assert elapsed < FAST.give_up_after() + 20  # slack only for a busy machine


def test_silent_vehicle_is_reported_as_not_found():
    with (
        fleet(faults=Faults(silent=True)) as f,
        Link(f.connection(1)) as link,
        pytest.raises(VehicleNotFound, match="no HEARTBEAT from any vehicle"),
    ):
        upload_mission(link, file_items(3), heartbeat_timeout=0.5)


def test_signed_link_uploads_to_a_vehicle_that_requires_signing():
    key = os.urandom(32)
    with fleet(faults=Faults(signing_key=key)) as f:
        with Link(f.connection(1), signing_key=key) as link:
            assert upload_mission(link, file_items(10), heartbeat_timeout=5).verified
        assert len(f.vehicle(1).items()) == 11
        # a wrong key: the vehicle's replies fail our check, ours fail its check
        with (
            Link(f.connection(1), signing_key=os.urandom(32)) as wrong,
            pytest.raises(VehicleNotFound, match="is the signing key right"),
        ):
            wrong.wait_heartbeat(timeout=0.7)
        # unsigned: the vehicle ignores us, so it never even starts talking to us
        with Link(f.connection(1)) as unsigned, pytest.raises(VehicleNotFound):
            upload_mission(unsigned, file_items(5), timeouts=FAST, heartbeat_timeout=0.7)
        assert f.vehicle(1).rejected_unsigned > 0
        assert len(f.vehicle(1).items()) == 11  # the unsigned upload changed nothing


def test_fence_and_rally_are_stored_independently():
    from groundstation.fence import fence_items

    zone = [(45.76, 126.64), (45.77, 126.64), (45.77, 126.66)]
    with fleet() as f, Link(f.connection(1)) as link:
        upload_mission(link, file_items(5), heartbeat_timeout=5)
        fence = upload_mission(link, fence_items([zone]), MissionType.FENCE)
        rally_points = [replace(it, command=Command.NAV_RALLY_POINT) for it in file_items(2)[1:]]
        rally = upload_mission(link, rally_points, MissionType.RALLY)
        assert fence.verified and fence.items == 3 and rally.items == 2
        assert len(download_mission(link, MissionType.MISSION)[0]) == 6


def test_ten_vehicles_in_parallel_with_fence_and_start():
    from groundstation.fence import fence_items

    zone = ((45.76, 126.64), (45.77, 126.64), (45.77, 126.66))
    with fleet(10) as f:
        targets = [
            UploadTarget(
                str(k), f.connection(k), tuple(file_items(40)), None, tuple(fence_items([zone]))
            )
            for k in range(1, 11)
        ]
        outcomes = upload_all(targets, UploadOptions(start=True), show_progress=False)
        assert [o.ok for o in outcomes] == [True] * 10, [o.error for o in outcomes]
        assert all(o.started and o.fence.verified for o in outcomes)
        assert f.wait_for(lambda fl: all(v.flying for v in fl.vehicles), 30.0)
        assert {o.mission.system_id for o in outcomes} == set(range(1, 11))


def test_cli_upload_download_clear(tmp_path):
    path = tmp_path / "vehicle-1.waypoints"
    write_waypoints(path, file_items(12))
    runner = CliRunner(env={"COLUMNS": "250"})
    with fleet(2, faults=Faults()) as f:
        res = runner.invoke(main, ["upload", str(path), "--to", f"1={f.connection(1)}"])
        assert res.exit_code == 0, res.output
        assert "home kept as seq 0" in res.output and "yes" in res.output
        out = tmp_path / "back.waypoints"
        res = runner.invoke(main, ["download", f.connection(1), "-o", str(out)])
        assert res.exit_code == 0, res.output
        back = read_waypoints(out)
        assert len(back) == 13
        sent = read_waypoints(path)
        kept = [ARDUPILOT_PLANE.stored(it, MissionType.MISSION) for it in sent]
        assert all(a.same_on_wire(b) for a, b in zip(kept[1:], back[1:], strict=True))
        res = runner.invoke(main, ["clear", f.connection(1), "--type", "all"])
        assert res.exit_code == 0, res.output
        assert f.vehicle(1).items() == []


def test_cli_upload_exits_1_naming_the_failing_vehicle(tmp_path):
    plan = tmp_path / "plan"
    plan.mkdir()
    for k in (1, 2):
        write_waypoints(plan / f"vehicle-{k}.waypoints", file_items(8))
    (plan / "plan.json").write_text(
        '{"scenario": "t", "vehicles": [{"id": "1", "file": "vehicle-1.waypoints"},'
        ' {"id": "2", "file": "vehicle-2.waypoints"}]}'
    )
    configs = [VehicleConfig(), VehicleConfig(capacity=3)]
    with Fleet(2, base_port=None, config=configs) as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main,
            [
                "upload",
                str(plan),
                "--to",
                f"1={f.connection(1)}",
                "--to",
                f"2={f.connection(2)}",
                "--timeout",
                "0.5",
            ],
        )
    assert res.exit_code == 1
    assert "vehicle 2 (sysid 2): mission upload rejected: MAV_MISSION_NO_SPACE" in res.output
    assert "vehicle 1 (sysid 1)" not in res.output.split("Error")[-1]


def _clean_items(n: int, radius: float = 30.0):
    """Items ArduPlane stores exactly as sent (whole-cm altitudes, whole-metre radius)."""
    items = file_items(n)
    return [items[0]] + [replace(it, z=100.0 + i, param2=radius) for i, it in enumerate(items[1:])]


def test_acceptance_radius_300m_is_refused_before_any_item_is_sent():
    from groundstation.protocol.results import ItemRefused

    with fleet() as f, Link(f.connection(1)) as link:
        first = upload_mission(link, _clean_items(5), heartbeat_timeout=5)
        assert first.verified and first.profile == "ardupilot-plane"
        before = f.vehicle(1).items()
        with pytest.raises(ItemRefused) as err:
            upload_mission(link, _clean_items(8, radius=300.0), heartbeat_timeout=5)
        time.sleep(0.3)  # anything sent would have reached the vehicle by now
        assert f.vehicle(1).items() == before  # nothing sent: the old mission stands
    text = str(err.value)
    assert text.startswith(
        "vehicle 1 (sysid 1): mission upload refused for ArduPlane, nothing sent"
    )
    assert "item 1: param2 (acceptance radius, m) 300 is outside 0..255" in text


def test_a_single_file_goes_only_to_the_vehicle_it_was_planned_for(tmp_path):
    path = tmp_path / "vehicle-1.waypoints"
    write_waypoints(path, _clean_items(4))
    with fleet(2) as f:
        res = CliRunner(env={"COLUMNS": "250"}).invoke(
            main, ["upload", str(path), "--to", f"1={f.connection(2)}", "--timeout", "0.3"]
        )
        assert f.vehicle(2).items() == []
    assert res.exit_code == 1
    assert "no HEARTBEAT from system 1" in res.output
    assert "system 2 (ArduPilot) answered there instead" in res.output


def test_autopilot_option_overrides_the_heartbeat(tmp_path):
    path = tmp_path / "m.waypoints"
    write_waypoints(path, _clean_items(4, radius=300.0))
    runner = CliRunner(env={"COLUMNS": "250"})
    with fleet() as f:
        res = runner.invoke(main, ["upload", str(path), "--to", f.connection(1)])
        assert res.exit_code == 1 and "refused for ArduPlane" in res.output
        res = runner.invoke(
            main, ["upload", str(path), "--to", f.connection(1), "--autopilot", "nope"]
        )
        assert res.exit_code == 2 and "ardupilot-plane" in res.output
