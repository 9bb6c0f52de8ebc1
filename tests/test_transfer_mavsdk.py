"""mavplan's uploader against a real third-party vehicle side: MAVSDK's MissionRawServer.

MAVSDK (system 1, MAV_AUTOPILOT_GENERIC) dials ``udpout`` to our ``udpin``
link, as docs/protocol.md describes. Everything runs on 127.0.0.1 with fresh ports.
"""

from __future__ import annotations

import time

import pytest

from groundstation.link import Link
from groundstation.protocol.results import TransferTimeout
from groundstation.protocol.timing import Timeouts
from groundstation.transfer import (
    HOME_DROPPED,
    clear_mission,
    download_mission,
    upload_mission,
)
from mavproto.items import MissionType
from tests.transfer_helpers import LossyProxy, file_items, free_udp_port, mavsdk_vehicle

pytestmark = pytest.mark.timeout(30)


@pytest.fixture
def peer():
    port = free_udp_port()
    with Link(f"udpin:127.0.0.1:{port}") as link, mavsdk_vehicle(port) as vehicle:
        yield link, vehicle


def test_upload_is_verified_and_mavsdk_received_every_item_exactly(peer):
    link, vehicle = peer
    items = file_items(50)
    report = upload_mission(link, items, heartbeat_timeout=5)
    assert report.verified and report.items == 50
    assert report.autopilot == "generic" and report.home_rule.startswith(HOME_DROPPED)
    deadline = time.monotonic() + 2
    while not vehicle["incoming"] and time.monotonic() < deadline:
        time.sleep(0.01)
    result, plan, *_ = vehicle["incoming"][-1]
    assert result.name == "SUCCESS"
    got = plan.mission_items
    assert len(got) == 50
    for sent, item in zip(items[1:], got, strict=True):  # line 0 (home) dropped
        assert item.x == sent.wire_x and item.y == sent.wire_y
        assert item.command == sent.command and item.frame == sent.frame
    assert got[0].seq == 0


def test_download_then_clear_then_download_empty(peer):
    link, _ = peer
    upload_mission(link, file_items(20), heartbeat_timeout=5)
    items, info = download_mission(link)
    assert len(items) == 20 and info.system_id == 1
    assert all(a.same_on_wire(b) for a, b in zip(file_items(20)[1:], items, strict=True))
    clear_mission(link)
    assert download_mission(link)[0] == []


def test_1000_items_upload_verified(peer):
    # its speed is measured in benchmarks/, not asserted on a busy machine
    link, _ = peer
    report = upload_mission(link, file_items(1000), heartbeat_timeout=5)
    assert report.verified and report.items == 1000


def test_5_percent_loss_with_duplicates_still_ends_verified():
    # MAVSDK's server gives up after 4 re-requests without an ACK, so heavy loss is
    # tested against sitl_mock (ArduPilot-like: re-requests for 8 s).
    gcs_port = free_udp_port()
    with (
        Link(f"udpin:127.0.0.1:{gcs_port}") as link,
        LossyProxy(gcs_port, loss=0.05, duplicate=0.1, seed=7) as proxy,
        mavsdk_vehicle(proxy.port),
    ):
        report = upload_mission(link, file_items(60), heartbeat_timeout=5)
        assert report.verified and report.items == 60
        assert proxy.dropped > 0 and report.resent > 0


def test_vehicle_that_stops_answering_times_out_within_the_configured_bound():
    gcs_port = free_udp_port()
    timeouts = Timeouts(ack=0.3, item=0.1, retries=2)
    with (
        Link(f"udpin:127.0.0.1:{gcs_port}") as link,
        LossyProxy(gcs_port) as proxy,
        mavsdk_vehicle(proxy.port),
    ):
        link.wait_heartbeat(timeout=5)
        proxy.loss = 1.0  # the vehicle goes silent
        t0 = time.perf_counter()
        with pytest.raises(
            TransferTimeout, match=r"vehicle 1 \(sysid 1\): mission upload timed out"
        ):
            upload_mission(link, file_items(10), timeouts=timeouts)
        elapsed = time.perf_counter() - t0
    # never before the configured bound; after it only by what a busy machine adds
    assert timeouts.give_up_after() - 0.05 <= elapsed < timeouts.give_up_after() + 20


def test_fence_and_rally_types_round_trip(peer):
    link, _ = peer
    for kind in (MissionType.FENCE, MissionType.RALLY):
        items = file_items(5)[1:]
        report = upload_mission(link, items, kind, heartbeat_timeout=5)
        assert report.verified and report.items == 5 and report.mission_type == kind
