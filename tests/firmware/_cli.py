"""mavplan's own commands, as an operator runs them, for the firmware tests."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import replace

from click.testing import CliRunner, Result

from groundstation.cli import main
from groundstation.link import Link
from groundstation.protocol.results import VehicleNotFound
from groundstation.protocol.timing import Timeouts
from groundstation.transfer import download_mission
from mavproto.items import MissionItem, MissionType
from mavproto.profiles import AutopilotProfile


def mavplan(*args: str) -> Result:
    """``mavplan ARGS`` in this process (click's runner), wide enough not to wrap errors."""
    return CliRunner(env={"COLUMNS": "300"}).invoke(main, list(args))


def mavplan_process(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """``python -m groundstation.cli ARGS`` in a process of its own, as an operator runs it."""
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "COLUMNS": "300"},
    )


def words(result: Result) -> str:
    """The output on one line, whitespace collapsed (a table cell may wrap)."""
    return " ".join(result.output.split())


def held(
    connection: str,
    mission_type: int = MissionType.MISSION,
    *,
    system_id: int | None = None,
    signing_key: bytes | None = None,
) -> list[MissionItem]:
    """What the firmware holds of ``mission_type``, read by download over ``connection``
    (the vehicle's second port in these tests, never the link under test).

    A SITL TCP port serves one client at a time and takes the next only once it has
    read the last one's close (``UARTDriver::_check_connection``): a port just left by
    another reader may stay silent a moment, so a silent port is tried once more.
    """
    for attempt in (1, 2):
        try:
            with Link(connection, signing_key=signing_key) as link:
                items, _ = download_mission(
                    link,
                    mission_type,
                    system_id=system_id,
                    timeouts=Timeouts(ack=1.0, item=0.25, retries=5),
                    heartbeat_timeout=10,
                )
            return items
        except VehicleNotFound:
            if attempt == 2:
                raise
            time.sleep(1.0)
    raise AssertionError("unreachable")


def same_as_stored(
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    profile: AutopilotProfile,
    mission_type: int = MissionType.MISSION,
    *,
    home: bool = True,
) -> str | None:
    """None if ``got`` is ``sent`` as ``profile`` stores it (item by item, as on the wire,
    seq and current aside);
    else the first difference. With ``home`` item 0 is the vehicle's own home: its
    command and frame must match, not its position."""
    if len(sent) != len(got):
        return f"{len(sent)} items sent, {len(got)} held"
    for i, (a, b) in enumerate(zip(sent, got, strict=True)):
        want = profile.stored(replace(a, mission_type=int(mission_type)), MissionType(mission_type))
        if home and i == 0:
            want = replace(want, x=b.x, y=b.y, z=b.z)
        if not want.same_on_wire(b):
            return f"item {i}: {want.wire_difference(b)}"
    return None
