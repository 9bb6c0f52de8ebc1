"""`mavplan sitl` as a user runs it: a subprocess, printing one line per event."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

from click.testing import CliRunner

from groundstation.cli import main
from tests._sitl_client import Gcs, waypoints


def free_port_pair() -> int:
    """A port p with p and p+1 free on 127.0.0.1 (checked just now)."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as a:
            a.bind(("127.0.0.1", 0))
            port = a.getsockname()[1]
            if port >= 65535:
                continue
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as b:
                try:
                    b.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
        return port
    raise RuntimeError("no free port pair")


def run_sitl(*args: str) -> subprocess.Popen:
    code = "from groundstation.cli import main; main()"
    cmd = [sys.executable, "-c", code, "sitl", *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_listening(port: int, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return  # taken: the fleet is up
        time.sleep(0.05)
    raise AssertionError(f"nothing listening on {port}")


def test_sitl_serves_vehicles_and_prints_events():
    port = free_port_pair()
    proc = run_sitl("--vehicles", "2", "--base-port", str(port))
    try:
        wait_listening(port + 1)
        with Gcs(f"udpout:127.0.0.1:{port + 1}", target=2) as gcs:
            assert gcs.hello(timeout=3) is not None
            assert gcs.upload(waypoints(7)).type == 0
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        out, err = proc.communicate(timeout=15)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert f"vehicle 2: ardupilot sysid 2 on udp 127.0.0.1:{port + 1}" in out
    assert "vehicle 2: mission received: 7 items" in out


def test_sitl_fault_flag_nack_reaches_the_client():
    port = free_port_pair()
    proc = run_sitl("--base-port", str(port), "--nack", "DENIED@2")
    try:
        wait_listening(port)
        with Gcs(f"udpout:127.0.0.1:{port}") as gcs:
            assert gcs.hello(timeout=3) is not None
            assert gcs.upload(waypoints(5)).type == 14
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=15)
    finally:
        proc.kill()
    assert "rejected at item 2 with MAV_MISSION_DENIED" in out


def test_bad_fault_flag_is_one_line_error():
    result = CliRunner().invoke(main, ["sitl", "--nack", "bogus", "--duration", "0"])
    assert result.exit_code == 1
    assert "--nack wants CODE@ITEM" in result.output
    assert "Traceback" not in result.output
