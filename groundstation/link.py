"""pymavlink transport: drives protocol engines over one MAVLink connection.

A :class:`Link` owns one ``mavutil.mavlink_connection`` (``udpin:``,
``udpout:``, ``tcp:``, a serial device) and one thread that reads it, feeds
every received message to the transfer running for its source system, polls
timeouts, sends what the engines return and a GCS HEARTBEAT at 1 Hz. Several
vehicles (system ids) can share one link; a transfer per vehicle at a time
(a second is refused with TransferBusy). Callers block in :meth:`Link.run`
until their transfer ends.

The decisions are the sans-IO layer's (:mod:`groundstation.protocol`): the
transfers (:mod:`~groundstation.protocol.engine`), a command's resends until
its COMMAND_ACK (:mod:`~groundstation.protocol.command`) and which vehicles
are heard and how long to wait for one (:mod:`~groundstation.protocol.discovery`).
This module reads, writes, waits and feeds them the messages and the time.

A UDP link is read a datagram at a time and decoded by
:mod:`mavproto.wire` (pymavlink's messages, without its stream
parser); every link packs what it sends there too. While the only transfer
of the process runs, the thread busy-polls its socket for a moment after each
send instead of sleeping at once (see SPIN_SECONDS).

We speak MAVLink 2 as system 255, component 190 (MAV_COMP_ID_MISSIONPLANNER).
With a signing key (:mod:`mavproto.signing`) every message we send is
signed and any unsigned or wrongly signed message received is dropped by
pymavlink before we see it.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from groundstation.protocol.command import CommandLong
from groundstation.protocol.discovery import (
    ARDUPILOT,
    AUTOPILOT_NAMES,
    Discovery,
    HeartbeatWait,
    VehicleInfo,
)
from groundstation.protocol.engine import (
    GCS_COMPONENT_ID,
    GCS_SYSTEM_ID,
    Transfer,
    VehicleSession,
    mavlink,
)
from groundstation.protocol.param import ParamRead
from groundstation.protocol.results import LinkError, TransferRejected
from groundstation.protocol.statustext import StatusTexts, said
from mavproto import wire as mavlink_wire
from mavproto.mavlink2 import mavutil
from mavproto.signing import enable_signing, load_signing_key

__all__ = [
    "ARDUPILOT",
    "AUTOPILOT_NAMES",
    "Link",
    "LinkPool",
    "ProgressCallback",
    "VehicleInfo",
    "load_signing_key",  # re-exported from mavproto.signing
]

_KEPT = frozenset({"MISSION_CURRENT"})  # kept per vehicle for --start

ProgressCallback = Callable[[int, int], None]

# Progress callbacks come at most this often (and once at the end): a display needs no
# more, and a callback per item (rich's Progress.update) costs as much as the item.
PROGRESS_INTERVAL = 0.02  # s

# A link with the only transfer of the process busy-polls its socket this long before it
# blocks: on loopback the answer comes within ~100 us, and waking a blocked thread costs a
# good part of that. With several transfers at once the CPU is worth more than the latency,
# and so it is when the machine has no CPU to spare: a spinning thread that gets less than
# SPIN_MIN_SHARE of a CPU while it spins is competing with the vehicle (or anything else),
# so the link stops spinning for a while (each wait without a spin adds SPIN_RETRY back).
SPIN_SECONDS = 0.0005
SPIN_MIN_SHARE = 0.7
SPIN_RETRY = 0.005  # per wait without spinning, added to the estimated share


# A refusal's message carries the STATUSTEXTs the vehicle sent from TEXT_LEAD s before the
# command or transfer began; after the refusal one is waited for up to REFUSAL_TEXT_WAIT s.
TEXT_LEAD = 1.0
REFUSAL_TEXT_WAIT = 0.5


class _Running:
    """How many transfers are running in this process, over every Link."""

    lock = threading.Lock()
    count = 0

    @classmethod
    def add(cls, n: int) -> None:
        with cls.lock:
            cls.count += n


@dataclass
class _Vehicle:
    session: VehicleSession
    transfer: Transfer | None = None
    finished: threading.Event = field(default_factory=threading.Event)
    on_progress: ProgressCallback | None = None
    progress_at: float = -math.inf  # when on_progress was last called
    # the commands waiting for their COMMAND_ACK, and the event that wakes each one's caller
    commands: dict[CommandLong, threading.Event] = field(default_factory=dict)
    reads: dict[ParamRead, threading.Event] = field(default_factory=dict)  # PARAM_REQUEST_READ
    latest: dict[str, Any] = field(default_factory=dict)  # last HEARTBEAT, MISSION_CURRENT
    texts: StatusTexts = field(default_factory=StatusTexts)  # what it said lately (STATUSTEXT)


class Link:
    """One MAVLink connection and the thread that serves every transfer on it."""

    def __init__(
        self,
        connection: str,
        *,
        signing_key: bytes | None = None,
        source_system: int = GCS_SYSTEM_ID,
        source_component: int = GCS_COMPONENT_ID,
        baud: int = 57600,
        heartbeat_interval: float = 1.0,
    ) -> None:
        self.connection = connection
        self.source_system = source_system
        self.source_component = source_component
        self.heartbeat_interval = heartbeat_interval
        try:
            self.conn = mavutil.mavlink_connection(
                connection,
                baud=baud,
                source_system=source_system,
                source_component=source_component,
                autoreconnect=False,
                dialect="common",
            )
        except Exception as exc:  # pymavlink raises bare OSError/serial errors
            raise LinkError(f"cannot open connection {connection!r}: {exc}") from None
        if signing_key is not None:
            enable_signing(self.conn, signing_key)
        self._vehicles: dict[int, _Vehicle] = {}
        self._discovery = Discovery(source_system)
        self._lock = threading.Lock()  # guards _vehicles and sends
        self._heard_any = threading.Event()
        self._interrupted: str | None = None
        self._stop = threading.Event()
        self._next_heartbeat = 0.0
        self._earliest_deadline = math.inf  # of any running transfer (a cache for the thread)
        self._spin_share = 1.0  # CPU share the thread got while spinning (moving average)
        self._spin_started: tuple[float, float] | None = None  # (wall, thread CPU) of the last
        # A UDP link carries whole packets, one per datagram: it is read and decoded
        # directly (mavproto.wire) instead of through mavutil's stream parser.
        self._datagrams = isinstance(self.conn, mavutil.mavudp)
        self._poller: Any = None
        if self._datagrams:
            self._poller = select.poll()
            self._poller.register(self.conn.port.fileno(), select.POLLIN)
        self._thread = threading.Thread(
            target=self._serve, name=f"mavlink {connection}", daemon=True
        )
        self._thread.start()

    # -- lifecycle -----------------------------------------------------------

    def close(self) -> None:
        """Cancel what is running, stop the thread, close the connection."""
        self.cancel_all("because the link closed")
        self._stop.set()
        self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.conn.close()

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- vehicles --------------------------------------------------------------

    def wait_heartbeat(self, system_id: int | None = None, timeout: float = 10.0) -> VehicleInfo:
        """Block until a vehicle (``system_id``, or the first one heard) sends HEARTBEAT.

        Raises VehicleNotFound after ``timeout`` seconds (see :class:`HeartbeatWait`).
        """
        with self._lock:
            wait = HeartbeatWait(
                self._discovery,
                system_id,
                timeout,
                time.monotonic(),
                connection=self.connection,
                signed=bool(self.conn.mav.signing.secret_key),
            )
        while True:
            with self._lock:
                info = wait.poll(time.monotonic())
            if info is not None:
                return info
            if self._interrupted:
                raise LinkError(f"{self.connection}: stopped {self._interrupted}")
            self._heard_any.wait(max(0.0, min(wait.deadline - time.monotonic(), 0.05)))
            self._heard_any.clear()

    def latest(self, system_id: int, kind: str) -> Any:
        """The last HEARTBEAT or MISSION_CURRENT heard from ``system_id`` (None if none)."""
        with self._lock:
            v = self._vehicles.get(system_id)
            return None if v is None else v.latest.get(kind)

    def vehicle_said(self, system_id: int, since: float, wait: float = REFUSAL_TEXT_WAIT) -> str:
        """`` (vehicle said: "...")`` for the STATUSTEXTs ``system_id`` sent from ``since``
        (time.monotonic()) on, "" if none: for the message of a refusal. Waits up to
        ``wait`` s for one (PX4 explains a refused arming ~0.2 s after its COMMAND_ACK),
        then a moment more for a text in chunks."""
        deadline = time.monotonic() + wait
        while True:
            texts = self._texts_since(system_id, since)
            if texts or time.monotonic() >= deadline:
                break
            time.sleep(0.02)
        if texts:
            time.sleep(0.1)
            texts = self._texts_since(system_id, since)
        return said(texts)

    def _texts_since(self, system_id: int, since: float) -> list:
        with self._lock:
            v = self._vehicles.get(system_id)
            return [] if v is None else v.texts.since(since, time.monotonic())

    def vehicles(self) -> list[VehicleInfo]:
        """Every vehicle heard on this link, in the order first heard."""
        with self._lock:
            return self._discovery.vehicles()

    def _vehicle(self, system_id: int) -> _Vehicle:
        v = self._vehicles.get(system_id)
        if v is None:
            v = self._vehicles[system_id] = _Vehicle(VehicleSession(system_id, str(system_id)))
        return v

    # -- transfers -----------------------------------------------------------------

    def run(
        self,
        transfer: Transfer,
        on_progress: ProgressCallback | None = None,
        wait_limit: float | None = None,
    ) -> Any:
        """Run ``transfer`` to its end; returns its result or raises its error.

        Raises TransferBusy at once if the vehicle is in another transfer.
        KeyboardInterrupt while waiting cancels the transfer (the vehicle is sent
        OPERATION_CANCELLED) and is raised again.
        """
        if self._interrupted:
            raise LinkError(f"{self.connection}: stopped {self._interrupted}")
        with self._lock:
            v = self._vehicle(transfer.target_system)
            v.session.vehicle = transfer.vehicle
            v.session.begin(transfer)
            v.transfer = transfer
            v.finished.clear()
            v.on_progress = on_progress
            v.progress_at = -math.inf
            self._send_all(transfer.start(time.monotonic()))
            self._prepare(transfer)
            self._update_deadline()
        _Running.add(1)
        started = time.monotonic()
        limit = None if wait_limit is None else started + wait_limit
        try:
            while not v.finished.wait(0.05):
                if limit is not None and time.monotonic() > limit:
                    self.cancel(transfer.target_system, "because it took too long")
        except KeyboardInterrupt:
            self.cancel(transfer.target_system, "by Ctrl-C")
            v.finished.wait(1.0)
            raise
        finally:
            _Running.add(-1)
        try:
            return transfer.outcome()
        except TransferRejected as exc:  # an error MISSION_ACK: say what the vehicle said
            # both autopilots send their STATUSTEXT before the MISSION_ACK: no long wait
            exc.append(self.vehicle_said(transfer.target_system, started - TEXT_LEAD, 0.1))
            raise

    def cancel(self, system_id: int, reason: str = "by the operator") -> None:
        """Cancel the transfer running with ``system_id`` (sends OPERATION_CANCELLED)."""
        with self._lock:
            v = self._vehicles.get(system_id)
            if v is None or v.transfer is None or v.transfer.done:
                return
            self._send_all(v.transfer.cancel(time.monotonic(), reason))
            self._finish(v)

    def interrupt(self, reason: str = "by the operator") -> None:
        """Cancel every transfer and refuse new ones (waits for a HEARTBEAT end too)."""
        self._interrupted = reason
        self.cancel_all(reason)

    def cancel_all(self, reason: str = "by the operator") -> None:
        with self._lock:
            sids = list(self._vehicles)
        for sid in sids:
            self.cancel(sid, reason)

    # -- commands --------------------------------------------------------------------

    def command_long(
        self,
        info: VehicleInfo,
        command: int,
        params: tuple[float, ...] = (),
        timeout: float = 1.5,
        retries: int = 3,
    ) -> int:
        """Send COMMAND_LONG and wait for its COMMAND_ACK; returns MAV_RESULT, raises if none.

        The resends and the giving up are :class:`CommandLong`'s; this only does the I/O.
        """
        cmd = CommandLong(
            info.system_id, info.component_id, command, params, timeout=timeout, retries=retries
        )
        acked = threading.Event()
        with self._lock:
            v = self._vehicle(info.system_id)
            v.commands[cmd] = acked
            self._send_all(cmd.start(time.monotonic()))
        try:
            while True:
                with self._lock:
                    self._send_all(cmd.poll(time.monotonic()))
                    if cmd.done:
                        break
                    left = (cmd.deadline or 0.0) - time.monotonic()
                acked.wait(max(0.0, min(left, 0.05)))
        finally:
            with self._lock:
                v.commands.pop(cmd, None)
        return cmd.outcome()

    def param_read(
        self,
        info: VehicleInfo,
        name: str,
        *,
        bytewise: bool = False,
        timeout: float = 0.5,
        retries: int = 2,
    ) -> float | None:
        """The value of parameter ``name`` (PARAM_REQUEST_READ), None if it never came.

        ``bytewise``: the vehicle copies an integer's bytes into PARAM_VALUE (PX4). The
        resends and the giving up are :class:`ParamRead`'s; this only does the I/O.
        """
        read = ParamRead(
            info.system_id,
            info.component_id,
            name,
            bytewise=bytewise,
            timeout=timeout,
            retries=retries,
        )
        answered = threading.Event()
        with self._lock:
            v = self._vehicle(info.system_id)
            v.reads[read] = answered
            self._send_all(read.start(time.monotonic()))
        try:
            while True:
                with self._lock:
                    self._send_all(read.poll(time.monotonic()))
                    if read.done:
                        break
                    left = (read.deadline or 0.0) - time.monotonic()
                answered.wait(max(0.0, min(left, 0.05)))
        finally:
            with self._lock:
                v.reads.pop(read, None)
        return read.value

    def send(self, msg: Any) -> None:
        """Send one message now (signed if the link signs)."""
        with self._lock:
            self._send_all([msg])

    # -- the thread --------------------------------------------------------------------

    def _send_all(self, msgs: list[Any]) -> None:
        # what MAVLink.send does, with the packing done by mavlink_wire (same bytes, faster)
        mav = self.conn.mav
        for m in msgs:
            buf = mavlink_wire.pack(mav, m)
            self.conn.write(buf)
            mav.seq = (mav.seq + 1) % 256
            mav.total_packets_sent += 1
            mav.total_bytes_sent += len(buf)

    @staticmethod
    def _prepare(t: Transfer) -> None:
        for m in t.upcoming():
            mavlink_wire.prepare(m)

    def _finish(self, v: _Vehicle) -> None:
        t = v.transfer
        if v.on_progress is not None and t is not None:
            with contextlib.suppress(Exception):
                v.on_progress(*t.progress)
        v.finished.set()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                self._serve_once()
            except Exception as exc:  # a bug here must not leave callers waiting forever
                self._fail_all(exc)

    def _serve_once(self) -> None:
        now = time.monotonic()
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + self.heartbeat_interval
            with self._lock:
                self._send_heartbeat()
        # A datagram link holds whole messages: wait until one is there, then read it
        # (one poll, one recvfrom per datagram). A byte stream may hold more parsed
        # bytes than the socket shows, so it is read until empty first.
        if self._datagrams:
            data = self._next_datagram(self._wait_time(now))
            if data:
                for msg in mavlink_wire.decode_datagram(self.conn.mav, data):
                    self._dispatch(msg, time.monotonic())
        else:
            msg = self._recv()
            if msg is None:
                self._select(self._wait_time(now))
            else:
                self._dispatch(msg, time.monotonic())
        # timeouts are checked after every message too: a busy link must not starve them
        now = time.monotonic()
        if now >= self._earliest_deadline:
            self._poll(now)

    def _recv(self) -> Any:
        try:
            return self.conn.recv_msg()
        except Exception:
            return None  # a bad signature, a garbled packet, ICMP unreachable: dropped

    def _next_datagram(self, timeout: float) -> bytes | None:
        """The next datagram, waiting at most ``timeout`` (and 50 ms) seconds; None if none."""
        # at most 50 ms, so a transfer started by another thread is timed soon enough
        timeout = max(0.0, min(timeout, 0.05))
        poll = self._poller.poll
        try:
            if timeout > 0 and _Running.count == 1 and self._transferring():
                if self._spin_share >= SPIN_MIN_SHARE:
                    if self._spin(min(SPIN_SECONDS, timeout)):
                        return self._read_datagram()
                else:
                    self._spin_share += SPIN_RETRY  # try again a little later
                    self._spin_started = None
            ready = poll(math.ceil(timeout * 1000))
        except (OSError, ValueError):
            time.sleep(0.01)
            return None
        return self._read_datagram() if ready else None

    def _spin(self, seconds: float) -> bool:
        """Busy-poll the socket up to ``seconds``; whether a datagram came. Learns the CPU share."""
        # The share is measured from the start of one spin to the start of the next (the
        # spin and the handling of what it brought), so that no clock is read between a
        # datagram's arrival and our answer.
        wall, cpu = time.perf_counter(), time.thread_time()
        if self._spin_started is not None:
            w0, c0 = self._spin_started
            if 20e-6 < wall - w0 < 0.01:  # too short says nothing; too long was not spinning
                share = min((cpu - c0) / (wall - w0), 1.0)
                self._spin_share = 0.8 * self._spin_share + 0.2 * share
        self._spin_started = (wall, cpu)
        poll = self._poller.poll
        end = wall + seconds
        while not poll(0):
            if time.perf_counter() >= end:
                self._spin_started = None  # the thread blocks now: not a spinning interval
                return False
            os.sched_yield()  # let the vehicle's process run if the scheduler put it here
        return True

    def _read_datagram(self) -> bytes | None:
        """One datagram if one is waiting (never blocks)."""
        conn = self.conn
        try:
            data = conn.recv()  # mavudp.recv: remembers the sender of a udpin link
        except OSError:
            return None  # e.g. ICMP port unreachable reported on the socket
        if not data:
            return None
        if conn.first_byte:
            conn.auto_mavlink_version(data)
        return data

    def _transferring(self) -> bool:
        """Whether a transfer is running on this link."""
        return any(
            v.transfer is not None and not v.transfer.done for v in list(self._vehicles.values())
        )

    def _select(self, timeout: float) -> bool:
        try:
            return bool(self.conn.select(max(0.0, min(timeout, 0.05))))
        except Exception:
            time.sleep(0.01)
            return False

    def _wait_time(self, now: float) -> float:
        return min(self._next_heartbeat, self._earliest_deadline) - now

    def _fail_all(self, exc: Exception) -> None:
        with self._lock:
            for v in self._vehicles.values():
                t = v.transfer
                if t is not None and not t.done:
                    with contextlib.suppress(Exception):
                        self._send_all(t.cancel(time.monotonic(), f"by an internal error ({exc})"))
                    self._finish(v)
        time.sleep(0.01)

    def _send_heartbeat(self) -> None:
        # udpin before the vehicle is known has nowhere to send yet: OSError is fine
        with contextlib.suppress(OSError):
            self.conn.mav.heartbeat_send(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
            )

    def _dispatch(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        sid = msg.get_srcSystem()
        with self._lock:
            if kind == "HEARTBEAT":
                if self._discovery.is_vehicle(msg):
                    self._vehicle(sid).latest[kind] = msg
                    if self._discovery.receive(msg) is not None:
                        self._heard_any.set()
                return
            v = self._vehicles.get(sid)
            if v is None:
                return
            if kind == "STATUSTEXT":
                v.texts.receive(msg, now)
                return
            if kind == "PARAM_VALUE":
                for read, answered in v.reads.items():
                    read.receive(msg, now)
                    if read.done:
                        answered.set()
                return
            if kind == "COMMAND_ACK":
                for cmd, acked in v.commands.items():
                    cmd.receive(msg, now)
                    if cmd.done:
                        acked.set()
                return
            if kind in _KEPT:
                v.latest[kind] = msg
            t = v.transfer
            if t is None or t.done:
                return
            self._send_all(t.receive(msg, now))
            self._prepare(t)  # while the vehicle works on what we sent
            if t.deadline is not None and t.deadline < self._earliest_deadline:
                self._earliest_deadline = t.deadline
            if t.done:
                self._finish(v)
            elif v.on_progress is not None and now - v.progress_at >= PROGRESS_INTERVAL:
                v.progress_at = now
                with contextlib.suppress(Exception):  # a display problem must not stop a transfer
                    v.on_progress(*t.progress)

    def _poll(self, now: float) -> None:
        with self._lock:
            for v in list(self._vehicles.values()):
                t = v.transfer
                if t is None or t.done or t.deadline is None or now < t.deadline:
                    continue
                self._send_all(t.poll(now))
                if t.done:
                    self._finish(v)
            self._update_deadline()

    def _update_deadline(self) -> None:
        """Cache the earliest transfer deadline (call with the lock held)."""
        deadlines = [
            v.transfer.deadline
            for v in self._vehicles.values()
            if v.transfer is not None and not v.transfer.done and v.transfer.deadline is not None
        ]
        self._earliest_deadline = min(deadlines, default=math.inf)


class LinkPool:
    """One :class:`Link` per connection string, shared by the vehicles behind it."""

    def __init__(self, signing_key: bytes | None = None) -> None:
        self.signing_key = signing_key
        self._links: dict[str, Link] = {}
        self._lock = threading.Lock()
        self._interrupted: str | None = None

    def get(self, connection: str) -> Link:
        with self._lock:
            if self._interrupted:
                raise LinkError(f"{connection}: not opened, stopped {self._interrupted}")
            link = self._links.get(connection)
            if link is None:
                link = self._links[connection] = Link(connection, signing_key=self.signing_key)
            return link

    def interrupt(self, reason: str = "by the operator") -> None:
        """Cancel every transfer on every link (OPERATION_CANCELLED) and start no new ones."""
        self._interrupted = reason
        for link in list(self._links.values()):
            link.interrupt(reason)

    def close(self) -> None:
        for link in list(self._links.values()):
            link.close()
        self._links.clear()

    def __enter__(self) -> LinkPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
