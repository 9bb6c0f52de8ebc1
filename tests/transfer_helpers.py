"""Shared by the transfer tests and benchmarks: free ports, a lossy UDP proxy, MAVSDK peers."""

from __future__ import annotations

import contextlib
import heapq
import random
import socket
import threading
import time
from collections.abc import Iterator

from mavproto.items import Command, Frame, MissionItem


def free_udp_port() -> int:
    """A UDP port the OS just handed out on 127.0.0.1 (released for the caller to bind)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def file_items(n: int, lat: float = 45.75, lon: float = 126.63) -> list[MissionItem]:
    """A .waypoints-like list: line 0 home (frame 0), then ``n`` waypoints."""
    home = MissionItem(
        seq=0, command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL, current=1, x=lat, y=lon, z=120.0
    )
    wps = [
        MissionItem(
            seq=i + 1,
            command=Command.NAV_WAYPOINT,
            frame=Frame.GLOBAL_RELATIVE_ALT,
            param2=100.0,
            x=lat + 1.234567e-4 * (i + 1),
            y=lon - 7.654321e-5 * (i + 1),
            z=1000.0 + (i % 7) / 3,
        )
        for i in range(n)
    ]
    return [home, *wps]


class LossyProxy:
    """A UDP relay between the socket on ``gcs_port`` and whoever sends to ``port``.

    Either way round: a ground station listening on ``gcs_port`` (udpin) with
    a vehicle dialling ``port``, or a vehicle listening on ``gcs_port`` with a
    ground station dialling ``port`` (udpout). Datagrams are dropped with
    probability ``loss``, duplicated with ``duplicate`` and held for ``delay``
    seconds, independently each way, from a seeded RNG.
    """

    def __init__(
        self,
        gcs_port: int,
        *,
        loss: float = 0.0,
        duplicate: float = 0.0,
        delay: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.gcs = ("127.0.0.1", gcs_port)
        self.loss, self.duplicate, self.delay = loss, duplicate, delay
        self.rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.002)
        self.port = self.sock.getsockname()[1]
        self.vehicle: tuple[str, int] | None = None
        self.dropped = self.passed = 0
        self._queue: list[tuple[float, int, bytes, tuple[str, int]]] = []
        self._n = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                data = None
            now = time.monotonic()
            if data is not None:
                if addr == self.gcs:
                    dest = self.vehicle
                else:
                    self.vehicle, dest = addr, self.gcs
                if dest is not None:
                    if self.rng.random() < self.loss:
                        self.dropped += 1
                    else:
                        copies = 2 if self.rng.random() < self.duplicate else 1
                        for _ in range(copies):
                            self._n += 1
                            heapq.heappush(self._queue, (now + self.delay, self._n, data, dest))
            while self._queue and self._queue[0][0] <= now:
                _, _, payload, dest = heapq.heappop(self._queue)
                with contextlib.suppress(OSError):
                    self.sock.sendto(payload, dest)
                    self.passed += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()

    def __enter__(self) -> LossyProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextlib.contextmanager
def mavsdk_vehicle(port: int) -> Iterator[dict]:
    """A MAVSDK MissionRawServer autopilot (system 1) dialling udpout to ``port``.

    Yields a dict: ``mavsdk``, ``server``, ``incoming`` (the mission plans it received).
    """
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw_server import MissionRawServer

    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    drone.add_any_connection(f"udpout://127.0.0.1:{port}")
    server = MissionRawServer(drone.server_component())
    incoming: list = []
    handle = server.subscribe_incoming_mission(lambda *args: incoming.append(args))
    try:
        yield {"mavsdk": drone, "server": server, "incoming": incoming}
    finally:
        with contextlib.suppress(Exception):
            server.unsubscribe_incoming_mission(handle)
        with contextlib.suppress(Exception):
            drone.destroy()
