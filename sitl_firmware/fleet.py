"""One firmware process per vehicle: started, made ready, stopped by PID.

Each vehicle runs in a fresh working directory (the firmware writes its
parameters, mission storage and logs there) under a directory of the fleet's,
removed on stop. Instance numbers are the lowest whose ports are free, so a
fleet never collides with another firmware already running:

- ArduPilot ``-I N``: SERIAL0 TCP 5760+10N (what a ground station connects to:
  ``tcp:127.0.0.1:5760+10N``), SERIAL1 5762+10N (the readiness check), SERIAL2
  5763+10N. A vehicle may instead send SERIAL0 to a UDP port
  (``VehicleSpec.serial0 = "udpclient:127.0.0.1:P"``; the ground station then
  listens with ``udpin:127.0.0.1:P``).
- PX4 ``-i N``: the ground-station link on UDP 18570+N, reached through a hub of the
  fleet's (:mod:`sitl_firmware.relay`) at ``udpout:127.0.0.1:18600+N``, which any number
  of ground stations share (a PX4 UDP link answers only its first partner); the second
  port is the same hub.

The parameters derived from the scenario (:mod:`sitl_firmware.params`) go to
ArduPilot as a second ``--defaults`` file and to PX4 as ``PX4_PARAM_<NAME>``
environment variables (read by ``etc/init.d-posix/rcS`` after the airframe).
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from sitl_firmware.detect import ARDUPILOT, Firmware, FirmwareError
from sitl_firmware.ready import Readiness, wait_ready
from sitl_firmware.relay import Hub

HOST = "127.0.0.1"
BOOT_SIM_S = 40.0  # simulated s a firmware may take to be armable (GPS, EKF): ~20 seen
BOOT_WALL_S = 45.0  # wall s on top of it (process start, a busy machine)
STOP_WAIT_S = 5.0  # SIGTERM, then SIGKILL after this
# PX4's SITL startup (etc/init.d-posix/px4-rc.mavlink) streams attitude, positions and
# servo outputs at 50 Hz and more on both links: ~2000 messages per wall second at x5, which
# starves any Python ground station sharing two cores. Once ready, the fleet asks each link
# for the loud ones at STREAM_HZ (MAV_CMD_SET_MESSAGE_INTERVAL, per link in PX4:
# MavlinkReceiver::set_message_interval), as a telemetry radio's rates would be.
STREAM_HZ = 4.0  # simulated Hz (GLOBAL_POSITION_INT 10 Hz)
LISTEN_S = 0.5  # wall s of listening to find the loud streams
PX4_GCS_RELAY = 18600  # + instance: our hub in front of PX4's ground-station link (18570+N)
MAX_INSTANCE = 99


@dataclass(frozen=True)
class VehicleSpec:
    """What one firmware vehicle is: the scenario vehicle it stands for and how it starts."""

    vehicle: str  # the scenario's vehicle id (or its number)
    sysid: int
    home: tuple[float, float, float]  # lat, lon, alt AMSL
    heading: float = 0.0  # deg compass (ArduPilot's --home; PX4's SIH has none)
    frame: str = "plane"  # ArduPilot: plane / copter; PX4: airplane / quad
    params: dict[str, float] = field(default_factory=dict)
    serial0: str | None = None  # ArduPilot: e.g. "udpclient:127.0.0.1:P" instead of TCP


@dataclass
class FirmwareVehicle:
    """A started firmware process."""

    spec: VehicleSpec
    instance: int
    process: subprocess.Popen
    workdir: Path
    connection: str  # what `mavplan upload --to` takes
    check_connection: str  # a second port, for the readiness check and telemetry
    readiness: Readiness | None = None
    relays: list = field(default_factory=list)  # PX4: our hub in front of its link

    @property
    def pid(self) -> int:
        return self.process.pid

    def log_tail(self, lines: int = 1) -> str:
        """The last non-empty lines the process printed."""
        try:
            text = (self.workdir / "firmware.log").read_text(errors="replace")
        except OSError:
            return ""
        kept = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return " | ".join(kept[-lines:])


def _free(port: int, kind: int) -> bool:
    """Whether nothing is bound to ``port`` (any address: the firmware binds them all). TCP
    ports are probed with SO_REUSEADDR, as the firmware binds them: a connection of an
    earlier run left in TIME_WAIT does not count, a listener does."""
    with socket.socket(socket.AF_INET, kind) as s:
        if kind == socket.SOCK_STREAM:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


class _InstanceLock:
    """An instance number held by this process (an flock'ed file in the temp directory),
    so two fleets starting at once, in any processes, never take the same ports."""

    def __init__(self, kind: str, n: int) -> None:
        self.n = n
        path = Path(tempfile.gettempdir()) / f"mavplan-firmware-{kind}-{n}.lock"
        self.fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self.fd)
            raise

    def release(self) -> None:
        with contextlib.suppress(OSError):
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)


def _instance_ports(kind: str, n: int) -> list[tuple[int, int]]:
    if kind == ARDUPILOT:
        return [(5760 + 10 * n + k, socket.SOCK_STREAM) for k in (0, 2, 3)]
    ports = (18570, 14580, 14280, 13030, 19450, PX4_GCS_RELAY)
    return [(p + n, socket.SOCK_DGRAM) for p in ports]


def free_instances(kind: str, count: int) -> list[_InstanceLock]:
    """Locks on the ``count`` lowest instance numbers not held by another fleet and whose
    ports are all free."""
    out: list[_InstanceLock] = []
    n = 0
    while len(out) < count:
        if n > MAX_INSTANCE:
            for lock in out:
                lock.release()
            raise FirmwareError(f"no free firmware instance numbers (ports) for {count} vehicles")
        try:
            lock = _InstanceLock(kind, n)
        except OSError:
            n += 1
            continue
        if all(_free(p, k) for p, k in _instance_ports(kind, n)) and not _px4_server(kind, n):
            out.append(lock)
        else:
            lock.release()
        n += 1
    return out


def _px4_server(kind: str, n: int) -> bool:
    """Whether a PX4 server of instance ``n`` answers on its socket (``px4 -i N`` refuses
    to start then: "PX4 server already running for instance N")."""
    if kind == ARDUPILOT:
        return False
    path = Path(tempfile.gettempdir()) / f"px4-sock-{n}"
    if not path.exists():
        return False
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        try:
            s.connect(str(path))
        except OSError:
            return False
    return True


def _px4_bin(firmware: Firmware, root: Path) -> Path:
    """A bin directory whose px4-* links work: the firmware's own when they do, else a
    copy of the links (``links.txt``) beside a link to the real px4 (shared/px4's README)."""
    bindir = firmware.binaries["airplane"].parent
    probe = bindir / "px4-param"
    if probe.exists() and os.access(probe, os.X_OK):
        return bindir
    links = firmware.root / "links.txt"
    names = (
        links.read_text().split()
        if links.is_file()
        else [p.name for p in bindir.iterdir() if p.name.startswith("px4-")]
    )
    mine = root / "bin"
    mine.mkdir()
    (mine / "px4").symlink_to(firmware.binaries["airplane"])
    for name in names:
        if name.endswith(".sh"):
            continue
        (mine / name).symlink_to("px4")
    alias = bindir / "px4-alias.sh"
    if alias.is_file():
        shutil.copy(alias, mine / "px4-alias.sh")
    return mine


def _quiet_px4(v: FirmwareVehicle, speedup: float) -> None:
    """Bring PX4's SITL stream rates down to a radio's on both links: every message heard
    faster than twice STREAM_HZ (simulated) is asked for at STREAM_HZ; GLOBAL_POSITION_INT
    at 10 Hz (telemetry)."""
    from mavproto.mavlink2 import mavutil

    for connection, fast in ((v.connection, (33,)),):
        conn = mavutil.mavlink_connection(connection, source_system=255, source_component=190)
        try:
            conn.mav.heartbeat_send(6, 8, 0, 0, 0)
            counts: dict[int, int] = {}
            t_end = time.monotonic() + LISTEN_S
            while time.monotonic() < t_end:
                msg = conn.recv_match(blocking=True, timeout=0.05)
                if msg is not None and msg.get_srcSystem() == v.spec.sysid:
                    counts[msg.get_msgId()] = counts.get(msg.get_msgId(), 0) + 1
            loud = [m for m, n in counts.items() if n / LISTEN_S > 2 * STREAM_HZ * speedup]
            for _ in range(2):  # UDP: twice, the answers are not awaited
                for msg_id in sorted({*loud, *fast}):
                    hz = 10.0 if msg_id in fast else STREAM_HZ
                    conn.mav.command_long_send(
                        v.spec.sysid, 1, 511, 0, msg_id, int(1e6 / hz), 0, 0, 0, 0, 0
                    )
                time.sleep(0.05)
        finally:
            conn.close()


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the thread that started it dies (Linux
    prctl PR_SET_PDEATHSIG), so even a killed mavplan leaves no firmware running."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG = 1


def _format_param(value: float) -> str:
    return f"{value:.6g}"


class FirmwareFleet:
    """Start ``specs`` on ``firmware``; ``with FirmwareFleet(...) as fleet:`` stops them all."""

    def __init__(
        self,
        firmware: Firmware,
        specs: Sequence[VehicleSpec],
        *,
        speedup: float = 1.0,
        defaults: str | Path | None = None,
        ready_timeout: float | None = None,
        on_status: Callable[[str], None] | None = None,
    ) -> None:
        if not specs:
            raise FirmwareError("no vehicles to start")
        if not speedup > 0:
            raise FirmwareError(f"--speedup must be > 0, got {speedup}")
        self.firmware = firmware
        self.specs = list(specs)
        self.speedup = float(speedup)
        self.defaults = Path(defaults) if defaults else None
        self.ready_timeout = (
            ready_timeout if ready_timeout is not None else BOOT_WALL_S + BOOT_SIM_S / speedup
        )
        self.on_status = on_status or (lambda text: None)
        self.vehicles: list[FirmwareVehicle] = []
        self._root: Path | None = None
        self._locks: list[_InstanceLock] = []

    # -- life cycle ----------------------------------------------------------------------

    def __enter__(self) -> FirmwareFleet:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        """Start every vehicle and wait until each is ready to arm; on any failure stop
        them all and raise FirmwareError naming the vehicle."""
        self._root = Path(tempfile.mkdtemp(prefix="mavplan-firmware-"))
        try:
            self._locks = free_instances(self.firmware.kind, len(self.specs))
            instances = [lock.n for lock in self._locks]
            px4 = self.firmware.kind != ARDUPILOT
            bindir = _px4_bin(self.firmware, self._root) if px4 else None
            for spec, n in zip(self.specs, instances, strict=True):
                self.vehicles.append(self._launch(spec, n, bindir))
            for v in self.vehicles:
                self._wait(v)
        except BaseException:
            self.stop()
            raise

    def stop(self) -> None:
        """Stop every process this fleet started (SIGTERM to its process group, SIGKILL
        after STOP_WAIT_S) and remove the working directories."""
        for v in self.vehicles:
            if v.process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(v.process.pid, signal.SIGTERM)
        deadline = time.monotonic() + STOP_WAIT_S
        for v in self.vehicles:
            try:
                v.process.wait(max(deadline - time.monotonic(), 0.05))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(v.process.pid, signal.SIGKILL)
                v.process.wait(5)
            for relay in v.relays:
                relay.close()
        self.vehicles = []
        for lock in self._locks:
            lock.release()
        self._locks = []
        if self._root is not None:
            shutil.rmtree(self._root, ignore_errors=True)
            self._root = None

    # -- one vehicle ---------------------------------------------------------------------

    def _launch(self, spec: VehicleSpec, n: int, bindir: Path | None) -> FirmwareVehicle:
        assert self._root is not None
        workdir = self._root / f"vehicle-{n}"
        workdir.mkdir()
        env = dict(os.environ)
        if self.firmware.kind == ARDUPILOT:
            argv, connection, check = self._ardupilot_argv(spec, n, workdir)
        else:
            assert bindir is not None
            argv, connection, check = self._px4_argv(spec, n, bindir, env)
        log = open(workdir / "firmware.log", "wb")  # noqa: SIM115 - the child owns it
        try:
            process = subprocess.Popen(
                argv,
                cwd=workdir,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # its own process group: stopped as one, by PID
                preexec_fn=_die_with_parent,
            )
        except OSError as exc:
            raise FirmwareError(
                f"vehicle {spec.vehicle}: cannot start {argv[0]}: {exc.strerror}"
            ) from None
        finally:
            log.close()
        self.on_status(f"vehicle {spec.vehicle}: started {Path(argv[0]).name} pid {process.pid}")
        vehicle = FirmwareVehicle(spec, n, process, workdir, connection, check)
        if self.firmware.kind != ARDUPILOT:
            vehicle.relays = [Hub(18570 + n, PX4_GCS_RELAY + n)]
        return vehicle

    def _ardupilot_argv(self, spec: VehicleSpec, n: int, workdir: Path):
        frame = "plane" if spec.frame in ("plane", "airplane") else "copter"
        binary = self.firmware.binaries.get(frame)
        if binary is None:
            raise FirmwareError(
                f"vehicle {spec.vehicle}: {self.firmware.root} has no ardu{frame} "
                f"(it has {', '.join(p.name for p in self.firmware.binaries.values())})"
            )
        base = self.defaults or self.firmware.defaults.get(frame)
        if base is None:
            raise FirmwareError(
                f"{self.firmware.root}: no {frame}.parm beside the firmware nor in an ArduPilot "
                "source tree above it; give one with --defaults FILE"
            )
        mine = workdir / "mavplan.parm"
        mine.write_text("".join(f"{k} {_format_param(v)}\n" for k, v in spec.params.items()))
        lat, lon, alt = spec.home
        argv = [
            str(binary),
            "-w",
            "--model",
            "plane" if frame == "plane" else "quad",
            "--speedup",
            f"{self.speedup:g}",
            "--home",
            f"{lat:.7f},{lon:.7f},{alt:g},{spec.heading % 360:g}",
            "--defaults",
            f"{base},{mine}",
            "-I",
            str(n),
            "--sysid",
            str(spec.sysid),
            "--serial0",
            spec.serial0 or "tcp:0",
        ]
        if spec.serial0 and spec.serial0.startswith("udpclient:"):
            connection = "udpin:" + spec.serial0.split(":", 1)[1]
        else:
            connection = f"tcp:{HOST}:{5760 + 10 * n}"
        return argv, connection, f"tcp:{HOST}:{5762 + 10 * n}"

    def _px4_argv(self, spec: VehicleSpec, n: int, bindir: Path, env: dict[str, str]):
        lat, lon, alt = spec.home
        model = "sihsim_airplane" if spec.frame in ("airplane", "plane") else "sihsim_quadx"
        env.update(
            {
                "PX4_SIM_MODEL": model,
                "PX4_SIM_SPEED_FACTOR": f"{self.speedup:g}",
                "PX4_HOME_LAT": f"{lat:.7f}",
                "PX4_HOME_LON": f"{lon:.7f}",
                "PX4_HOME_ALT": f"{alt:g}",
                "PX4_PARAM_MAV_SYS_ID": str(spec.sysid),
            }
        )
        for name, value in spec.params.items():
            env[f"PX4_PARAM_{name}"] = _format_param(value)
        env["PATH"] = f"{bindir}:{env.get('PATH', '')}"
        assert self.firmware.etc is not None
        argv = [str(bindir / "px4"), "-d", "-i", str(n), str(self.firmware.etc)]
        connection = f"udpout:{HOST}:{PX4_GCS_RELAY + n}"
        return argv, connection, connection  # the hub serves both

    def _wait(self, v: FirmwareVehicle) -> None:
        name = f"vehicle {v.spec.vehicle} ({self.firmware.label()} instance {v.instance})"
        state = wait_ready(
            v.check_connection,
            v.spec.sysid,
            self.ready_timeout,
            alive=lambda: v.process.poll() is None,
        )
        v.readiness = state
        if v.process.poll() is not None:
            tail = v.log_tail()
            raise FirmwareError(
                f"{name} exited with code {v.process.returncode} before it was ready"
                + (f": {tail}" if tail else "")
            )
        if not state.ready:
            raise FirmwareError(
                f"{name} not ready to arm after {self.ready_timeout:.0f} s: {state.missing()}"
            )
        if self.firmware.kind != ARDUPILOT:
            _quiet_px4(v, self.speedup)
        self.on_status(f"{name}: ready to arm")
