"""A UDP relay on 127.0.0.1 that spoils the link between a ground station and a vehicle.

For tests and benchmarks: it loses, duplicates, delays (from a seeded RNG) or drops
chosen datagrams, independently each way, so a transfer can be tried over a bad link
against any peer (the simulator, MAVSDK, MAVProxy) without changing the peer.
"""

from __future__ import annotations

import contextlib
import heapq
import random
import socket
import threading
import time
from collections.abc import Callable, Sequence

#: ``drop(datagram, toward_target)``: True to lose this datagram.
DropRule = Callable[[bytes, bool], bool]


def mavlink2_msgid(datagram: bytes) -> int:
    """The message id of a MAVLink 2 frame (-1 for anything else)."""
    return int.from_bytes(datagram[7:10], "little") if datagram[:1] == b"\xfd" else -1


def drop_first(msgid: int, *, toward_target: bool = False) -> DropRule:
    """A rule that loses the first MAVLink 2 message ``msgid`` going one way (from the
    target by default, e.g. the vehicle's first MISSION_ACK, 47) and passes the rest."""
    done = False

    def rule(datagram: bytes, toward: bool) -> bool:
        nonlocal done
        if done or toward != toward_target or mavlink2_msgid(datagram) != msgid:
            return False
        done = True
        return True

    return rule


class LossyProxy:
    """A UDP relay between the socket on ``target_port`` and whoever sends to ``port``.

    Either way round: a ground station listening on ``target_port`` (udpin) with a
    vehicle dialling ``port``, or a vehicle listening on ``target_port`` with a ground
    station dialling ``port`` (udpout). Given several target ports it is a hub: what the
    peer sends goes to every target, what any target sends goes to the peer (several
    vehicles on one ground-station link). Datagrams are dropped with probability ``loss``,
    duplicated with ``duplicate`` and held for ``delay`` seconds, independently each way,
    from a seeded RNG; ``drop`` loses the datagrams it chooses besides. ``dropped``
    and ``passed`` count datagrams lost and sent on. The attributes may be changed while
    it runs (``proxy.loss = 1.0`` silences the link).
    """

    def __init__(
        self,
        target_port: int | Sequence[int],
        *,
        loss: float = 0.0,
        duplicate: float = 0.0,
        delay: float = 0.0,
        seed: int = 0,
        drop: DropRule | None = None,
        port: int = 0,
    ) -> None:
        ports = [target_port] if isinstance(target_port, int) else list(target_port)
        self.targets = [("127.0.0.1", int(p)) for p in ports]
        self.loss, self.duplicate, self.delay, self.drop = loss, duplicate, delay, drop
        self.rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))  # 0: any free port
        self.sock.settimeout(0.002)
        self.port = self.sock.getsockname()[1]
        self.peer: tuple[str, int] | None = None
        self.dropped = self.passed = 0
        self._queue: list[tuple[float, int, bytes, list[tuple[str, int]]]] = []
        self._n = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            # sleep until a datagram comes or the next held one is due (not a fixed poll)
            wait = self._queue[0][0] - time.monotonic() if self._queue else 0.05
            self.sock.settimeout(min(max(wait, 0.0005), 0.05))
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                data = None
            now = time.monotonic()
            if data is not None:
                self._take(data, addr, now)
            while self._queue and self._queue[0][0] <= now:
                _, _, payload, dests = heapq.heappop(self._queue)
                for dest in dests:
                    with contextlib.suppress(OSError):
                        self.sock.sendto(payload, dest)
                        self.passed += 1

    def _take(self, data: bytes, addr: tuple[str, int], now: float) -> None:
        """Queue ``data`` from ``addr`` for the other side, or lose it."""
        toward = addr not in self.targets
        if toward:
            self.peer = addr
        dests = self.targets if toward else [self.peer] if self.peer is not None else []
        if not dests:
            return
        if self.rng.random() < self.loss or (self.drop is not None and self.drop(data, toward)):
            self.dropped += 1
            return
        for _ in range(2 if self.rng.random() < self.duplicate else 1):
            self._n += 1
            heapq.heappush(self._queue, (now + self.delay, self._n, data, dests))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()

    def __enter__(self) -> LossyProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
