"""Our simulator answers like the firmware: the same scripted sessions on both (issue 19).

Each session of :mod:`benchmarks.differential` (plain upload, duplicates, a lost
final ACK, download / clear / a second sender during an upload, fence, set
current, an upload while flying AUTO) runs once per autopilot on sitl_mock and
once on the real firmware (ArduPlane 4.5.7, PX4 SIH airplane); every answer is
compared, after the normalisation the harness documents (re-requests dropped).
Firmware comes from MAVPLAN_ARDUPILOT_DIR / MAVPLAN_PX4_DIR (default
../shared/ardupilot, ../shared/px4 beside the repository); without it the tests
skip, or fail when env CI is set.
"""

from __future__ import annotations

import os
from functools import cache

import pytest

from sitl_firmware import differential as diff

# What each session must show on the firmware, so that a session which went wrong on
# both sides the same way (no answers, a failed download) cannot pass.
EXPECT = {
    "plain": ("ACK ACCEPTED",),
    "duplicate": ("ACK ACCEPTED",),
    "lost_ack": ("ACK ACCEPTED",),
    "download_during_upload": ("ACK ACCEPTED",),
    "clear_during_upload": ("ACK ACCEPTED",),
    "second_sender": ("to 254", "ACK ACCEPTED"),
    "fence": ("ACK ACCEPTED fence", "4 items"),
    "set_current": ("seq 2",),
    "upload_in_flight": ("MISSION_CURRENT reached", "True"),
}


def _firmware_or_skip(autopilot: str):
    directory = diff.firmware_dir(autopilot)
    why = None
    if directory is None or not directory.exists():
        why = f"no {autopilot} firmware (set {_env(autopilot)})"
    else:
        from sitl_firmware import FirmwareError, find_firmware

        try:
            find_firmware(directory)
        except FirmwareError as exc:
            why = f"{autopilot} firmware unusable: {exc}"
    if why is not None:
        if os.environ.get("CI"):
            pytest.fail(why)
        pytest.skip(why)
    return directory


def _env(autopilot: str) -> str:
    return "MAVPLAN_ARDUPILOT_DIR" if autopilot.startswith("ardupilot") else "MAVPLAN_PX4_DIR"


@cache
def _records(autopilot: str, kind: str) -> dict[str, diff.Record]:
    names = list(diff.SESSIONS)
    if kind == "sim":
        with diff.sim_target(autopilot) as target:
            return diff.run_sessions(target, names)
    with diff.firmware_target(autopilot) as target:
        return diff.run_sessions(target, names)


@pytest.mark.timeout(420)  # the first test of an autopilot runs all its sessions on both
@pytest.mark.parametrize("autopilot", diff.AUTOPILOTS)
@pytest.mark.parametrize("session", list(diff.SESSIONS))
def test_simulator_answers_like_firmware(autopilot: str, session: str) -> None:
    _firmware_or_skip(autopilot)
    from sitl_firmware import FirmwareError

    try:
        fw = _records(autopilot, "firmware")[session]
    except FirmwareError as exc:  # did not start: a setup problem, not a difference
        if os.environ.get("CI"):
            pytest.fail(f"{autopilot} firmware did not start: {exc}")
        pytest.skip(f"{autopilot} firmware did not start: {exc}")
    sim = _records(autopilot, "sim")[session]
    text = "\n".join(fw.lines())
    for needle in EXPECT[session]:
        assert needle in text, f"firmware session {session} went wrong:\n{text}"
    assert "download failed" not in text
    pending = diff.PENDING.get((autopilot, session), ())
    unexplained = [d for d in diff.differences(sim, fw) if not d.startswith(pending or ("\0",))]
    assert not unexplained, "simulator differs from the firmware:\n" + "\n".join(unexplained)


def test_differences_are_found() -> None:
    """The comparison itself: a changed answer or a missing step is a difference."""
    a = diff.Record("s", [("COUNT 2", ["REQUEST 0"]), ("ITEM 0", ["REQUEST 1"])])
    b = diff.Record("s", [("COUNT 2", ["REQUEST 0"]), ("ITEM 0", ["ACK ERROR"])])
    assert diff.differences(a, a) == []
    assert diff.differences(a, b) == ["ITEM 0: sim REQUEST 1 | firmware ACK ERROR"]
    c = diff.Record("s", a.steps[:1])
    assert diff.differences(c, a) == ["steps: sim 1 | firmware 2"]
