"""Shared by the transfer tests: free ports, MAVSDK peers; the lossy relay and the synthetic
mission are the package's (sitl_mock.relay, mavproto.synthetic), shared with benchmarks/."""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator

from mavproto.synthetic import file_items
from sitl_mock.relay import LossyProxy

__all__ = ["LossyProxy", "file_items", "free_udp_port", "mavsdk_vehicle"]


def free_udp_port() -> int:
    """A UDP port the OS just handed out on 127.0.0.1 (released for the caller to bind)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
