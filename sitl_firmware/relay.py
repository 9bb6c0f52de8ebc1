"""A UDP hub in front of one PX4 link, so that several ground stations can share it.

A PX4 UDP link answers only the first address that ever spoke to it
(``MavlinkReceiver::run``: the partner is set once, ``set_client_source_initialized``),
and a second PX4 link beside it forwards every message between the two
(``mavlink start -f``), which doubles the traffic and starved our ground station
in tests. So the fleet speaks to PX4's ground-station link from this one socket
and serves any number of ground stations on its own port: what a ground station
sends goes to PX4, what PX4 sends goes to every ground station heard in the last
PEER_TTL_S seconds (the upload and a telemetry recorder at once, or one command
after another).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time

HOST = "127.0.0.1"
PEER_TTL_S = 30.0  # a ground station silent this long is dropped (ours heartbeat at 1 Hz)


class Hub:
    """Relay between PX4's link on ``px4_port`` and ground stations dialling ``port``."""

    def __init__(self, px4_port: int, port: int) -> None:
        self.px4 = (HOST, px4_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((HOST, port))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.peers: dict[tuple[str, int], float] = {}
        self.passed = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name=f"px4-hub-{port}")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            now = time.monotonic()
            if addr == self.px4:
                stale = [p for p, seen in self.peers.items() if now - seen > PEER_TTL_S]
                for p in stale:
                    del self.peers[p]
                for p in list(self.peers):
                    with contextlib.suppress(OSError):
                        self.sock.sendto(data, p)
                        self.passed += 1
            else:
                self.peers[addr] = now
                with contextlib.suppress(OSError):
                    self.sock.sendto(data, self.px4)
                    self.passed += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()
