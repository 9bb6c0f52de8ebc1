"""`mavplan sitl --firmware` and `mavplan demo --firmware` against the real firmware."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from groundstation.demo import run_demo

pytestmark = pytest.mark.firmware

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "missions" / "cmac-2x6-firmware.yaml"


def _alive(pid: int) -> bool:
    stat = Path(f"/proc/{pid}/stat")
    try:
        return stat.read_text().split()[2] != "Z"
    except (OSError, IndexError):
        return False


def _sitl(firmware, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "groundstation.cli",
            "sitl",
            "--firmware",
            str(firmware.root),
            *args,
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _pids(stdout: str) -> list[int]:
    return [int(p) for p in re.findall(r" pid (\d+): --to ", stdout)]


def _assert_all_stopped(pids: list[int]) -> None:
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.1)
    assert not [p for p in pids if _alive(p)], "firmware processes left running"


@pytest.mark.timeout(150)
@pytest.mark.parametrize("which", ["ardupilot", "px4"])
def test_sitl_firmware_starts_the_scenario_prints_the_connections_and_stops_them(
    which, ardupilot_firmware, px4_firmware
):
    firmware = ardupilot_firmware if which == "ardupilot" else px4_firmware
    proc = _sitl(firmware, "--scenario", str(SCENARIO), "--speedup", "5", "--duration", "2")
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err
    label = "ArduPilot" if which == "ardupilot" else "PX4"
    form = r"tcp:127\.0\.0\.1:57\d0" if which == "ardupilot" else r"udpout:127\.0\.0\.1:1860\d"
    for vid in ("1", "2"):
        assert re.search(rf"vehicle {vid}: {label} sysid {vid} pid \d+: --to {vid}={form}", out)
    if which == "ardupilot":
        assert "AIRSPEED_CRUISE=12.58" in out and "ROLL_LIMIT_DEG=13.3" in out
    assert "ready to arm" in out
    _assert_all_stopped(_pids(out))


@pytest.mark.timeout(120)
def test_sitl_firmware_stops_every_vehicle_on_ctrl_c(ardupilot_firmware):
    proc = _sitl(ardupilot_firmware, "--vehicles", "2", "--speedup", "5")
    lines = []
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "Ctrl-C stops every vehicle" in line or not line:
                break
        pids = _pids("".join(lines))
        assert len(pids) == 2, "".join(lines)
        assert all(_alive(p) for p in pids)
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    _assert_all_stopped(pids)


@pytest.mark.timeout(300)
def test_demo_on_ardupilot_firmware_flies_every_task_and_reports_from_its_telemetry(
    ardupilot_firmware, tmp_path
):
    lines: list[str] = []
    report = run_demo(
        tmp_path / "demo", firmware=ardupilot_firmware.root, echo=lines.append, show_progress=False
    )
    assert report.flown_by == "ArduPilot firmware"
    assert report.ok, "\n".join(report.lines())
    scenario_floor = 150 - 10  # safety_distance - max_deviation
    for v in report.vehicles:
        assert v.finished and v.in_order and not v.breaches
        # the scenario ends with a landing: ArduPlane glides it, flares and disarms on the
        # ground (Plane::disarm_if_autoland_complete), rolled out near its NAV_LAND point
        assert v.lands and v.landed_m < 300.0
        assert all(t.reached and t.closest_m <= t.radius_m for t in v.visits)
        assert min(v.clearance_m.values()) >= scenario_floor
        assert v.flown_length_m > 0.9 * v.planned_length_m
    doc = json.loads((tmp_path / "demo" / "report.json").read_text())
    assert doc["flown_by"] == "ArduPilot firmware" and doc["ok"] is True
    assert (tmp_path / "demo" / "flown.png").stat().st_size > 50_000
    assert any("started 2 ArduPilot firmware vehicles" in ln for ln in lines)
    # the README's example is what the demo printed
    from tests.test_readme_examples import matches

    example = _readme_example("mavplan demo --firmware ../shared/ardupilot")
    printed = _as_on_a_quiet_machine("\n".join([*lines, *report.lines()]))
    assert matches(example.expected, printed), printed


def _as_on_a_quiet_machine(text: str) -> str:
    """``text`` with each vehicle's port numbered as if no other firmware ran here: the
    README shows instances 0, 1, ... (another fleet on the machine shifts them)."""
    for pattern, base, step in (
        (r"tcp:127\.0\.0\.1:(\d+)", 5760, 10),
        (r"udpout:127\.0\.0\.1:(186\d\d)", 18600, 1),
    ):
        ports: list[str] = []
        for port in re.findall(pattern, text):
            if port not in ports:
                ports.append(port)
        for k, port in enumerate(ports):
            text = re.sub(rf":{port}\b", f":{base + step * k}", text)
    return text


def _readme_example(command_start: str):
    from tests.test_readme_examples import FIRMWARE

    return next(e for e in FIRMWARE if e.command.startswith(command_start))


@pytest.mark.timeout(150)
@pytest.mark.parametrize("which", ["ardupilot", "px4"])
def test_the_readme_sitl_firmware_examples_print_what_the_command_prints(
    which, ardupilot_firmware, px4_firmware
):
    from tests.test_readme_examples import matches

    firmware = ardupilot_firmware if which == "ardupilot" else px4_firmware
    example = _readme_example(f"mavplan sitl --firmware ../shared/{which} ")
    args = example.argv[3:]  # after sitl --firmware DIR
    proc = _sitl(firmware, *args, "--duration", "1")
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err
    out = _as_on_a_quiet_machine(out)
    assert matches(example.expected, out), f"README:\n{example.expected}\nprinted:\n{out}"
    _assert_all_stopped(_pids(out))


@pytest.mark.timeout(400)
def test_demo_on_px4_firmware_flies_and_lands_a_one_vehicle_scenario(px4_firmware, tmp_path):
    """PX4 at x4 (its 5 s transfer timeout): one vehicle, two tasks of the firmware scenario,
    the fence verified, the landing PX4 requires to arm, the report from its telemetry."""
    import yaml

    doc = yaml.safe_load(SCENARIO.read_text())
    doc["name"] = "cmac-1x2-px4"
    doc["vehicles"] = [doc["vehicles"][1]]
    doc["tasks"] = [t for t in doc["tasks"] if t["id"] in ("t5", "t6")]
    doc["mission"]["altitude"] = 50  # a shorter climb and landing approach (14 x altitude)
    scenario = tmp_path / "one.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    lines: list[str] = []
    report = run_demo(
        tmp_path / "demo",
        scenario_path=scenario,
        firmware=px4_firmware.root,
        echo=lines.append,
        show_progress=False,
    )
    assert report.flown_by == "PX4 firmware" and report.speedup == 4
    assert report.after == "landing"
    assert report.ok, "\n".join(report.lines())
    (v,) = report.vehicles
    assert v.finished and v.in_order and not v.breaches
    assert [t.task for t in v.visits] == ["t6", "t5"]
    assert all(t.reached and t.closest_m <= t.radius_m for t in v.visits)
    assert min(v.clearance_m.values()) >= 150 - 10
    assert "FW_R_LIM is at least 35 deg" in v.turn_rate_unheld
    assert v.lands and v.landed_m < 300.0  # landed and disarmed (PX4's COM_DISARM_LAND)
    assert any("with a 8-item fence" in ln for ln in lines)
