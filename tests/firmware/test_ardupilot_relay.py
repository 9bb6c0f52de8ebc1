"""mavplan against ArduPlane 4.5.7 SITL over a bad link: loss, delay, an outage, a lost link.

The firmware sends its SERIAL0 over UDP to a :class:`sitl_mock.relay.LossyProxy`
(``--serial0 udpclient:127.0.0.1:<proxy.port>``), which relays it to mavplan listening
on ``udpin:127.0.0.1:<target port>``; whatever mavplan answers goes back the same way.
The relay spoils both directions alike. What the vehicle holds is read over its second
port (SERIAL1, TCP), which the relay does not touch. One vehicle serves the module;
each test sets the relay up as it needs and leaves it clean.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, replace

import pytest

from groundstation.formats.waypoints import read_waypoints, write_waypoints
from mavproto.items import MissionItem
from mavproto.profiles import get_profile
from mavproto.synthetic import file_items
from sitl_firmware import FirmwareVehicle, VehicleSpec
from sitl_firmware.scenario import CMAC
from sitl_mock.relay import LossyProxy, mavlink2_msgid
from tests.firmware._cli import held, mavplan, same_as_stored, words
from tests.transfer_helpers import free_udp_port

pytestmark = [pytest.mark.firmware, pytest.mark.timeout(180)]

PLANE = get_profile("ardupilot-plane")
MISSION_ITEM_INT = 73
LOSS, DELAY = 0.10, 0.100  # each way


@dataclass
class Relayed:
    vehicle: FirmwareVehicle
    proxy: LossyProxy
    connection: str  # what mavplan uses: udpin on the relay's target port

    def spoil(self, loss: float = LOSS, delay: float = DELAY, drop=None) -> None:
        self.proxy.loss, self.proxy.delay, self.proxy.drop = loss, delay, drop

    def clean(self) -> None:
        self.spoil(0.0, 0.0, None)


@pytest.fixture(scope="module")
def relayed(ardupilot_firmware, module_firmware_fleet):
    gs_port = free_udp_port()
    with LossyProxy(gs_port, seed=11) as proxy:
        spec = VehicleSpec("1", 1, CMAC, 0.0, "plane", serial0=f"udpclient:127.0.0.1:{proxy.port}")
        fleet = module_firmware_fleet(ardupilot_firmware, [spec])
        yield Relayed(fleet.vehicles[0], proxy, f"udpin:127.0.0.1:{gs_port}")


@pytest.fixture
def link(relayed):
    try:
        yield relayed
    finally:
        relayed.clean()


def mission(n: int, lat: float = CMAC[0], lon: float = CMAC[1]) -> list[MissionItem]:
    """Home and ``n`` waypoints near the vehicle, altitudes whole metres (ArduPilot keeps cm)."""
    return [replace(it, z=float(round(it.z))) for it in file_items(n, lat=lat, lon=lon)]


class Outage:
    """A relay rule: after ``after`` MISSION_ITEM_INTs from mavplan, lose every datagram,
    both ways, for ``seconds`` (math.inf: the link is lost for good)."""

    def __init__(self, after: int, seconds: float) -> None:
        self.after, self.seconds = after, seconds
        self.items = 0
        self.began: float | None = None

    def __call__(self, datagram: bytes, toward_target: bool) -> bool:
        now = time.monotonic()
        if self.began is not None:
            return now - self.began < self.seconds
        if not toward_target and mavlink2_msgid(datagram) == MISSION_ITEM_INT:
            self.items += 1
            if self.items > self.after:
                self.began = now
                return True
        return False


def put(relayed: Relayed, items: list[MissionItem], tmp_path, name: str, *extra: str):
    """``mavplan upload`` of ``items`` over the relay; the result and the file's items (as
    written: 8 decimals, what mavplan sends)."""
    path = tmp_path / f"{name}.waypoints"
    write_waypoints(path, items)
    result = mavplan("upload", str(path), "--to", f"1={relayed.connection}", *extra)
    return result, read_waypoints(path)


@pytest.mark.timeout(300)
def test_a_100_item_mission_verifies_through_10_percent_loss_and_100_ms_each_way(link, tmp_path):
    v = link.vehicle
    items = mission(99)  # 100 on the wire: ArduPilot's home is seq 0
    link.spoil()
    t0 = time.monotonic()
    result, sent = put(link, items, tmp_path, "hundred")
    seconds = time.monotonic() - t0
    link.clean()
    assert result.exit_code == 0, result.output
    assert link.proxy.dropped > 0  # the link did lose datagrams
    assert same_as_stored(sent, held(v.check_connection), PLANE) is None
    print(f"100 items, 10% loss + 100 ms each way: {seconds:.1f} s; {words(result)[-300:]}")


def test_an_outage_mid_upload_ends_with_the_previous_mission_restored_and_verified(link, tmp_path):
    v = link.vehicle
    previous = mission(11, lat=CMAC[0] + 0.01)
    assert put(link, previous, tmp_path, "previous")[0].exit_code == 0
    before = held(v.check_connection)
    assert len(before) == 12
    outage = Outage(after=20, seconds=12.0)
    link.spoil(drop=outage)
    result, _ = put(link, mission(60), tmp_path, "new")
    link.clean()
    assert outage.began is not None, "the outage never began"
    assert result.exit_code == 1, result.output
    text = words(result)
    assert "previous mission (12 items) restored and verified" in text, text
    assert "Traceback" not in result.output
    assert same_as_stored(before, held(v.check_connection), PLANE) is None


def test_a_link_lost_for_good_mid_upload_ends_saying_what_the_vehicle_may_hold(link, tmp_path):
    v = link.vehicle
    done, _ = put(link, mission(11, lat=CMAC[0] - 0.01), tmp_path, "previous")
    assert done.exit_code == 0, done.output
    previous = held(v.check_connection)
    outage = Outage(after=20, seconds=math.inf)
    link.spoil(drop=outage)
    result, new = put(link, mission(60), tmp_path, "new", "--timeout", "1")
    link.clean()
    assert outage.began is not None
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    text = words(result)
    # mavplan claims nothing it cannot know: the restore never reached the vehicle and
    # the last download neither, so it says the mission is unknown
    assert "restore of the previous mission failed" in text, text
    assert text.endswith("the vehicle's mission is unknown"), text
    # and rightly: the firmware holds neither list, but the new mission's first k items
    # over the previous one (MissionItemProtocol::handle_mission_item replaces item by
    # item as they come; handle_mission_count truncates only to the new count, 61)
    now = held(v.check_connection)
    k = 0
    while (
        k < min(len(now), len(new))
        and same_as_stored(new[k : k + 1], now[k : k + 1], PLANE, home=k == 0) is None
    ):
        k += 1
    assert 1 < k < len(new), f"{k} of the new items held"
    assert len(now) == max(len(previous), k)
    assert same_as_stored(previous[k:], now[k:], PLANE, home=False) is None
    # items 0..N-1 were requested after, so stored; N, and N+1 which a resend sends
    # along (Upload._resend), may have reached the vehicle while its next request did not
    stalled = re.search(r"waiting for a request after item (\d+)", text)
    assert stalled, text
    assert int(stalled[1]) <= k <= int(stalled[1]) + 2, (k, text)
    print(
        f"lost link: the vehicle holds new items 0..{k - 1} over the previous mission; "
        + text[-300:]
    )
