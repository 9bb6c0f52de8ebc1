"""The same scripted MAVLink sessions against our simulator and the real firmware.

(The harness; ``benchmarks/differential.py`` is the script that prints and keeps
RESULTS.md.)

Issue 19: ``sitl_mock`` must answer like ArduPlane and PX4. Each session is a
script of raw pymavlink messages (sent one by one, whatever the vehicle asks);
every answer is recorded, normalised (re-requests of the item already asked for
are timing, not protocol, and are dropped) and what the vehicle holds afterwards
is read back. :func:`run_sessions` runs them on one target; the test module
``tests/firmware/test_differential.py`` compares sim and firmware session by
session, and this script prints both side by side and writes RESULTS.md.

    python benchmarks/differential.py                  # sessions, both autopilots
    python benchmarks/differential.py --flight         # also fly cmac-2x6-firmware on both
    python benchmarks/differential.py --autopilots ardupilot-plane --sessions plain,fence
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavproto.items import Command, Frame, MissionItem, MissionType

ROOT = Path(__file__).resolve().parent.parent  # a source checkout: ../shared beside it

CMAC = (-35.363261, 149.165230, 584.0)
GCS_SYSID, OTHER_SYSID = 255, 254
# Firmware (and simulator) speed-up for the sessions. A scripted step waits up to FIRST
# wall s for an answer; the gap between two messages must stay below the upload timeout
# in wall s (ArduPilot 8 s, PX4 5 s simulated), also on an idle machine.
SPEEDUPS = {"ardupilot-plane": 5.0, "px4": 4.0}
WINDOW = 0.25  # wall s of answers collected by a fixed window
FIRST = 0.8  # wall s a step waits for its first answer (4 s simulated at x5, 1.6 at x2)
QUIET = 0.15  # then until this long passes without another
MAX_STEP = 2.0  # wall s at most per step
AUTOPILOTS = ("ardupilot-plane", "px4")
RESULT_NAMES = {
    0: "ACCEPTED",
    1: "ERROR",
    2: "UNSUPPORTED_FRAME",
    3: "UNSUPPORTED",
    4: "NO_SPACE",
    5: "INVALID",
    13: "INVALID_SEQUENCE",
    14: "DENIED",
    15: "OPERATION_CANCELLED",
}
CMD_RESULT = {0: "ACCEPTED", 1: "TEMP_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED"}
_WATCHED = {
    "MISSION_REQUEST",
    "MISSION_REQUEST_INT",
    "MISSION_ACK",
    "MISSION_COUNT",
    "MISSION_ITEM",
    "MISSION_ITEM_INT",
    "COMMAND_ACK",
}


# -- the vehicles ---------------------------------------------------------------------


@dataclass
class Target:
    """One vehicle to run sessions on: where to reach it and what it is."""

    kind: str  # "sim" | "firmware"
    autopilot: str  # ardupilot-plane | px4
    connection: str
    sysid: int = 1
    home: tuple[float, float, float] = CMAC

    @property
    def ardupilot(self) -> bool:
        return self.autopilot.startswith("ardupilot")


def firmware_dir(autopilot: str) -> Path | None:
    """MAVPLAN_ARDUPILOT_DIR / MAVPLAN_PX4_DIR, else ../shared/<name> beside the repo."""
    env = "MAVPLAN_ARDUPILOT_DIR" if autopilot.startswith("ardupilot") else "MAVPLAN_PX4_DIR"
    name = "ardupilot" if autopilot.startswith("ardupilot") else "px4"
    value = os.environ.get(env)
    if value:
        return Path(value)
    default = ROOT.parent / "shared" / name
    return default if default.exists() else None


def firmware_params(autopilot: str) -> dict[str, float]:
    # PX4 fixed wing refuses to arm a mission without a landing (MIS_TKO_LAND_REQ); the
    # flying session has none, on either vehicle.
    return {} if autopilot.startswith("ardupilot") else {"MIS_TKO_LAND_REQ": 0}


@contextlib.contextmanager
def sim_target(autopilot: str, speed: float = 20.0) -> Iterator[Target]:
    """One sitl_mock vehicle at CMAC (udpout)."""
    from sitl_mock.fleet import Fleet
    from sitl_mock.vehicle import VehicleConfig

    speedup = SPEEDUPS[autopilot]
    # a plane's turn rate: ArduPlane / PX4 bank some 45 deg at 20 m/s (28 deg/s)
    config = VehicleConfig(
        autopilot=autopilot, home=CMAC, speed=speed, max_turn_rate=20.0, speedup=speedup
    )
    with Fleet(1, base_port=None, config=config) as fleet:
        with fleet.lock:  # the parameters the firmware vehicle is started with
            for name, value in firmware_params(autopilot).items():
                fleet.vehicle(1).params[name].value = float(value)
        yield Target("sim", autopilot, fleet.connection(1))


@contextlib.contextmanager
def firmware_target(autopilot: str, directory: Path | None = None) -> Iterator[Target]:
    """One firmware vehicle at CMAC (FirmwareFleet; stopped by PID on exit)."""
    from sitl_firmware import FirmwareError, FirmwareFleet, VehicleSpec, find_firmware

    directory = directory or firmware_dir(autopilot)
    if directory is None:
        raise FileNotFoundError(f"no firmware for {autopilot}")
    fw = find_firmware(directory)
    frame = "plane" if autopilot.startswith("ardupilot") else "airplane"
    spec = VehicleSpec("1", 1, CMAC, 0.0, frame, params=firmware_params(autopilot))
    fleet = None
    for attempt in range(3):
        fleet = FirmwareFleet(fw, [spec], speedup=SPEEDUPS[autopilot])
        try:
            fleet.start()
            break
        except FirmwareError:
            # another user's firmware may have taken the same instance a moment ago
            # ("PX4 server already running for instance 0"): try the next free one
            if attempt == 2:
                raise
            time.sleep(2.0)
    try:
        yield Target("firmware", autopilot, fleet.vehicles[0].connection)
    finally:
        fleet.stop()


# -- one ground station, scripted --------------------------------------------------------


@dataclass
class Record:
    """What one session saw: (step, answers) in order, then what the vehicle holds."""

    session: str
    steps: list[tuple[str, list[str]]] = field(default_factory=list)

    def lines(self) -> list[str]:
        return [f"{step}: {', '.join(ans) or '-'}" for step, ans in self.steps]


class Gcs:
    """A pymavlink link that sends scripted messages (as sysid 255 or 254) and records."""

    def __init__(self, target: Target) -> None:
        self.target = target
        self.conn = mavutil.mavlink_connection(
            target.connection, source_system=GCS_SYSID, source_component=190, autoreconnect=True
        )
        self.record = Record("")
        self._last_request: dict[tuple[int, int], int] = {}
        self._last_command_ack: tuple[int, int] | None = None
        self.current: int | None = None  # last MISSION_CURRENT seq seen
        self.mode: int | None = None
        self.armed = False
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            self.heartbeat()
            msg = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if msg is not None and msg.get_srcSystem() == target.sysid:
                break
        else:
            raise TimeoutError(f"no heartbeat from {target.connection}")

    def close(self) -> None:
        self.conn.close()

    def heartbeat(self) -> None:
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    # -- sending -------------------------------------------------------------------

    def send(self, msg, sysid: int = GCS_SYSID) -> None:
        self.conn.mav.srcSystem = sysid
        try:
            self.conn.mav.send(msg)
        finally:
            self.conn.mav.srcSystem = GCS_SYSID

    def count(self, n: int, mission_type: int = 0):
        return mavlink.MAVLink_mission_count_message(self.target.sysid, 1, n, mission_type)

    def item(self, it: MissionItem):
        return mavlink.MAVLink_mission_item_int_message(
            self.target.sysid,
            1,
            it.seq,
            it.frame,
            it.command,
            it.current,
            it.autocontinue,
            it.param1,
            it.param2,
            it.param3,
            it.param4,
            it.wire_x,
            it.wire_y,
            it.z,
            it.mission_type,
        )

    def command(self, command: int, *params: float):
        p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
        return mavlink.MAVLink_command_long_message(self.target.sysid, 1, command, 0, *p)

    # -- receiving -----------------------------------------------------------------

    def _note(self, msg) -> str | None:
        """One answer as a normalised string (None: not recorded)."""
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.mode, self.armed = msg.custom_mode, bool(msg.base_mode & 128)
        if kind == "MISSION_CURRENT":
            self.current = msg.seq
        if kind not in _WATCHED:
            return None
        to = getattr(msg, "target_system", GCS_SYSID)
        tail = "" if to == GCS_SYSID else f" to {to}"
        mt = getattr(msg, "mission_type", 0)
        tname = "" if mt == 0 else f" {MissionType(mt).name.lower()}"
        if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            key = (to, mt)
            if self._last_request.get(key) == msg.seq:
                return None  # a re-request: timing, not protocol
            self._last_request[key] = msg.seq
            return f"{kind.replace('MISSION_', '')} {msg.seq}{tname}{tail}"
        if kind == "MISSION_ACK":
            return f"ACK {RESULT_NAMES.get(msg.type, msg.type)}{tname}{tail}"
        if kind == "MISSION_COUNT":
            return f"COUNT {msg.count}{tname}{tail}"
        if kind in ("MISSION_ITEM", "MISSION_ITEM_INT"):
            return f"ITEM {msg.seq}{tname}"
        if kind == "COMMAND_ACK" and (msg.command, msg.result) == self._last_command_ack:
            # PX4 answers DO_SET_MODE twice (commander, then again as the mode changes);
            # one ACK is what a ground station waits for, a second is noise it ignores.
            return None
        self._last_command_ack = (msg.command, msg.result)
        name = mavlink.enums["MAV_CMD"].get(msg.command)
        cmd = name.name.replace("MAV_CMD_", "") if name else str(msg.command)
        return f"COMMAND_ACK {cmd} {CMD_RESULT.get(msg.result, msg.result)}"

    def collect(
        self,
        window: float = WINDOW,
        until: Callable[[object], bool] | None = None,
        first: float = 0.0,
        quiet: float = QUIET,
    ):
        """Answers from the vehicle for ``window`` s (or until ``until(msg)``). With
        ``first``: wait up to ``first`` s for a first answer, then until ``quiet`` s pass
        without one (a loaded machine delays answers; they still land in their step)."""
        out: list[str] = []
        start = last = time.monotonic()
        deadline = start + window
        while True:
            now = time.monotonic()
            if first:
                deadline = start + first if not out else min(last + quiet, start + MAX_STEP)
            left = deadline - now
            if left <= 0:
                return out
            msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.05))
            if msg is None or msg.get_srcSystem() != self.target.sysid:
                continue
            if msg.get_srcComponent() != 1:
                continue
            note = self._note(msg)
            if note is not None:
                out.append(note)
                last = time.monotonic()
            if until is not None and until(msg):
                return out

    def step(self, label: str, msg=None, sysid: int = GCS_SYSID, window: float | None = None):
        """Send ``msg`` (if any) and record what comes back: everything until QUIET s pass
        without an answer after the first, or FIRST s without any (or a fixed window)."""
        self._last_command_ack = None
        if msg is not None:
            self.send(msg, sysid)
        answers = self.collect(window) if window is not None else self.collect(first=FIRST)
        self.record.steps.append((label, answers))
        return answers

    def note(self, label: str, text: str) -> None:
        self.record.steps.append((label, [text]))

    def wait_current(self, timeout: float = 2.5) -> int | None:
        """The next MISSION_CURRENT seq (streamed), or None."""
        self.current = None
        self.collect(timeout, until=lambda m: m.get_type() == "MISSION_CURRENT")
        return self.current

    def position(self, timeout: float = 2.0) -> tuple[float, float] | None:
        msg = self.conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=timeout)
        return None if msg is None else (msg.lat / 1e7, msg.lon / 1e7)

    def closing_on(self, old: MissionItem, new: MissionItem, seconds: float = 12.0) -> str:
        """Which of two points the vehicle gets closer to over ``seconds`` simulated (time
        to turn toward either)."""
        a = self.position()
        time.sleep(seconds / SPEEDUPS[self.target.autopilot])
        self.conn.recv_match(blocking=False)
        while self.conn.recv_match(blocking=False) is not None:
            pass
        b = self.position()
        if a is None or b is None:
            return "no position"

        def dist(p: tuple[float, float], it: MissionItem) -> float:
            north = (it.x - p[0]) * 111_320
            east = (it.y - p[1]) * 111_320 * math.cos(math.radians(p[0]))
            return math.hypot(north, east)

        d_old, d_new = dist(b, old) - dist(a, old), dist(b, new) - dist(a, new)
        return "the new item" if d_new < d_old else "the old item"

    # -- reading back ----------------------------------------------------------------

    def download(self, mission_type: int = 0) -> list | None:
        """The stored list (MISSION_ITEM_INT messages) by a patient download; None: failed."""
        sysid = self.target.sysid
        count = None
        for _ in range(4):
            self.send(mavlink.MAVLink_mission_request_list_message(sysid, 1, mission_type))
            msg = self.conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=1.0)
            if msg is not None and msg.get_srcSystem() == sysid:
                count = msg.count
                break
        if count is None:
            return None
        items = []
        for seq in range(count):
            got = None
            for _ in range(4):
                self.send(mavlink.MAVLink_mission_request_int_message(sysid, 1, seq, mission_type))
                deadline = time.monotonic() + 1.0
                while time.monotonic() < deadline:
                    msg = self.conn.recv_match(
                        type=["MISSION_ITEM_INT", "MISSION_ACK"], blocking=True, timeout=0.2
                    )
                    if msg is not None and msg.get_type() == "MISSION_ITEM_INT" and msg.seq == seq:
                        got = msg
                        break
                if got is not None:
                    break
            if got is None:
                return None
            items.append(got)
        self.send(mavlink.MAVLink_mission_ack_message(sysid, 1, 0, mission_type))
        return items

    def readback(self, mission_type: int = 0, label: str = "stored") -> None:
        """Record what the vehicle holds: the count and every item, seq 0 described."""
        items = self.download(mission_type)
        if items is None:
            self.note(label, "download failed")
            return
        texts = [f"{len(items)} items"]
        for k, msg in enumerate(items):
            texts.append(self._describe(msg, k == 0 and mission_type == 0))
        self.record.steps.append((label, texts))

    def _describe(self, msg, seq0: bool) -> str:
        it = MissionItem.from_message(msg)
        if seq0 and self.target.ardupilot and it.is_global:
            home = self.target.home
            north = (it.x - home[0]) * 111_320
            east = (it.y - home[1]) * 111_320 * math.cos(math.radians(home[0]))
            where = "home" if math.hypot(north, east) < 20 else f"({it.x:.5f},{it.y:.5f})"
            return f"#{it.seq} cmd {it.command} frame {it.frame} at {where}"
        params = ",".join(f"{p:g}" for p in (it.param1, it.param2, it.param3, it.param4))
        return (
            f"#{it.seq} cmd {it.command} frame {it.frame} ac {it.autocontinue} p {params} "
            f"xyz {it.x:.5f},{it.y:.5f},{it.z:.2f}"
        )

    # -- settling between sessions -----------------------------------------------------

    def settle(self) -> None:
        """End any transfer either sender left open and clear MISSION and FENCE."""
        for sysid in (OTHER_SYSID, GCS_SYSID):
            for mt in (0, 1):
                if self.target.ardupilot:
                    self.send(self.count(0, mt), sysid)  # completes an open upload, empty
                else:
                    cancel = mavlink.MAVLink_mission_ack_message(self.target.sysid, 1, 15, mt)
                    self.send(cancel, sysid)
        self.collect(first=FIRST, quiet=0.3)
        self.send(mavlink.MAVLink_mission_clear_all_message(self.target.sysid, 1, 0))
        self.send(mavlink.MAVLink_mission_clear_all_message(self.target.sysid, 1, 1))
        self.heartbeat()
        self.collect(first=FIRST, quiet=0.3)
        self._last_request.clear()


# -- the missions ---------------------------------------------------------------------


def _offset(n: float, e: float) -> tuple[float, float]:
    lat = CMAC[0] + n / 111_320
    lon = CMAC[1] + e / (111_320 * math.cos(math.radians(CMAC[0])))
    return lat, lon


def mission(target: Target, variant: int = 0) -> list[MissionItem]:
    """Takeoff and four waypoints 600 m out (ArduPilot: home first, seq 0); ``variant`` 1
    puts the waypoints elsewhere (the mission uploaded in flight)."""
    pts = [(600, 0), (600, 600), (0, 600), (-300, 300)]
    if variant:
        pts = [(-600, -600), (-900, 0), (-600, 600), (-300, -300)]
    items = [
        MissionItem(
            0, Command.NAV_TAKEOFF, Frame.GLOBAL_RELATIVE_ALT, param1=15, x=CMAC[0], y=CMAC[1], z=60
        )
    ]
    for n, e in pts:
        lat, lon = _offset(n, e)
        items.append(
            MissionItem(0, Command.NAV_WAYPOINT, Frame.GLOBAL_RELATIVE_ALT, x=lat, y=lon, z=100)
        )
    if target.ardupilot:
        home = MissionItem(0, Command.NAV_WAYPOINT, Frame.GLOBAL, x=CMAC[0], y=CMAC[1], z=CMAC[2])
        items = [home, *items]
    return [replace(it, seq=k, current=int(k == 0)) for k, it in enumerate(items)]


def fence(target: Target) -> list[MissionItem]:
    """An inclusion polygon of four vertices, 2 km across."""
    corners = [(-1000, -1000), (1000, -1000), (1000, 1000), (-1000, 1000)]
    out = []
    for k, (n, e) in enumerate(corners):
        lat, lon = _offset(n, e)
        out.append(
            MissionItem(
                k,
                Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                Frame.GLOBAL,
                param1=4,
                x=lat,
                y=lon,
                mission_type=MissionType.FENCE,
            )
        )
    return out


# -- the sessions ---------------------------------------------------------------------


def _upload(g: Gcs, items: list[MissionItem], label: str = "", mission_type: int = 0) -> None:
    g.step(f"{label}COUNT {len(items)}", g.count(len(items), mission_type))
    for it in items:
        g.step(f"{label}ITEM {it.seq}", g.item(it))


def s_plain(g: Gcs) -> None:
    _upload(g, mission(g.target))
    g.readback()


def s_duplicate(g: Gcs) -> None:
    items = mission(g.target)
    g.step(f"COUNT {len(items)}", g.count(len(items)))
    g.step("ITEM 0", g.item(items[0]))
    g.step("ITEM 0 again", g.item(items[0]))
    g.step("ITEM 1", g.item(items[1]))
    g.step("ITEM 1 again", g.item(items[1]))
    for it in items[2:]:
        g.step(f"ITEM {it.seq}", g.item(it))
    g.readback()


def s_lost_ack(g: Gcs) -> None:
    items = mission(g.target)
    _upload(g, items)
    g.step(f"ITEM {items[-1].seq} again (ACK lost)", g.item(items[-1]))
    g.readback()


def s_download_during_upload(g: Gcs) -> None:
    items = mission(g.target)
    g.step(f"COUNT {len(items)}", g.count(len(items)))
    g.step("ITEM 0", g.item(items[0]))
    g.step("REQUEST_LIST", mavlink.MAVLink_mission_request_list_message(g.target.sysid, 1, 0))
    for it in items[1:]:
        g.step(f"ITEM {it.seq}", g.item(it))
    g.readback()


def s_clear_during_upload(g: Gcs) -> None:
    items = mission(g.target)
    g.step(f"COUNT {len(items)}", g.count(len(items)))
    g.step("ITEM 0", g.item(items[0]))
    g.step("CLEAR_ALL", mavlink.MAVLink_mission_clear_all_message(g.target.sysid, 1, 0))
    for it in items[1:]:
        g.step(f"ITEM {it.seq}", g.item(it))
    g.readback()


def s_second_sender(g: Gcs) -> None:
    items = mission(g.target)
    g.step(f"COUNT {len(items)}", g.count(len(items)))
    g.step("ITEM 0", g.item(items[0]))
    g.step(f"254: COUNT {len(items)}", g.count(len(items)), sysid=OTHER_SYSID)
    g.step("254: ITEM 1", g.item(items[1]), sysid=OTHER_SYSID)
    for it in items[1:]:
        g.step(f"ITEM {it.seq}", g.item(it))
    g.readback()


def s_fence(g: Gcs) -> None:
    _upload(g, fence(g.target), mission_type=MissionType.FENCE)
    g.readback(MissionType.FENCE, "fence stored")


def s_set_current(g: Gcs) -> None:
    items = mission(g.target)
    _upload(g, items)
    sysid = g.target.sysid
    for seq in (2, 0, 99):
        g.send(mavlink.MAVLink_mission_set_current_message(sysid, 1, seq))
        answers = g.collect(first=0.5)  # no answer expected: a short wait
        g.record.steps.append((f"MISSION_SET_CURRENT {seq}", answers))
        g.note(f"MISSION_CURRENT after SET_CURRENT {seq}", f"seq {g.wait_current()}")
    for seq in (3, 99):
        g.step(f"DO_SET_MISSION_CURRENT {seq}", g.command(224, seq))
        g.note(f"MISSION_CURRENT after DO_SET {seq}", f"seq {g.wait_current()}")


_AUTO = {True: (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10, 0), False: (1, 4, 4)}


def s_upload_in_flight(g: Gcs) -> None:
    """Fly the mission, then upload another of the same length while flying item 3."""
    items = mission(g.target)
    _upload(g, items)
    base, main, sub = _AUTO[g.target.ardupilot]
    g.step("DO_SET_MODE AUTO", g.command(176, base, main, sub), window=0.5)
    ok = g.step("ARM", g.command(400, 1), window=1.0)
    if not any("ACCEPTED" in a for a in ok):
        for _ in range(20):  # the firmware may be a moment from armable
            time.sleep(0.5)
            ok = g.collect(0.1) + [a for a in g.step("ARM", g.command(400, 1), window=0.5)]
            if any("COMMAND_ACK COMPONENT_ARM_DISARM ACCEPTED" in a for a in ok):
                break
    g.step("MISSION_START", g.command(300, 0, 0), window=0.5)
    want = 3 if g.target.ardupilot else 2  # the third waypoint on both
    seen = None
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        seen = g.wait_current()
        if seen is not None and seen >= want:
            break
    g.note("flying", f"MISSION_CURRENT reached {want}: {seen is not None and seen >= want}")
    new = mission(g.target, variant=1)
    _upload(g, new, label="in flight: ")
    current = g.wait_current()
    g.note("MISSION_CURRENT after new mission", f"seq {current}")
    if current is not None and 0 <= current < len(new):
        g.note(f"flying toward (item {current})", g.closing_on(items[current], new[current]))
    g.collect(0.3)
    g.note("mode after new mission", f"custom_mode {g.mode} armed {g.armed}")
    g.readback()


SESSIONS: dict[str, Callable[[Gcs], None]] = {
    "plain": s_plain,
    "duplicate": s_duplicate,
    "lost_ack": s_lost_ack,
    "download_during_upload": s_download_during_upload,
    "clear_during_upload": s_clear_during_upload,
    "second_sender": s_second_sender,
    "fence": s_fence,
    "set_current": s_set_current,
    "upload_in_flight": s_upload_in_flight,  # last: it leaves the vehicle flying
}


def run_session(target: Target, name: str, gcs: Gcs | None = None) -> Record:
    own = gcs is None
    g = gcs or Gcs(target)
    try:
        g.settle()
        g.record = Record(name)
        SESSIONS[name](g)
        return g.record
    finally:
        if own:
            g.close()


def run_sessions(target: Target, names: list[str]) -> dict[str, Record]:
    g = Gcs(target)
    try:
        return {name: run_session(target, name, g) for name in names}
    finally:
        g.close()


# Differences known and not yet fixed, by (autopilot, session): the step prefixes that may
# differ. None today: PX4's fence items stored with autocontinue 0 and its UNSUPPORTED
# MAV_CMD_DO_SET_MISSION_CURRENT are in the PX4 profile and our simulator.
PENDING: dict[tuple[str, str], tuple[str, ...]] = {}


def differences(sim: Record, fw: Record) -> list[str]:
    """The steps whose answers differ: 'step: sim X | firmware Y'."""
    out = []
    for (step_s, a_s), (step_f, a_f) in zip(sim.steps, fw.steps, strict=False):
        if step_s != step_f or a_s != a_f:
            out.append(f"{step_f}: sim {', '.join(a_s) or '-'} | firmware {', '.join(a_f) or '-'}")
    if len(sim.steps) != len(fw.steps):
        out.append(f"steps: sim {len(sim.steps)} | firmware {len(fw.steps)}")
    return out
