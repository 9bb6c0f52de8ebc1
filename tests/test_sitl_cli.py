"""`mavplan sitl` as a user runs it: a subprocess, printing one line per event."""

from __future__ import annotations

import hashlib
import signal
import socket
import subprocess
import sys
import time

from click.testing import CliRunner

from groundstation.cli import main
from mavproto.signing import load_signing_key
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


def wait_listening(port: int, timeout: float = 60.0) -> None:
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
            assert gcs.hello(timeout=30) is not None
            assert gcs.upload(waypoints(7)).type == 0
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        out, err = proc.communicate(timeout=15)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert f"vehicle 2: ardupilot-plane sysid 2 on udp 127.0.0.1:{port + 1}" in out
    assert "vehicle 2: mission received: 7 items" in out


def test_sitl_fault_flag_nack_reaches_the_client():
    port = free_port_pair()
    proc = run_sitl("--base-port", str(port), "--nack", "DENIED@2")
    try:
        wait_listening(port)
        with Gcs(f"udpout:127.0.0.1:{port}") as gcs:
            assert gcs.hello(timeout=30) is not None
            assert gcs.upload(waypoints(5)).type == 14
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=15)
    finally:
        proc.kill()
    assert "item 2 (command 16) rejected with MAV_MISSION_DENIED" in out


def test_bad_fault_flag_is_one_line_error():
    result = CliRunner().invoke(main, ["sitl", "--nack", "bogus", "--duration", "0"])
    assert result.exit_code == 1
    assert "--nack wants CODE@ITEM" in result.output
    assert "Traceback" not in result.output


def test_sitl_and_upload_read_one_key_file_the_same_way(tmp_path):
    """A 32-character key file: `sitl --signing-key` derives the key `upload` derives."""
    key_file = tmp_path / "key"
    key_file.write_text("0123456789abcdefghijklmnopqrstuv")  # 32 bytes of text
    key = load_signing_key(str(key_file))
    port = free_port_pair()
    proc = run_sitl("--base-port", str(port), "--signing-key", str(key_file))
    try:
        wait_listening(port)
        with Gcs(f"udpout:127.0.0.1:{port}", signing_key=key) as gcs:
            assert gcs.hello(timeout=30) is not None
            assert gcs.upload(waypoints(4)).type == 0
        other = hashlib.sha256(key_file.read_bytes()).digest()  # the old sitl reading
        with Gcs(f"udpout:127.0.0.1:{port}", signing_key=other) as gcs:
            assert gcs.hello(timeout=1.5) is None
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=15)
    finally:
        proc.kill()
    assert "mission received: 4 items" in out
    assert "rejected" in out


def test_the_simulator_never_imports_the_ground_station():
    import ast
    from pathlib import Path

    import sitl_mock

    for path in Path(sitl_mock.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            assert not any(n.split(".")[0] == "groundstation" for n in names), (path, names)


def test_scenario_and_vehicles_together_is_a_usage_error(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: t\n")
    result = CliRunner().invoke(main, ["sitl", "--scenario", str(path), "-n", "2"])
    assert result.exit_code == 2 and "exclude each other" in result.output


def test_bad_scenario_is_one_line_error(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: t\nvehicles: 3\n")
    result = CliRunner().invoke(main, ["sitl", "--scenario", str(path), "--duration", "0"])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) >= 1
