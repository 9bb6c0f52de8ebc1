"""Several simulated vehicles in one process, each on its own UDP port.

Vehicle k (system id k unless its configuration names one) listens on
127.0.0.1:base_port+k-1 and answers
whoever sent it the last valid message, so a ground station connects with
``udpout:127.0.0.1:PORT``. One thread serves every socket with ``selectors``:
a datagram is handled and answered at once (uploads are not slowed by the
number of vehicles), and timers and flights run between datagrams.

    with Fleet(3, base_port=None) as fleet:      # None: OS-assigned ports
        upload_to(fleet.connection(1))
        fleet.vehicle(1).items()
"""

from __future__ import annotations

import contextlib
import errno
import math
import selectors
import socket
import threading
import time
from collections.abc import Callable, Sequence

from planner.errors import MavplanError
from sitl_mock.vehicle import SimVehicle, VehicleConfig, VehicleEvent

HOST = "127.0.0.1"
# Vehicles that received nothing are polled (heartbeats, streams, timers) at most this often
# while datagrams keep coming; a vehicle that is flying or holds delayed datagrams is polled
# after every wake-up. Polling all of them after every datagram made ten vehicles cost ten
# times the CPU per mission item.
SWEEP_INTERVAL = 0.005  # s


class FleetError(MavplanError):
    """The simulated vehicles cannot be started (a port in use, a bad count)."""


class Fleet:
    """N simulated vehicles served by one background thread."""

    def __init__(
        self,
        vehicles: int = 1,
        *,
        base_port: int | None = 14550,
        config: VehicleConfig | Sequence[VehicleConfig] | None = None,
        on_event: Callable[[VehicleEvent], None] | None = None,
    ) -> None:
        if vehicles < 1 or vehicles > 255:
            raise FleetError(f"the number of vehicles must be 1..255, got {vehicles}")
        if isinstance(config, VehicleConfig) or config is None:
            configs = [config or VehicleConfig()] * vehicles
        else:
            configs = list(config)
            if len(configs) != vehicles:
                raise FleetError(f"{vehicles} vehicles but {len(configs)} configurations")
        self.base_port = base_port
        self.on_event = on_event
        self._configs = configs
        self._events: list[VehicleEvent] = []
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._sockets: list[socket.socket] = []
        self.vehicles: list[SimVehicle] = []
        self.ports: list[int] = []

    # -- lifecycle -------------------------------------------------------------

    def start(self) -> Fleet:
        """Bind every port and start serving. Raises FleetError if a port is taken."""
        if self._thread is not None:
            return self
        now = time.monotonic()
        try:
            for k, config in enumerate(self._configs, start=1):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
                port = 0 if self.base_port is None else self.base_port + k - 1
                try:
                    sock.bind((HOST, port))
                except OSError as exc:
                    sock.close()
                    reason = "in use" if exc.errno == errno.EADDRINUSE else exc.strerror
                    raise FleetError(
                        f"vehicle {k}: cannot listen on UDP {HOST}:{port} ({reason})"
                    ) from None
                sock.setblocking(False)
                self._sockets.append(sock)
                self.ports.append(sock.getsockname()[1])
                self.vehicles.append(SimVehicle(k, config, now=now, on_event=self._record))
        except FleetError:
            self._close()
            self.vehicles, self.ports = [], []
            raise
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name="sitl-fleet", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close every socket (idempotent)."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close()

    def __enter__(self) -> Fleet:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- access --------------------------------------------------------------------

    def vehicle(self, sysid: int) -> SimVehicle:
        """The vehicle with this system id (1-based)."""
        return self.vehicles[sysid - 1]

    def port(self, sysid: int) -> int:
        return self.ports[sysid - 1]

    def connection(self, sysid: int) -> str:
        """The pymavlink connection string a ground station uses for this vehicle."""
        return f"udpout:{HOST}:{self.port(sysid)}"

    @property
    def lock(self) -> threading.RLock:
        """Hold this to read or change vehicles consistently while the fleet runs."""
        return self._lock

    def call(self, fn: Callable[[SimVehicle, float], object], sysid: int):
        """Run ``fn(vehicle, now)`` under the fleet's lock (e.g. ``SimVehicle.reboot``)."""
        with self._lock:
            return fn(self.vehicle(sysid), time.monotonic())

    def events(self) -> list[VehicleEvent]:
        """Every event so far (a copy)."""
        with self._lock:
            return list(self._events)

    def wait_for(
        self, predicate: Callable[[Fleet], bool], timeout: float, interval: float = 0.02
    ) -> bool:
        """Poll ``predicate(fleet)`` (under the lock) until true or timeout; return it."""
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                if predicate(self):
                    return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(interval)

    # -- serving ----------------------------------------------------------------------

    def _record(self, event: VehicleEvent) -> None:
        self._events.append(event)
        if self.on_event is not None:
            self.on_event(event)

    def _serve(self) -> None:
        selector = selectors.DefaultSelector()
        for index, sock in enumerate(self._sockets):
            selector.register(sock, selectors.EVENT_READ, index)
        next_sweep = -math.inf
        try:
            while not self._stop.is_set():
                busy = any(v.busy for v in self.vehicles)
                ready = selector.select(timeout=0.005 if busy else 0.05)
                with self._lock:
                    now = time.monotonic()
                    for key, _ in ready:
                        self._guarded(self._read, key.data, now)
                    sweep = now >= next_sweep
                    if sweep:
                        next_sweep = now + SWEEP_INTERVAL
                    for index, vehicle in enumerate(self.vehicles):
                        if sweep or vehicle.busy:
                            self._guarded(self._flush, index, now)
        finally:
            selector.close()

    def _guarded(self, fn, index: int, now: float) -> None:
        """Run one vehicle's work; a bug in one vehicle must not stop the whole fleet."""
        try:
            fn(index, now)
        except Exception as exc:
            vehicle = self.vehicles[index]
            self._record(
                VehicleEvent(vehicle.sysid, "error", f"internal error: {type(exc).__name__}: {exc}")
            )

    def _read(self, index: int, now: float) -> None:
        sock, vehicle = self._sockets[index], self.vehicles[index]
        for _ in range(256):  # bounded, so one busy vehicle cannot starve the rest
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable reported on a UDP socket
                continue
            vehicle.receive(data, addr, now)
            self._flush(index, now)

    def _flush(self, index: int, now: float) -> None:
        vehicle = self.vehicles[index]
        datagrams = vehicle.poll(now)
        if not datagrams or vehicle.peer is None:
            return
        sock = self._sockets[index]
        for datagram in datagrams:
            # The peer may have gone away; UDP does not care, and neither do we.
            with contextlib.suppress(OSError):
                sock.sendto(datagram, vehicle.peer)

    def _close(self) -> None:
        for sock in self._sockets:
            sock.close()
        self._sockets = []


def serve(fleet: Fleet, duration: float | None = None) -> None:
    """Run a started fleet until ``duration`` seconds pass (None: until Ctrl-C)."""
    deadline = None if duration is None else time.monotonic() + duration
    try:
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.1 if deadline is None else min(0.1, max(deadline - time.monotonic(), 0)))
    finally:
        fleet.stop()
