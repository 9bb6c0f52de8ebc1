"""PX4 hands fence items back in frame 5 with autocontinue 0, and so does our simulator.

PX4 SITL (v1.17) returns a fence uploaded in frame 6 with autocontinue 1 as frame 5,
autocontinue 0, altitude as sent (MavlinkMissionManager::send_mission_item fills a zeroed
item from the stored fence point); before the profile said so, ``mavplan upload --fence``
to PX4 was rolled back ("fence item 0 differs in autocontinue"). The simulator stores with
the same profile, so an upload to it must verify and hold what PX4 would.
"""

from __future__ import annotations

import pytest

from groundstation.fence import fence_items
from groundstation.link import Link
from groundstation.transfer import download_mission, upload_mission
from mavproto.items import MissionType
from sitl_mock.fleet import Fleet
from sitl_mock.vehicle import VehicleConfig

pytestmark = pytest.mark.timeout(60)

ZONE = ((45.76, 126.64), (45.77, 126.64), (45.77, 126.66), (45.76, 126.66))


def test_a_fence_verifies_on_our_px4_and_comes_back_as_px4_hands_it_back():
    sent = fence_items([ZONE])
    assert {(it.frame, it.autocontinue) for it in sent} != {(5, 0)}  # not already PX4's
    with (
        Fleet(1, base_port=None, config=VehicleConfig(autopilot="px4")) as f,
        Link(f.connection(1)) as link,
    ):
        report = upload_mission(link, sent, MissionType.FENCE, system_id=1)
        got, _ = download_mission(link, MissionType.FENCE, system_id=1)
    assert report.verified and report.items == 4
    assert [(it.frame, it.autocontinue, it.param1) for it in got] == [(5, 0, 4.0)] * 4
    assert [(it.wire_x, it.wire_y, it.z) for it in got] == [
        (it.wire_x, it.wire_y, it.z) for it in sent
    ]
