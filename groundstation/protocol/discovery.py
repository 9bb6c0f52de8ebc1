"""Which vehicles a link hears, from their HEARTBEATs, as pure state (no socket, no clock).

:class:`Discovery` is fed every HEARTBEAT a link receives and remembers the
first one of each system (its component, autopilot and type): a ground
station, an onboard computer and our own system id are not vehicles.
:class:`HeartbeatWait` is one caller waiting for a vehicle: fed the time, it
says when the vehicle is there, and after its timeout raises
:class:`~groundstation.protocol.results.VehicleNotFound` naming who did answer
(a wrong port or a mission planned for another vehicle says so).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.protocol.results import VehicleNotFound

ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA  # 3
AUTOPILOT_NAMES = {
    mavlink.MAV_AUTOPILOT_GENERIC: "generic",
    ARDUPILOT: "ArduPilot",
    mavlink.MAV_AUTOPILOT_PX4: "PX4",
}
_NOT_A_VEHICLE = frozenset({mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER})


@dataclass(frozen=True)
class VehicleInfo:
    """What a vehicle's HEARTBEAT told us."""

    system_id: int
    component_id: int
    autopilot: int
    vehicle_type: int

    @property
    def is_ardupilot(self) -> bool:
        return self.autopilot == ARDUPILOT

    @property
    def autopilot_name(self) -> str:
        return AUTOPILOT_NAMES.get(self.autopilot, f"autopilot {self.autopilot}")


class Discovery:
    """The vehicles heard so far, in the order they were first heard."""

    def __init__(self, own_system: int) -> None:
        self.own_system = own_system
        self._vehicles: dict[int, VehicleInfo] = {}

    def is_vehicle(self, heartbeat: Any) -> bool:
        """Whether a HEARTBEAT comes from a vehicle (not a GCS, a companion, or us)."""
        return heartbeat.type not in _NOT_A_VEHICLE and heartbeat.get_srcSystem() != self.own_system

    def receive(self, heartbeat: Any) -> VehicleInfo | None:
        """Take one HEARTBEAT; the vehicle's info if this is the first heard from it."""
        sid = heartbeat.get_srcSystem()
        if not self.is_vehicle(heartbeat) or sid in self._vehicles:
            return None
        info = VehicleInfo(sid, heartbeat.get_srcComponent(), heartbeat.autopilot, heartbeat.type)
        self._vehicles[sid] = info
        return info

    def find(self, system_id: int | None = None) -> VehicleInfo | None:
        """Vehicle ``system_id``, or with None the first vehicle heard; None if not heard."""
        if system_id is None:
            return next(iter(self._vehicles.values()), None)
        return self._vehicles.get(system_id)

    def vehicles(self) -> list[VehicleInfo]:
        return list(self._vehicles.values())


class HeartbeatWait:
    """One wait for a vehicle's HEARTBEAT, ending by ``now + timeout``.

    ``connection`` and ``signed`` only shape the error: a link that signs may
    be silent because the key is wrong.
    """

    def __init__(
        self,
        discovery: Discovery,
        system_id: int | None,
        timeout: float,
        now: float,
        *,
        connection: str,
        signed: bool = False,
    ) -> None:
        self.discovery = discovery
        self.system_id = system_id
        self.timeout = timeout
        self.deadline = now + timeout
        self.connection = connection
        self.signed = signed

    def poll(self, now: float) -> VehicleInfo | None:
        """The vehicle if it has been heard; None while there is time; raises once there is none.

        Raises :class:`VehicleNotFound` at or after the deadline.
        """
        info = self.discovery.find(self.system_id)
        if info is not None:
            return info
        if now >= self.deadline:
            raise self._not_found()
        return None

    def _not_found(self) -> VehicleNotFound:
        who = "any vehicle" if self.system_id is None else f"system {self.system_id}"
        heard = f"no HEARTBEAT from {who} on {self.connection} within {self.timeout:g} s"
        others = [f"system {i.system_id} ({i.autopilot_name})" for i in self.discovery.vehicles()]
        if others:  # a wrong port or a wrong file: say who did answer
            return VehicleNotFound(
                f"{heard}; {', '.join(others)} answered there instead (wrong port, or a "
                "mission planned for another vehicle?)"
            )
        key = ", is the signing key right" if self.signed else ""
        return VehicleNotFound(
            f"{heard} (is the vehicle running, is the connection string right{key}?)"
        )
