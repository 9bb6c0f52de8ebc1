"""Transactional uploads against the simulated autopilot over real UDP on 127.0.0.1.

A vehicle holds a previous mission; a new upload fails half-way (an injected
NACK, a Ctrl-C, a fault in the fence after the mission went in); the vehicle
must end with the previous lists back, verified, and the output must say so.
Every check downloads the vehicle's list again and compares it item by item.
"""

from __future__ import annotations

import _thread
import threading
from dataclasses import replace

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from groundstation.fence import fence_items
from groundstation.formats.qgc_plan import write_plan
from groundstation.formats.waypoints import write_waypoints
from groundstation.link import Link
from groundstation.protocol.timing import Timeouts
from groundstation.transaction import UploadInterrupted, upload_transactionally
from groundstation.transfer import download_mission
from mavproto.items import MissionItem, MissionType
from mavproto.results import MissionResult
from sitl_mock.faults import Faults
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import VehicleConfig
from tests.transfer_helpers import file_items

pytestmark = pytest.mark.timeout(60)
FAST = Timeouts(ack=0.3, item=0.1, retries=2)
ZONE = [(45.76, 126.64), (45.77, 126.64), (45.77, 126.65), (45.76, 126.65)]


def fleet(faults: Faults | None = None) -> Fleet:
    return Fleet(1, base_port=None, config=VehicleConfig(faults=faults or Faults()))


def old_mission(n: int = 12) -> list[MissionItem]:
    """The vehicle's previous mission: home and ``n`` waypoints, somewhere else than the new one.

    Altitudes in whole metres: what an autopilot that keeps centimetres
    (ArduPilot) hands back unchanged, as a vehicle's stored mission would be.
    """
    items = file_items(n, lat=45.9, lon=126.9)
    return [replace(it, seq=i, z=float(round(it.z))) for i, it in enumerate(items)]


def new_mission(n: int) -> list[MissionItem]:
    """The new mission: ``file_items(n)`` with whole-metre altitudes (see :func:`old_mission`)."""
    return [replace(it, z=float(round(it.z))) for it in file_items(n)]


def in_words(items: list[MissionItem]) -> str:
    """What the report should call a vehicle holding ``items`` (a mission, ArduPilot)."""
    return "an empty mission" if not items else f"{len(items)} items"


def give(f: Fleet, items: list[MissionItem], mission_type: int = MissionType.MISSION) -> None:
    """Store ``items`` on vehicle 1 as if an earlier upload had put them there."""
    typed = [replace(it, seq=i, mission_type=mission_type) for i, it in enumerate(items)]
    f.call(lambda v, now: v.store(typed, mission_type), 1)


def held(f: Fleet, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
    """The vehicle's list as a download over UDP reads it."""
    with Link(f.connection(1)) as link:
        items, _ = download_mission(link, mission_type, timeouts=FAST, heartbeat_timeout=5)
    return items


def same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    return len(a) == len(b) and all(x.same_on_wire(y) for x, y in zip(a, b, strict=True))


def upload_cli(*args: str):
    return CliRunner(env={"COLUMNS": "300"}).invoke(
        main, ["upload", *args, "--timeout", "0.3", "--retries", "2"]
    )


def test_a_nack_mid_upload_restores_the_previous_mission_and_verifies_it(tmp_path):
    path = tmp_path / "new.waypoints"
    write_waypoints(path, file_items(30))
    with fleet(Faults(nack=(int(MissionResult.DENIED), 17))) as f:
        give(f, old_mission(12))
        before = held(f)
        res = upload_cli(str(path), "--to", f"2={f.connection(1)}")
        after = held(f)
    assert res.exit_code == 1, res.output
    text = " ".join(res.output.split())
    assert "mission upload rejected at item 17: MAV_MISSION_DENIED" in text, text
    assert "previous mission (13 items) restored and verified" in text, text
    assert "Traceback" not in res.output
    assert len(before) == 13 and same(before, after)


def test_when_the_restore_fails_too_the_output_says_what_the_vehicle_holds(tmp_path):
    # the NACK at item 5 hits the new mission and the restore of the 13-item one alike
    path = tmp_path / "new.waypoints"
    write_waypoints(path, file_items(30))
    with fleet(Faults(nack=(int(MissionResult.NO_SPACE), 5))) as f:
        give(f, old_mission(12))
        res = upload_cli(str(path), "--to", f.connection(1))
        after = held(f)
    assert res.exit_code == 1
    text = " ".join(res.output.split())
    assert "restore of the previous mission failed (mission upload rejected at item 5" in text
    # what is left depends on how the autopilot stores a broken upload; the line says it
    assert text.endswith(f"the vehicle holds {in_words(after)}"), text


def test_no_restore_leaves_the_vehicle_as_it_is_and_says_so(tmp_path):
    path = tmp_path / "new.waypoints"
    write_waypoints(path, file_items(30))
    with fleet(Faults(nack=(int(MissionResult.DENIED), 17))) as f:
        give(f, old_mission(12))
        res = upload_cli(str(path), "--to", f.connection(1), "--no-restore")
        events = [e.kind for e in f.events()]
        after = held(f)
    assert res.exit_code == 1
    text = " ".join(res.output.split())
    assert f"mission not restored (--no-restore): the vehicle holds {in_words(after)}" in text
    assert not same(after, old_mission(12))
    # nothing was read first: the one download came after the NACK, to say what is held
    assert "nack" in events and "downloaded" not in events[: events.index("nack")], events


def test_ctrl_c_mid_upload_restores_then_raises_with_the_report():
    # a 5 ms delay each way makes the 300-item upload last long enough to interrupt
    with fleet(Faults(delay=0.005)) as f:
        give(f, old_mission(12))
        before = held(f)

        def press_ctrl_c():
            f.wait_for(lambda fl: fl.vehicle(1).server.uploading(), 10)
            _thread.interrupt_main()

        threading.Thread(target=press_ctrl_c, daemon=True).start()
        with Link(f.connection(1)) as link, pytest.raises(UploadInterrupted) as caught:
            upload_transactionally(
                link, [(MissionType.MISSION, file_items(300))], heartbeat_timeout=5
            )
        after = held(f)
    report = caught.value.report
    assert not report.ok and "cancelled by Ctrl-C" in report.error
    assert "previous mission (13 items) restored and verified" in report.error
    assert report.lists[0].restored is True and report.lists[0].report is None
    assert same(before, after)


def test_a_progress_callback_raising_keyboard_interrupt_restores_too():
    with fleet(Faults(delay=0.002)) as f:
        give(f, old_mission(12))
        before = held(f)

        def on_phase(phase: str, done: int, total: int) -> None:
            if phase == "mission" and done >= 20:
                raise KeyboardInterrupt

        with Link(f.connection(1)) as link, pytest.raises(UploadInterrupted) as caught:
            upload_transactionally(
                link,
                [(MissionType.MISSION, file_items(300))],
                on_phase=on_phase,
                heartbeat_timeout=5,
            )
        after = held(f)
    assert "cancelled by Ctrl-C" in caught.value.report.error
    assert "previous mission (13 items) restored and verified" in caught.value.report.error
    assert same(before, after)


def test_a_failed_fence_puts_back_the_mission_that_went_in_before_it(tmp_path):
    # NACK at item 3: the new 3-item mission (seq 0..2) passes, the 4-vertex fence does not
    new = file_items(2)
    path = tmp_path / "new.plan"
    write_plan(path, new, [ZONE])
    assert len(fence_items([ZONE])) == 4
    with fleet(Faults(nack=(int(MissionResult.DENIED), 3))) as f:
        give(f, old_mission(2))
        before = held(f)
        res = upload_cli(str(path), "--to", f.connection(1), "--fence")
        after, fence = held(f), held(f, MissionType.FENCE)
    assert res.exit_code == 1
    text = " ".join(res.output.split())
    assert "fence upload rejected at item 3" in text, text
    assert "previous mission (3 items) restored and verified" in text
    assert "previous fence (an empty fence) restored and verified" in text
    assert same(before, after) and not same(before, new)
    assert fence == []


def test_a_verified_upload_reports_the_new_lists_and_restores_nothing():
    with fleet() as f:
        give(f, old_mission(5))
        with Link(f.connection(1)) as link:
            report = upload_transactionally(
                link, [(MissionType.MISSION, new_mission(8))], heartbeat_timeout=5
            )
        after = held(f)
    assert report.ok and report.error is None
    (lst,) = report.lists
    assert lst.report is not None and lst.report.verified and lst.restored is None
    assert lst.previous is not None and len(lst.previous) == 6
    assert same(after[1:], new_mission(8)[1:])


@pytest.mark.parametrize("lines", [0, 1])
def test_an_empty_mission_file_is_an_error_not_a_cleared_vehicle(tmp_path, lines):
    path = tmp_path / "empty.waypoints"
    write_waypoints(path, file_items(0)[:lines])  # header only, or the home line only
    with fleet() as f:
        give(f, old_mission(4))
        res = upload_cli(str(path), "--to", f.connection(1))
        after = held(f)
    assert res.exit_code == 1
    assert "nothing to upload; use `mavplan clear` to clear a vehicle" in res.output
    assert "verified" not in res.output and "Traceback" not in res.output
    assert len(after) == 5


def _when_uploading(f: Fleet, action) -> threading.Thread:
    """Run ``action(vehicle, now)`` under the fleet's lock once vehicle 1 holds 50 new items.

    Well into the item phase: a reboot right after MISSION_COUNT is survived
    (the count is sent again and the upload starts afresh), which is right but
    not what these tests are about.
    """

    def mid_upload(fl: Fleet) -> bool:
        progress = fl.vehicle(1).server.upload_progress()
        return progress is not None and progress[0] >= 50

    def wait_then_act():
        if f.wait_for(mid_upload, 10):
            f.call(action, 1)

    thread = threading.Thread(target=wait_then_act, daemon=True)
    thread.start()
    return thread


def test_a_reboot_mid_upload_ends_with_the_previous_mission_restored():
    # the reboot forgets everything and drops the upload; the vehicle is back after 1 s,
    # within the 2.5 s the transfer waits without progress, so the restore finds it up
    timeouts = Timeouts(ack=0.5, item=0.1, retries=4)
    with fleet(Faults(delay=0.005)) as f:
        give(f, old_mission(12))
        before = held(f)
        _when_uploading(f, lambda v, now: v.reboot(now))
        with Link(f.connection(1)) as link:
            report = upload_transactionally(
                link,
                [(MissionType.MISSION, file_items(300))],
                timeouts=timeouts,
                heartbeat_timeout=5,
            )
        after = held(f)
        rebooted = any(e.kind == "rebooted" for e in f.events())
    # how the upload ends (a timeout, or ERROR for items after the reboot) is the vehicle's
    assert rebooted and not report.ok
    assert "previous mission (13 items) restored and verified" in report.error, report.error
    assert same(before, after)


def test_a_vehicle_gone_silent_mid_upload_is_reported_as_unknown_not_restored():
    # Silent after 120 messages: the backup download takes about 15 and our heartbeats a
    # few, so the vehicle stops answering about 100 items into the 300-item upload.
    with fleet(Faults(delay=0.005, silent_after=120)) as f:
        give(f, old_mission(12))
        with Link(f.connection(1)) as link:
            report = upload_transactionally(
                link,
                [(MissionType.MISSION, file_items(300))],
                timeouts=FAST,
                heartbeat_timeout=5,
            )
    assert not report.ok
    text = report.error
    assert "mission upload timed out" in text, text
    assert "restore of the previous mission failed (mission upload timed out" in text, text
    assert text.endswith("the vehicle's mission is unknown"), text
    assert report.lists[0].restored is False and report.lists[0].holds == "unknown"


def test_a_precheck_refusal_sends_nothing_and_leaves_the_vehicle_as_it_was():
    from planner.errors import MavplanError

    def refuse(info):
        raise MavplanError(f"vehicle 1 (sysid {info.system_id}): item 3 cannot be stored")

    with fleet() as f:
        give(f, old_mission(4))
        before = held(f)
        with Link(f.connection(1)) as link:
            report = upload_transactionally(
                link, [(MissionType.MISSION, file_items(9))], precheck=refuse, heartbeat_timeout=5
            )
        after = held(f)
        kinds = [e.kind for e in f.events()]
    assert report.error == "vehicle 1 (sysid 1): item 3 cannot be stored; nothing was sent"
    assert report.lists[0].holds == "unchanged" and report.lists[0].restored is None
    assert same(before, after) and "received" not in kinds and "nack" not in kinds


def test_ctrl_c_during_a_parallel_upload_restores_every_vehicle():
    from groundstation.targets import UploadOptions, UploadTarget
    from groundstation.upload import upload_all

    config = VehicleConfig(faults=Faults(delay=0.005))
    with Fleet(2, base_port=None, config=config) as f:
        for k in (1, 2):
            f.call(lambda v, now: v.store(old_mission(12)), k)
        targets = [UploadTarget(str(k), f.connection(k), tuple(file_items(300))) for k in (1, 2)]

        def press_ctrl_c():
            f.wait_for(lambda fl: all(v.server.uploading() for v in fl.vehicles), 10)
            _thread.interrupt_main()

        threading.Thread(target=press_ctrl_c, daemon=True).start()
        outcomes = upload_all(targets, UploadOptions(), show_progress=False)
        stored = [f.vehicle(k).items() for k in (1, 2)]
    for o in outcomes:
        assert not o.ok and "cancelled by Ctrl-C" in o.error, o.error
        assert o.error.endswith("previous mission (13 items) restored and verified"), o.error
    # seq 0 was read back as the vehicle's home (AP_Mission::read_cmd_from_storage(0)) and
    # restored as that; every real item is the old one
    assert all(same(s[1:], old_mission(12)[1:]) for s in stored)
