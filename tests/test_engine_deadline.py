"""Every upload and download has a total deadline and a maximum count (fake clock, no sockets).

The lying vehicle of issue 12: it answers MISSION_COUNT 65535 (or any count)
and then trickles one item every 7.5 s, just inside the 9 s stall timeout, so
without a schedule the transfer never ends.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from dataclasses import replace

import pytest

from groundstation.protocol.engine import (
    MAX_MISSION_COUNT,
    Download,
    Transfer,
    Upload,
    item_budget,
    schedule_budget,
)
from groundstation.protocol.results import ProtocolViolation, TransferError, TransferTimeout
from groundstation.protocol.timing import Timeouts
from mavproto.results import MissionResult
from tests.test_protocol_engine import SYS, ack, count, item_msg, items, request

pytestmark = pytest.mark.timeout(60)
T = Timeouts()
Script = Iterator[tuple[float, object]]


def drive(transfer: Transfer, script: Script, horizon: float = 1e7) -> tuple[float, list]:
    """Run ``transfer`` on a fake clock against a vehicle that sends ``script`` (time, message).

    The vehicle keeps its own pace, whatever the ground station sends; the
    engine is polled exactly at its deadlines. Returns (end time, messages sent).
    """
    now = 0.0
    sent = list(transfer.start(now))
    pending = next(script, None)
    while not transfer.done:
        wake = transfer.deadline if transfer.deadline is not None else math.inf
        if pending is not None and pending[0] <= wake:
            now = pending[0]
            sent += transfer.receive(pending[1], now)
            pending = next(script, None)
        else:
            assert wake < horizon, "the transfer has no deadline"
            now = wake
            sent += transfer.poll(now)
    return now, sent


def trickled_download(n: int, period: float, first: float = 0.1) -> Script:
    """MISSION_COUNT(n) at ``first``, then item k at ``first + period * (k + 1)``."""
    yield first, count(n)
    template = items(1)[0]
    for k in range(n):
        yield first + period * (k + 1), item_msg(replace(template, seq=k))


def trickled_requests(n: int, period: float) -> Script:
    """A vehicle asking for item k at ``period * (k + 1)``, then ACCEPTED."""
    for k in range(n):
        yield period * (k + 1), request(k)
    yield period * (n + 1), ack(MissionResult.ACCEPTED)


def download() -> Download:
    return Download(target_system=SYS, timeouts=T)


def test_a_count_beyond_every_autopilot_is_refused_before_any_item_is_asked():
    d = download()
    end, sent = drive(d, trickled_download(65535, 7.5))
    assert isinstance(d.error, ProtocolViolation)
    assert "65535 items, more than any supported autopilot holds (at most 65534)" in str(d.error)
    assert end == pytest.approx(0.1)  # at once, on the count
    kinds = [m.get_type() for m in sent]
    assert kinds == ["MISSION_REQUEST_LIST", "MISSION_ACK"]
    assert sent[-1].type == MissionResult.OPERATION_CANCELLED


@pytest.mark.parametrize("n", [MAX_MISSION_COUNT, 1000, 3])
def test_a_vehicle_trickling_one_item_every_7_5_s_times_out_naming_the_deadline(n):
    d = download()
    end, sent = drive(d, trickled_download(n, 7.5))
    assert isinstance(d.error, TransferTimeout), d.error
    text = str(d.error)
    assert "behind the deadline" in text and f"for all {n})" in text, text
    assert f"{schedule_budget(n, T):.6g} s for all" in text
    # one item came at 7.6 s; the second was due by 0.1 + 9 + 2 * 1.5 = 12.1 s
    assert len(d.items) == 1
    assert end == pytest.approx(0.1 + schedule_budget(2, T))
    assert sent[-1].get_type() == "MISSION_ACK"
    assert sent[-1].type == MissionResult.OPERATION_CANCELLED


def test_items_within_their_budget_finish_and_the_end_is_never_past_the_total_deadline():
    n, period = 200, 0.95 * item_budget(T)
    d = download()
    end, _ = drive(d, trickled_download(n, period))
    assert d.error is None and len(d.result) == n
    assert end <= 0.1 + schedule_budget(n, T)


def test_a_pace_just_over_the_budget_fails_when_the_slack_is_spent():
    # 1.58 s per item against 1.5 s: item m is late once 1.58 m > 9 + 1.5 m, m > 112.5
    n = 500
    d = download()
    end, _ = drive(d, trickled_download(n, 1.58))
    assert isinstance(d.error, TransferTimeout)
    assert len(d.items) == 112
    assert end == pytest.approx(0.1 + schedule_budget(113, T))


def test_an_upload_to_a_vehicle_requesting_every_7_5_s_times_out_naming_the_deadline():
    n = 50
    up = Upload(items(n), target_system=SYS, timeouts=T)
    end, sent = drive(up, trickled_requests(n, 7.5))
    assert isinstance(up.error, TransferTimeout)
    assert "behind the deadline" in str(up.error) and f"for all {n})" in str(up.error)
    # request 0 at 7.5 s (due by 10.5), request 1 at 15 s is later than 12 s
    assert end == pytest.approx(schedule_budget(2, T))
    assert up.error.item == 1
    assert sent[-1].type == MissionResult.OPERATION_CANCELLED


def test_an_upload_at_a_healthy_pace_ends_accepted_within_its_deadline():
    n = 40
    up = Upload(items(n), target_system=SYS, timeouts=T)
    end, _ = drive(up, trickled_requests(n, 1.0))
    assert up.error is None and up.result == n
    assert end <= schedule_budget(n, T)


def test_the_deadline_follows_the_links_timing():
    slow = Timeouts.for_link(6.0)  # --timeout 6: four times the default
    assert item_budget(slow) == pytest.approx(4 * item_budget(T))
    d = Download(target_system=SYS, timeouts=slow)
    drive(d, trickled_download(300, 4 * 1.58))  # the 1.58 s case, four times slower
    assert isinstance(d.error, TransferTimeout) and len(d.items) == 112


def test_an_upload_larger_than_any_autopilot_is_refused_before_sending():
    with pytest.raises(TransferError, match=r"refused: 65535 items.*nothing was sent"):
        Upload(items(65535), target_system=SYS, timeouts=T)


# -- the same lying vehicle over real UDP ------------------------------------------------


class LyingVehicle:
    """A scripted vehicle on 127.0.0.1: MISSION_COUNT ``count``, then one item every ``period`` s.

    It ignores every re-request (its pace is its own), as the lying vehicle of
    issue 12 did; HEARTBEAT at 5 Hz as an ArduPlane.
    """

    def __init__(self, count: int, period: float) -> None:
        from mavproto.mavlink2 import mavutil
        from tests.transfer_helpers import free_udp_port

        self.port = free_udp_port()
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{self.port}", source_system=1, source_component=1, dialect="common"
        )
        self.count, self.period = count, period
        self.sent_items = 0
        self.cancelled = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import time

        from groundstation.protocol.engine import item_to_message, mavlink

        template = items(1)[0]
        next_beat, counted_at = 0.0, None
        while not self._stop.is_set():
            now = time.monotonic()
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if not self.conn.clients:  # nobody to answer yet (udpin learns the sender)
                continue
            if now >= next_beat:
                next_beat = now + 0.2
                self.conn.mav.heartbeat_send(
                    mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4
                )
            if msg is not None and msg.get_type() == "MISSION_REQUEST_LIST" and counted_at is None:
                counted_at = now
                self.conn.mav.mission_count_send(255, 190, self.count, 0)
            if msg is not None and msg.get_type() == "MISSION_ACK":
                self.cancelled = msg.type == MissionResult.OPERATION_CANCELLED
            due = None if counted_at is None else counted_at + self.period * (self.sent_items + 1)
            if due is not None and self.sent_items < self.count and now >= due:
                it = replace(template, seq=self.sent_items)
                self.conn.mav.send(item_to_message(it, 255, 190))
                self.sent_items += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.conn.close()

    def __enter__(self) -> LyingVehicle:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _download_cli(port: int, out, *extra: str):
    from click.testing import CliRunner

    from groundstation.cli import main

    return CliRunner().invoke(
        main, ["download", f"udpout:127.0.0.1:{port}", "-o", str(out), *extra]
    )


def test_download_from_a_trickling_vehicle_over_udp_ends_at_its_deadline(tmp_path):
    # --timeout 1 --retries 2: 3 s stall, 0.5 s per item; one item every 2 s comes 1 s
    # inside the stall timeout (room for a busy machine) but behind the schedule (item 3 is
    # due by 4.5 s and comes at 6 s)
    import time

    out = tmp_path / "got.waypoints"
    with LyingVehicle(count=400, period=2.0) as v:
        t0 = time.monotonic()
        res = _download_cli(v.port, out, "--timeout", "1", "--retries", "2")
        elapsed = time.monotonic() - t0
        deadline = time.monotonic() + 30  # the vehicle's thread reads the cancel when it can
        while not v.cancelled and time.monotonic() < deadline:
            time.sleep(0.01)
        cancelled = v.cancelled
    assert res.exit_code == 1, res.output
    assert "behind the deadline" in res.output and "for all 400" in res.output, res.output
    assert "Traceback" not in res.output and len(res.output.strip().splitlines()) == 1
    assert not out.exists()
    assert cancelled  # the vehicle was told (OPERATION_CANCELLED)
    assert elapsed < 60  # bounded: without the schedule this ran for 400 x 2 s


def test_download_of_a_count_beyond_every_autopilot_over_udp_is_refused(tmp_path):
    out = tmp_path / "got.waypoints"
    with LyingVehicle(count=65535, period=7.5) as v:
        res = _download_cli(v.port, out, "--timeout", "0.3", "--retries", "2")
        sent = v.sent_items
    assert res.exit_code == 1, res.output
    assert "65535 items, more than any supported autopilot holds (at most 65534)" in res.output
    assert sent == 0 and not out.exists()
